//! Particle-coordinate files: one particle per line, `#` comments and blank lines allowed,
//! errors naming the file and line. Snapshots of built beds and pots hold `x y z r` (m); a
//! scenario's particle file may also give each particle its velocity (`vx vy vz`, m/s) and
//! then its angular velocity (`wx wy wz`, rad/s), so that a validation case can start every
//! particle in its own state.

use crate::dem::Vec3;
use std::path::Path;

/// One line of a particle file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleRow {
    /// Centre, m.
    pub centre: Vec3,
    /// Radius, m.
    pub radius: f64,
    /// Velocity, m/s, when the line gives one.
    pub velocity: Option<Vec3>,
    /// Angular velocity, rad/s, when the line gives one.
    pub angular_velocity: Option<Vec3>,
}

/// Reads a coordinate file of `x y z r` lines (see [`parse_coordinates`]).
pub fn read_coordinates(path: &Path) -> Result<Vec<(Vec3, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read coordinate file: {e}", path.display()))?;
    parse_coordinates(&text, &path.display().to_string())
}

/// Parses coordinate text: one `x y z r` per line (m).
pub fn parse_coordinates(text: &str, origin: &str) -> Result<Vec<(Vec3, f64)>, String> {
    Ok(parse_rows(text, origin, &[4], "4 (x y z r)")?
        .into_iter()
        .map(|row| (row.centre, row.radius))
        .collect())
}

/// Reads a particle file whose lines are `x y z r`, `x y z r vx vy vz` or
/// `x y z r vx vy vz wx wy wz` (see [`parse_particle_rows`]).
pub fn read_particle_rows(path: &Path) -> Result<Vec<ParticleRow>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read coordinate file: {e}", path.display()))?;
    parse_particle_rows(&text, &path.display().to_string())
}

/// Parses particle text of 4, 7 or 10 columns a line (lines may differ).
pub fn parse_particle_rows(text: &str, origin: &str) -> Result<Vec<ParticleRow>, String> {
    parse_rows(
        text,
        origin,
        &[4, 7, 10],
        "4 (x y z r), 7 (x y z r vx vy vz) or 10 (x y z r vx vy vz wx wy wz)",
    )
}

fn parse_rows(
    text: &str,
    origin: &str,
    widths: &[usize],
    expected: &str,
) -> Result<Vec<ParticleRow>, String> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let body = line.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        if !widths.contains(&fields.len()) {
            return Err(format!(
                "{origin}: line {}: found {} fields, expected {expected}",
                k + 1,
                fields.len()
            ));
        }
        let mut v = [0.0; 10];
        for (a, f) in fields.iter().enumerate() {
            v[a] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{origin}: line {}: field {} is \"{f}\", expected a finite number",
                        k + 1,
                        a + 1
                    )
                })?;
        }
        if v[3] <= 0.0 {
            return Err(format!(
                "{origin}: line {}: radius {} must be > 0",
                k + 1,
                v[3]
            ));
        }
        out.push(ParticleRow {
            centre: Vec3::new(v[0], v[1], v[2]),
            radius: v[3],
            velocity: (fields.len() >= 7).then(|| Vec3::new(v[4], v[5], v[6])),
            angular_velocity: (fields.len() >= 10).then(|| Vec3::new(v[7], v[8], v[9])),
        });
    }
    if out.is_empty() {
        return Err(format!(
            "{origin}: no particle found, expected lines of 'x y z r'"
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_take_velocity_and_spin_columns() {
        let rows = parse_particle_rows(
            "0 0 0.1 0.01\n0 0 0.2 0.01 1 2 3\n0 0 0.3 0.01 1 2 3 4 5 6\n",
            "t",
        )
        .unwrap();
        assert_eq!(rows[0].velocity, None);
        assert_eq!(rows[1].velocity, Some(Vec3::new(1.0, 2.0, 3.0)));
        assert_eq!(rows[1].angular_velocity, None);
        assert_eq!(rows[2].angular_velocity, Some(Vec3::new(4.0, 5.0, 6.0)));
        let e = parse_particle_rows("0 0 0 0.01 1 2\n", "t").unwrap_err();
        assert!(e.contains("line 1") && e.contains("found 6 fields"), "{e}");
        // Snapshots take x y z r only.
        assert!(parse_coordinates("0 0 0 0.01 1 2 3\n", "t").is_err());
    }
}
