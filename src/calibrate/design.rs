//! Experimental designs over named factors: Box–Behnken, central composite, full
//! factorial and Latin hypercube, with the coded ↔ actual conversion and CSV output.
//!
//! Coded units put the low level at −1, the middle level at 0 and the high level at +1.
//! When a factor has an explicit middle level that is not the centre of its range
//! (unequal spacing, such as a static friction of 0.75 / 0.84 / 0.92), each side of the
//! middle is mapped linearly on its own: [low, mid] ↔ [−1, 0] and [mid, high] ↔ [0, +1].
//! The map is then piecewise linear, exact at the three design levels.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::Write;
use std::path::Path;

use crate::rng::SplitMix64;

/// One experimental factor with its physical range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Factor {
    /// Name used in column headers and reports.
    pub name: String,
    /// Actual value at coded −1.
    pub low: f64,
    /// Actual value at coded +1.
    pub high: f64,
    /// Actual value at coded 0 when it is not the centre of [low, high].
    pub mid: Option<f64>,
    /// Physical unit, empty when dimensionless.
    pub unit: String,
}

impl Factor {
    /// A dimensionless factor with evenly spaced levels.
    pub fn new(name: impl Into<String>, low: f64, high: f64) -> Self {
        Self {
            name: name.into(),
            low,
            high,
            mid: None,
            unit: String::new(),
        }
    }

    /// Sets an explicit middle level (unequal spacing).
    pub fn with_mid(mut self, mid: f64) -> Self {
        self.mid = Some(mid);
        self
    }

    /// Sets the physical unit.
    pub fn with_unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = unit.into();
        self
    }

    /// Checks that the range is finite, increasing and that `mid` lies strictly inside.
    pub fn validate(&self) -> Result<(), DesignError> {
        let bad = |reason: &str| {
            Err(DesignError::InvalidFactor {
                name: self.name.clone(),
                reason: reason.to_string(),
            })
        };
        if !(self.low.is_finite() && self.high.is_finite()) {
            return bad("low and high must be finite numbers");
        }
        if self.low >= self.high {
            return bad("low must be smaller than high");
        }
        if let Some(mid) = self.mid {
            if !(mid.is_finite() && mid > self.low && mid < self.high) {
                return bad("mid must lie strictly between low and high");
            }
        }
        Ok(())
    }

    /// Actual value at coded 0.
    pub fn centre(&self) -> f64 {
        self.mid.unwrap_or(0.5 * (self.low + self.high))
    }

    /// True when coded 0 is the centre of the range, so the coding is one linear map.
    pub fn is_evenly_spaced(&self) -> bool {
        let half_sum = 0.5 * (self.low + self.high);
        (self.centre() - half_sum).abs() <= 1e-12 * (self.high - self.low).abs().max(1e-300)
    }

    /// Coded → actual. Each side of the middle level is mapped separately, so an unequally
    /// spaced factor is exact at −1, 0 and +1; values beyond ±1 (axial points) extrapolate
    /// the nearer side.
    pub fn to_actual(&self, coded: f64) -> f64 {
        let centre = self.centre();
        if coded >= 0.0 {
            centre + coded * (self.high - centre)
        } else {
            centre + coded * (centre - self.low)
        }
    }

    /// Actual → coded, the inverse of [`Factor::to_actual`].
    pub fn to_coded(&self, actual: f64) -> f64 {
        let centre = self.centre();
        if actual >= centre {
            (actual - centre) / (self.high - centre)
        } else {
            (actual - centre) / (centre - self.low)
        }
    }

    /// The single linear coding x = (X − c) / h with c the centre of [low, high] and h
    /// half the range. This is what a polynomial in actual units has to use; for an
    /// unequally spaced factor it puts the middle level at (mid − c) / h instead of 0.
    pub fn linear_coding(&self) -> (f64, f64) {
        (0.5 * (self.low + self.high), 0.5 * (self.high - self.low))
    }
}

/// Errors from building a design.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignError {
    /// A factor's range is unusable.
    InvalidFactor {
        /// Factor name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The design kind does not support this many factors or these settings.
    Unsupported(String),
}

impl fmt::Display for DesignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DesignError::InvalidFactor { name, reason } => {
                write!(f, "factor `{name}`: {reason}")
            }
            DesignError::Unsupported(message) => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for DesignError {}

/// Kind of design, recorded with the points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DesignKind {
    /// Box–Behnken.
    BoxBehnken,
    /// Central composite with the given axial distance α (coded).
    CentralComposite {
        /// Axial distance in coded units.
        alpha: f64,
    },
    /// Full factorial.
    FullFactorial,
    /// Latin hypercube.
    LatinHypercube {
        /// Seed the design was drawn with.
        seed: u64,
    },
}

/// Axial distance of a central composite design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CcdAlpha {
    /// α = 1: axial points on the faces of the cube, three levels per factor.
    FaceCentred,
    /// α = (2^k)^{1/4}: prediction variance depends only on the distance from the centre.
    Rotatable,
    /// Any positive α.
    Custom(f64),
}

/// One run of a design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignPoint {
    /// Run number, starting at 1.
    pub run: usize,
    /// Coded factor values.
    pub coded: Vec<f64>,
    /// Actual factor values.
    pub actual: Vec<f64>,
}

/// A design: factors and runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// How the design was built.
    pub kind: DesignKind,
    /// The factors, in column order.
    pub factors: Vec<Factor>,
    /// The runs in standard order.
    pub points: Vec<DesignPoint>,
}

impl Design {
    fn from_coded(
        kind: DesignKind,
        factors: &[Factor],
        coded_rows: Vec<Vec<f64>>,
    ) -> Result<Self, DesignError> {
        for factor in factors {
            factor.validate()?;
        }
        let points = coded_rows
            .into_iter()
            .enumerate()
            .map(|(index, coded)| DesignPoint {
                run: index + 1,
                actual: coded
                    .iter()
                    .zip(factors)
                    .map(|(&x, factor)| factor.to_actual(x))
                    .collect(),
                coded,
            })
            .collect();
        Ok(Self {
            kind,
            factors: factors.to_vec(),
            points,
        })
    }

    /// Number of runs.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the design has no runs.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Coded values, one row per run.
    pub fn coded_matrix(&self) -> Vec<Vec<f64>> {
        self.points.iter().map(|p| p.coded.clone()).collect()
    }

    /// Writes the design as CSV: `run`, then `<name>_coded` for every factor, then the
    /// actual values under the plain factor names.
    pub fn write_csv<W: Write>(&self, writer: W) -> Result<(), csv::Error> {
        let mut csv_writer = csv::Writer::from_writer(writer);
        let mut header = vec!["run".to_string()];
        header.extend(self.factors.iter().map(|f| format!("{}_coded", f.name)));
        header.extend(self.factors.iter().map(|f| f.name.clone()));
        csv_writer.write_record(&header)?;
        for point in &self.points {
            let mut record = vec![point.run.to_string()];
            record.extend(point.coded.iter().map(|v| format_number(*v)));
            record.extend(point.actual.iter().map(|v| format_number(*v)));
            csv_writer.write_record(&record)?;
        }
        csv_writer.flush()?;
        Ok(())
    }

    /// Writes the design CSV to `path`.
    pub fn save_csv(&self, path: &Path) -> Result<(), String> {
        let file = std::fs::File::create(path)
            .map_err(|e| format!("{}: cannot create file: {e}", path.display()))?;
        self.write_csv(file)
            .map_err(|e| format!("{}: cannot write CSV: {e}", path.display()))
    }

    /// The design CSV as a string.
    pub fn to_csv_string(&self) -> String {
        let mut buffer = Vec::new();
        // Writing into memory cannot fail for I/O reasons.
        self.write_csv(&mut buffer)
            .expect("writing CSV into memory failed");
        String::from_utf8(buffer).expect("CSV writer produced invalid UTF-8")
    }
}

/// Shortest text that reads back as the same number, without float noise such as
/// 0.30000000000000004 from the coded → actual arithmetic.
fn format_number(value: f64) -> String {
    let rounded: f64 = format!("{value:.12}").parse().unwrap_or(value);
    let text = format!("{rounded}");
    if text == "-0" {
        "0".to_string()
    } else {
        text
    }
}

/// Factor blocks of the Box–Behnken designs: each block lists the factors that move
/// together through a 2^|block| factorial at ±1 while the others stay at 0.
fn box_behnken_blocks(k: usize) -> Vec<Vec<usize>> {
    match k {
        // Box & Behnken (1960): six factors in six blocks of three (partially balanced).
        6 => vec![
            vec![0, 1, 3],
            vec![1, 2, 4],
            vec![2, 3, 5],
            vec![0, 3, 4],
            vec![1, 4, 5],
            vec![0, 2, 5],
        ],
        // Seven factors: the balanced incomplete block design of seven triples.
        7 => vec![
            vec![3, 4, 5],
            vec![0, 5, 6],
            vec![1, 4, 6],
            vec![0, 1, 3],
            vec![2, 3, 6],
            vec![1, 2, 5],
            vec![0, 2, 4],
        ],
        // k = 3, 4, 5 (and, as an estimable fallback, k ≥ 8): every pair of factors.
        _ => {
            let mut blocks = Vec::new();
            for i in 0..k {
                for j in i + 1..k {
                    blocks.push(vec![i, j]);
                }
            }
            blocks
        }
    }
}

/// Box–Behnken design for k ≥ 3 factors with `centre_points` centre runs appended.
///
/// For k = 3, 4, 5 every pair of factors runs through (±1, ±1) with the others at 0:
/// 12, 24 and 40 edge runs. k = 6 and 7 use the published blocks of three factors
/// (48 and 56 runs); larger k falls back to the pairwise construction.
pub fn box_behnken(factors: &[Factor], centre_points: usize) -> Result<Design, DesignError> {
    let k = factors.len();
    if k < 3 {
        return Err(DesignError::Unsupported(format!(
            "a Box–Behnken design needs at least 3 factors, got {k}"
        )));
    }
    let mut rows = Vec::new();
    for block in box_behnken_blocks(k) {
        for signs in 0..(1usize << block.len()) {
            let mut row = vec![0.0; k];
            // Standard order: the first factor of the block alternates slowest.
            for (position, &factor) in block.iter().enumerate() {
                let bit = (signs >> (block.len() - 1 - position)) & 1;
                row[factor] = if bit == 0 { -1.0 } else { 1.0 };
            }
            rows.push(row);
        }
    }
    rows.extend(std::iter::repeat_n(vec![0.0; k], centre_points));
    Design::from_coded(DesignKind::BoxBehnken, factors, rows)
}

/// Central composite design: the 2^k factorial cube, 2k axial points at ±α, and
/// `centre_points` centre runs.
pub fn central_composite(
    factors: &[Factor],
    alpha: CcdAlpha,
    centre_points: usize,
) -> Result<Design, DesignError> {
    let k = factors.len();
    if !(2..=12).contains(&k) {
        return Err(DesignError::Unsupported(format!(
            "a central composite design is supported for 2 to 12 factors, got {k}"
        )));
    }
    let alpha_value = match alpha {
        CcdAlpha::FaceCentred => 1.0,
        CcdAlpha::Rotatable => ((1usize << k) as f64).powf(0.25),
        CcdAlpha::Custom(value) => value,
    };
    if !(alpha_value.is_finite() && alpha_value > 0.0) {
        return Err(DesignError::Unsupported(format!(
            "axial distance must be positive, got {alpha_value}"
        )));
    }
    let mut rows = Vec::new();
    for corner in 0..(1usize << k) {
        rows.push(
            (0..k)
                .map(|i| {
                    if (corner >> (k - 1 - i)) & 1 == 0 {
                        -1.0
                    } else {
                        1.0
                    }
                })
                .collect(),
        );
    }
    for i in 0..k {
        for sign in [-1.0, 1.0] {
            let mut row = vec![0.0; k];
            row[i] = sign * alpha_value;
            rows.push(row);
        }
    }
    rows.extend(std::iter::repeat_n(vec![0.0; k], centre_points));
    Design::from_coded(
        DesignKind::CentralComposite { alpha: alpha_value },
        factors,
        rows,
    )
}

/// Full factorial with `levels[i]` evenly spaced coded levels in [−1, 1] for factor i.
pub fn full_factorial(factors: &[Factor], levels: &[usize]) -> Result<Design, DesignError> {
    if factors.is_empty() {
        return Err(DesignError::Unsupported("no factors given".to_string()));
    }
    if levels.len() != factors.len() {
        return Err(DesignError::Unsupported(format!(
            "{} level counts given for {} factors",
            levels.len(),
            factors.len()
        )));
    }
    if let Some(position) = levels.iter().position(|&n| n < 2) {
        return Err(DesignError::Unsupported(format!(
            "factor `{}` needs at least 2 levels",
            factors[position].name
        )));
    }
    let total = levels
        .iter()
        .try_fold(1usize, |acc, &n| acc.checked_mul(n))
        .filter(|&n| n <= 1_000_000)
        .ok_or_else(|| {
            DesignError::Unsupported("full factorial would exceed 1 000 000 runs".to_string())
        })?;
    let mut rows = Vec::with_capacity(total);
    for index in 0..total {
        // Mixed-radix digits of the run index, last factor changing fastest.
        let mut remainder = index;
        let mut row = vec![0.0; levels.len()];
        for i in (0..levels.len()).rev() {
            let digit = remainder % levels[i];
            remainder /= levels[i];
            row[i] = -1.0 + 2.0 * digit as f64 / (levels[i] - 1) as f64;
        }
        rows.push(row);
    }
    Design::from_coded(DesignKind::FullFactorial, factors, rows)
}

/// Latin hypercube of `runs` points, deterministic for a given `seed`.
///
/// Each factor's coded range [−1, 1] is cut into `runs` equal strata and every stratum
/// holds exactly one point, placed uniformly at random inside it.
pub fn latin_hypercube(factors: &[Factor], runs: usize, seed: u64) -> Result<Design, DesignError> {
    if factors.is_empty() || runs == 0 {
        return Err(DesignError::Unsupported(
            "a Latin hypercube needs at least one factor and one run".to_string(),
        ));
    }
    let rows = latin_hypercube_unit(factors.len(), runs, seed)
        .into_iter()
        .map(|row| row.into_iter().map(|u| 2.0 * u - 1.0).collect())
        .collect();
    Design::from_coded(DesignKind::LatinHypercube { seed }, factors, rows)
}

/// Latin hypercube in the unit cube [0, 1)^dimensions.
pub fn latin_hypercube_unit(dimensions: usize, runs: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut rows = vec![vec![0.0; dimensions]; runs];
    for d in 0..dimensions {
        let mut strata: Vec<usize> = (0..runs).collect();
        rng.shuffle(&mut strata);
        for (row, stratum) in rows.iter_mut().zip(strata) {
            row[d] = (stratum as f64 + rng.next_f64()) / runs as f64;
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uneven_mid_is_exact_on_both_sides() {
        let factor = Factor::new("B", 0.75, 0.92).with_mid(0.84);
        assert!((factor.to_actual(-1.0) - 0.75).abs() < 1e-12);
        assert!((factor.to_actual(0.0) - 0.84).abs() < 1e-12);
        assert!((factor.to_actual(1.0) - 0.92).abs() < 1e-12);
        assert!((factor.to_coded(0.88) - 0.5).abs() < 1e-12);
        assert!(!factor.is_evenly_spaced());
    }

    #[test]
    fn number_format_drops_float_noise() {
        assert_eq!(format_number(0.1 + 0.2), "0.3");
        assert_eq!(format_number(-0.0), "0");
        assert_eq!(format_number(-1.0), "-1");
    }
}
