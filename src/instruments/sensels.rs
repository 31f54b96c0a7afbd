//! The sensel grid of a pressure film, the spreading of contact patches over it, and the
//! pressure map a frame reads.
//!
//! A contact patch (a disc of given radius carrying a normal force) is split over the
//! sensels it overlaps in proportion to the overlapped area. The area fractions come from
//! a sunflower (Vogel) pattern of equal-area sample points on the disc: every sample carries
//! the same share of the force, so the force that lands on the grid plus the force that
//! falls outside it is the applied force to rounding, whatever the patch straddles.

use serde::Serialize;

/// A square grid of square sensels, in the coordinates of the film plane (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SenselGrid {
    /// Sensels along each side.
    pub sensels_per_side: usize,
    /// Side of one sensel (m).
    pub pitch_m: f64,
    /// Lower-left corner of the sensing area, x (m).
    pub x_min_m: f64,
    /// Lower-left corner of the sensing area, y (m).
    pub y_min_m: f64,
}

impl SenselGrid {
    /// Number of sensels.
    pub fn sensel_count(&self) -> usize {
        self.sensels_per_side * self.sensels_per_side
    }

    /// Area of one sensel (m²).
    pub fn sensel_area_m2(&self) -> f64 {
        self.pitch_m * self.pitch_m
    }

    /// Side of the sensing area (m).
    pub fn side_m(&self) -> f64 {
        self.pitch_m * self.sensels_per_side as f64
    }

    /// Row-major index (`iy * n + ix`) of the sensel holding the point, if it is on the grid.
    pub fn sensel_at(&self, x: f64, y: f64) -> Option<usize> {
        let ix = self.column_of(x)?;
        let iy = self.row_of(y)?;
        Some(iy * self.sensels_per_side + ix)
    }

    fn column_of(&self, x: f64) -> Option<usize> {
        index_along(x - self.x_min_m, self.pitch_m, self.sensels_per_side)
    }

    fn row_of(&self, y: f64) -> Option<usize> {
        index_along(y - self.y_min_m, self.pitch_m, self.sensels_per_side)
    }
}

fn index_along(offset: f64, pitch: f64, count: usize) -> Option<usize> {
    let cell = (offset / pitch).floor();
    (cell >= 0.0 && cell < count as f64).then_some(cell as usize)
}

/// Pressures of every sensel at one frame (Pa), row-major: `iy * n + ix`, row 0 at the
/// lowest y.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PressureMap {
    /// The grid the pressures belong to.
    pub grid: SenselGrid,
    /// Time the map stands for (s): the reading instant, or the centre of an exposure.
    pub time_s: f64,
    /// Pressure of each sensel (Pa).
    pub pressure_pa: Vec<f64>,
}

impl PressureMap {
    /// Pressure of the sensel in column `ix`, row `iy` (Pa).
    pub fn pressure(&self, ix: usize, iy: usize) -> f64 {
        self.pressure_pa[iy * self.grid.sensels_per_side + ix]
    }

    /// Σ pressure × sensel area (N).
    pub fn total_force_n(&self) -> f64 {
        self.pressure_pa.iter().sum::<f64>() * self.grid.sensel_area_m2()
    }

    /// Area of the sensels reading more than `threshold_pa` (m²).
    pub fn contact_area_m2(&self, threshold_pa: f64) -> f64 {
        let loaded = self
            .pressure_pa
            .iter()
            .filter(|&&p| p > threshold_pa)
            .count();
        loaded as f64 * self.grid.sensel_area_m2()
    }

    /// Highest sensel pressure (Pa).
    pub fn peak_pressure_pa(&self) -> f64 {
        self.pressure_pa.iter().copied().fold(0.0, f64::max)
    }
}

/// Per-sensel values that are mostly zero: a dense array plus the list of entries touched
/// since the last clear, so clearing and iterating cost the loaded sensels only.
#[derive(Debug, Clone)]
pub(crate) struct SparseSensels {
    pub(crate) values: Vec<f64>,
    pub(crate) touched_flag: Vec<bool>,
    pub(crate) touched: Vec<usize>,
}

impl SparseSensels {
    pub(crate) fn new(sensel_count: usize) -> Self {
        Self {
            values: vec![0.0; sensel_count],
            touched_flag: vec![false; sensel_count],
            touched: Vec::new(),
        }
    }

    pub(crate) fn add(&mut self, index: usize, amount: f64) {
        if !self.touched_flag[index] {
            self.touched_flag[index] = true;
            self.touched.push(index);
        }
        self.values[index] += amount;
    }

    pub(crate) fn get(&self, index: usize) -> f64 {
        self.values[index]
    }

    pub(crate) fn is_touched(&self, index: usize) -> bool {
        self.touched_flag[index]
    }

    pub(crate) fn touched(&self) -> &[usize] {
        &self.touched
    }

    pub(crate) fn clear(&mut self) {
        for &i in &self.touched {
            self.values[i] = 0.0;
            self.touched_flag[i] = false;
        }
        self.touched.clear();
    }
}

/// Sample counts of the sunflower patterns, smallest first; a patch uses the smallest one
/// that gives it enough samples per overlapped sensel.
const PATTERN_SIZES: [usize; 4] = [64, 256, 1024, 4096];

/// Samples wanted per sensel area covered by a patch: enough for area fractions within a
/// few per cent on the sensels a patch only grazes.
const SAMPLES_PER_SENSEL_AREA: f64 = 16.0;

/// Spreads contact patches over a grid.
#[derive(Debug, Clone)]
pub(crate) struct PatchSpreader {
    grid: SenselGrid,
    /// Unit-disc sunflower patterns, one per entry of [`PATTERN_SIZES`].
    patterns: Vec<Vec<(f64, f64)>>,
}

impl PatchSpreader {
    pub(crate) fn new(grid: SenselGrid) -> Self {
        let patterns = PATTERN_SIZES.iter().map(|&n| sunflower(n)).collect();
        Self { grid, patterns }
    }

    /// Adds the force of one patch to `forces` (N per sensel) and returns the part that
    /// fell outside the grid (N).
    pub(crate) fn deposit(
        &self,
        x: f64,
        y: f64,
        force: f64,
        radius: f64,
        forces: &mut SparseSensels,
    ) -> f64 {
        let g = &self.grid;
        let radius = radius.max(0.0);
        let (x_lo, x_hi) = (x - radius, x + radius);
        let (y_lo, y_hi) = (y - radius, y + radius);
        let x_max = g.x_min_m + g.side_m();
        let y_max = g.y_min_m + g.side_m();
        if x_hi < g.x_min_m || x_lo >= x_max || y_hi < g.y_min_m || y_lo >= y_max {
            return force;
        }
        // A disc inside one sensel needs no sampling.
        let (c_lo, c_hi) = (g.column_of(x_lo), g.column_of(x_hi));
        let (r_lo, r_hi) = (g.row_of(y_lo), g.row_of(y_hi));
        if let (Some(c), Some(r)) = (c_lo, r_lo) {
            if c_lo == c_hi && r_lo == r_hi {
                forces.add(r * g.sensels_per_side + c, force);
                return 0.0;
            }
        }
        let covered_sensels = std::f64::consts::PI * radius * radius / g.sensel_area_m2();
        let wanted = covered_sensels * SAMPLES_PER_SENSEL_AREA;
        let pattern = self
            .patterns
            .iter()
            .find(|p| p.len() as f64 >= wanted)
            .unwrap_or_else(|| self.patterns.last().expect("patterns are never empty"));
        let share = force / pattern.len() as f64;
        let mut samples_outside = 0usize;
        for &(u, v) in pattern {
            match g.sensel_at(x + radius * u, y + radius * v) {
                Some(i) => forces.add(i, share),
                None => samples_outside += 1,
            }
        }
        samples_outside as f64 * share
    }
}

/// `n` points of equal area on the unit disc (Vogel's sunflower: radius √((k+½)/n), angle
/// k × golden angle), spread evenly without the rings and spokes of a polar grid.
fn sunflower(n: usize) -> Vec<(f64, f64)> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let r = ((k as f64 + 0.5) / n as f64).sqrt();
            let (s, c) = (k as f64 * golden_angle).sin_cos();
            (r * c, r * s)
        })
        .collect()
}
