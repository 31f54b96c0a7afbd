//! Particle blocks of a scenario: jittered lattices and particle files, each with its
//! material, radii and initial motion; their checks and how they are placed.

use super::validate::{increasing, unknown_material};
use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::{vec3, Vec3};
use crate::io::coordinates::read_particle_rows;
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Most spheres a lattice block may place (ten million take about 2 GB; far more would fill
/// memory before a step runs, as a mistyped spacing can ask).
const MAX_LATTICE_PARTICLES: f64 = 1e7;

/// How a block of particles is placed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Arrangement {
    /// A simple-cubic lattice with seeded uniform jitter.
    #[default]
    JitteredLattice,
    /// Centres read from a file: `x y z r` per line, optionally followed by the velocity
    /// `vx vy vz` and the angular velocity `wx wy wz` (see [`crate::io::coordinates`]).
    File,
}

/// A block of particles.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleBlock {
    /// Material name.
    pub material: String,
    /// Radius, m (for the lattice).
    pub radius: Option<f64>,
    /// Relative spread of radii: each radius is drawn uniformly in R (1 ± spread).
    #[serde(default)]
    pub radius_spread: f64,
    /// Placement.
    #[serde(default)]
    pub arrangement: Arrangement,
    /// Lower corner of the lattice region, m.
    pub region_min: Option<[f64; 3]>,
    /// Upper corner of the lattice region, m.
    pub region_max: Option<[f64; 3]>,
    /// Lattice spacing, m (default 2.2 R).
    pub spacing: Option<f64>,
    /// Uniform jitter of each centre, ± m.
    #[serde(default)]
    pub jitter: f64,
    /// At most this many particles (lattice order).
    pub count: Option<usize>,
    /// Coordinate file for `arrangement = "file"`, relative to the scenario.
    pub file: Option<String>,
    /// Initial velocity of every particle of the block, m/s (a file's velocity columns
    /// take precedence).
    pub velocity: Option<[f64; 3]>,
    /// Initial angular velocity of every particle of the block, rad/s (a file's spin
    /// columns take precedence).
    pub angular_velocity: Option<[f64; 3]>,
}

impl ParticleBlock {
    /// The lattice's spacing (m) and its sites along x, y and z, as whole numbers (f64, so
    /// that a region far too large for its spacing does not overflow before it is refused);
    /// `None` without a radius or a region.
    fn lattice(&self) -> Option<(f64, [f64; 3])> {
        let (r, lo, hi) = (self.radius?, self.region_min?, self.region_max?);
        let a = self.spacing.unwrap_or(2.2 * r);
        let per_axis = |i: usize| (((hi[i] - lo[i] - 2.0 * r) / a).floor() + 1.0).max(0.0);
        Some((a, [per_axis(0), per_axis(1), per_axis(2)]))
    }
}

impl ParticleBlock {
    /// Checks block `k` against the material `table`; `err(key, message)` words an error.
    pub(super) fn validate(
        &self,
        k: usize,
        table: &MaterialTable,
        err: &dyn Fn(&str, &str) -> String,
    ) -> Result<(), String> {
        let key = |f: &str| format!("particles[{k}].{f}");
        if table.index_of(&self.material).is_none() {
            return Err(err(
                &key("material"),
                &unknown_material(&self.material, table),
            ));
        }
        match self.arrangement {
            Arrangement::JitteredLattice => {
                let r = self
                    .radius
                    .ok_or_else(|| err(&key("radius"), "missing; expected a radius > 0 (m)"))?;
                if !(r > 0.0 && r.is_finite()) {
                    return Err(err(&key("radius"), &format!("found {r}, expected > 0 (m)")));
                }
                let (Some(lo), Some(hi)) = (self.region_min, self.region_max) else {
                    return Err(err(
                        &key("region_min"),
                        "a lattice needs 'region_min' and 'region_max' ([x, y, z] in m)",
                    ));
                };
                if !increasing(lo, hi) {
                    return Err(err(
                        &key("region_max"),
                        &format!("found {hi:?}, expected each coordinate > region_min {lo:?}"),
                    ));
                }
                if let Some(s) = self.spacing {
                    if !(s > 0.0 && s.is_finite()) {
                        return Err(err(
                            &key("spacing"),
                            &format!("found {s}, expected > 0 (m)"),
                        ));
                    }
                }
                // A lattice far finer than its region would fill memory before anything
                // runs: refuse it here, naming the sites it would hold.
                let (a, [nx, ny, nz]) = self.lattice().expect("radius and region checked");
                let sites = nx * ny * nz;
                let placed = sites.min(self.count.map_or(f64::INFINITY, |c| c as f64));
                if placed > MAX_LATTICE_PARTICLES {
                    return Err(err(
                        &key("spacing"),
                        &format!(
                            "the lattice of spacing {a} m in its region would hold {sites:.3e} spheres; expected at most {MAX_LATTICE_PARTICLES:.0e} (a larger spacing or radius, or a count)"
                        ),
                    ));
                }
            }
            Arrangement::File => {
                if self.file.is_none() {
                    return Err(err(
                        &key("file"),
                        "missing; arrangement = \"file\" needs a coordinate file",
                    ));
                }
            }
        }
        if !(0.0..1.0).contains(&self.radius_spread) {
            return Err(err(
                &key("radius_spread"),
                &format!("found {}, expected a value in [0, 1)", self.radius_spread),
            ));
        }
        if !(self.jitter >= 0.0 && self.jitter.is_finite()) {
            return Err(err(
                &key("jitter"),
                &format!("found {}, expected ≥ 0 (m)", self.jitter),
            ));
        }
        Ok(())
    }

    /// Places the block's particles into `particles`, drawing jitter and radii from `rng`;
    /// a particle file is read relative to `base_dir`.
    pub(super) fn place(
        &self,
        table: &MaterialTable,
        base_dir: &Path,
        rng: &mut SplitMix64,
        particles: &mut Particles,
    ) -> Result<(), String> {
        let m = table.index_of(&self.material).expect("validated");
        let density = table.material(m).density;
        let v0 = self.velocity.map(vec3).unwrap_or(Vec3::ZERO);
        let w0 = self.angular_velocity.map(vec3).unwrap_or(Vec3::ZERO);
        let start = particles.len();
        let mut own_motion = Vec::new();
        match self.arrangement {
            Arrangement::JitteredLattice => {
                let r = self.radius.expect("validated");
                let lo = vec3(self.region_min.expect("validated"));
                let (a, sites) = self.lattice().expect("validated");
                // Validation bounds the sites, so they fit.
                let [nx, ny, nz] = sites.map(|n| n as usize);
                let limit = self.count.unwrap_or(usize::MAX);
                'fill: for kz in 0..nz {
                    for ky in 0..ny {
                        for kx in 0..nx {
                            if particles.len() - start >= limit {
                                break 'fill;
                            }
                            let mut c = lo
                                + Vec3::splat(r)
                                + Vec3::new(kx as f64, ky as f64, kz as f64) * a;
                            if self.jitter > 0.0 {
                                c += Vec3::new(
                                    rng.range(-self.jitter, self.jitter),
                                    rng.range(-self.jitter, self.jitter),
                                    rng.range(-self.jitter, self.jitter),
                                );
                            }
                            let radius = if self.radius_spread > 0.0 {
                                r * rng.range(1.0 - self.radius_spread, 1.0 + self.radius_spread)
                            } else {
                                r
                            };
                            particles.push(c, radius, m, density);
                        }
                    }
                }
            }
            Arrangement::File => {
                let file = base_dir.join(self.file.as_ref().expect("validated"));
                for row in read_particle_rows(&file)? {
                    particles.push(row.centre, row.radius, m, density);
                    own_motion.push((row.velocity, row.angular_velocity));
                }
            }
        }
        for (k, v) in particles.velocity[start..].iter_mut().enumerate() {
            *v = own_motion.get(k).and_then(|m| m.0).unwrap_or(v0);
        }
        for (k, w) in particles.omega[start..].iter_mut().enumerate() {
            *w = own_motion.get(k).and_then(|m| m.1).unwrap_or(w0);
        }
        Ok(())
    }
}
