//! A virtual pressure film (Tekscan 5250-like): what a real film laid on the soil would
//! have recorded of the contact loads a simulation computes.
//!
//! The study measured impact forces with a 5250 film (245.9 mm square, 3.2 sensels/cm²,
//! up to 100 frames/s, 0–0.179 MPa). A 10 ms impact is seen in one or two frames at that
//! rate, so the recorded peak is not the true peak; a fair comparison passes the simulated
//! contact pressure through the same sensor: sensel grid, saturation and frame sampling.
//!
//! The film knows nothing of the solver. At each step the caller hands it the time and the
//! contact patches pressing on the film plane as [`PointLoad`]s; the film spreads them over
//! its sensels, clips each sensel at saturation, and samples frames:
//! - [`FrameSampling::Scan`]: each frame is an instantaneous reading at
//!   t = origin + phase + k / rate (the electronics scan the grid once per frame);
//! - [`FrameSampling::Exposure`]: each frame is the time average over its frame period;
//! - no frame rate: every step is a frame.
//!
//! Between two steps the sensel pressures are taken as varying linearly in time. A sensel
//! saturates on the pressure it feels at an instant: a scan clips its reading, an exposure
//! averages the pressures clipped at each step.

use super::sensels::{PatchSpreader, PressureMap, SenselGrid, SparseSensels};
use serde::Serialize;

mod state;

/// Side of the 5250 sensing area (m).
pub const TEKSCAN_5250_SIDE_M: f64 = 0.2459;
/// Sensel density of the 5250 film (sensels per cm²).
pub const TEKSCAN_5250_SENSELS_PER_CM2: f64 = 3.2;
/// Upper end of the 5250 pressure range used in the study (Pa).
pub const TEKSCAN_5250_SATURATION_PA: f64 = 0.179e6;
/// Highest frame rate of the study's acquisition (frames per second).
pub const TEKSCAN_5250_FRAME_RATE_HZ: f64 = 100.0;

/// The largest mean reading (over frame phases) that a film sampling at `frame_rate_hz`,
/// statically calibrated, can record of a body of `mass_kg` hitting it at `impact_speed`
/// and leaving at `restitution` times that speed under `gravity`: f m v (1 + e) + 2 m g, N.
///
/// Why it bounds every reading, whatever the pulse's shape or length: the reading of one
/// drop is the largest frame, at most the sum of the frames that fall in the impact plus
/// the largest outside it (the body at rest: m g; a later, smaller bounce aside). Over
/// frame phases drawn uniformly, the mean of that sum is f times the impulse the film
/// carried during the impact, m v (1 + e) + m g τ by the body's momentum, and m g τ f ≤
/// m g for an impact shorter than a frame. An exposure (frame averages) obeys the same
/// sum. The momentum fixes the net force; a film senses compression only, so adhesion that
/// pulls the body down while other contacts push adds the compression that balances it:
/// the ceiling holds where that pull is small beside the impact. A reading above it cannot
/// come from that mass, speed and restitution through such a film: the sensor then reads
/// above its static calibration under impact, or samples faster, or more mass hit it, or
/// an adhesive pull of at least (reading − ceiling) / f newton-seconds acted unsensed.
pub fn sampled_reading_ceiling_n(
    frame_rate_hz: f64,
    mass_kg: f64,
    impact_speed: f64,
    restitution: f64,
    gravity: f64,
) -> f64 {
    frame_rate_hz * mass_kg * impact_speed * (1.0 + restitution) + 2.0 * mass_kg * gravity
}

/// One contact patch pressing on the film plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointLoad {
    /// Patch centre, x in the film plane (m).
    pub x_m: f64,
    /// Patch centre, y in the film plane (m).
    pub y_m: f64,
    /// Force normal to the film (N); tension (≤ 0) is not sensed.
    pub normal_force_n: f64,
    /// Radius of the contact patch (m); 0 for a point.
    pub contact_radius_m: f64,
}

impl PointLoad {
    /// A patch of radius `contact_radius_m` centred at (`x_m`, `y_m`) carrying `normal_force_n`.
    pub fn new(x_m: f64, y_m: f64, normal_force_n: f64, contact_radius_m: f64) -> Self {
        Self {
            x_m,
            y_m,
            normal_force_n,
            contact_radius_m,
        }
    }
}

impl From<(f64, f64, f64, f64)> for PointLoad {
    /// From `(x_m, y_m, normal_force_n, contact_radius_m)`.
    fn from((x, y, force, radius): (f64, f64, f64, f64)) -> Self {
        Self::new(x, y, force, radius)
    }
}

/// How a frame is formed from the continuous pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FrameSampling {
    /// Instantaneous reading at each frame instant.
    Scan,
    /// Average over each frame period.
    Exposure,
}

/// Where the frame clock starts within its first period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum FramePhase {
    /// Phase drawn uniformly in [0, period) from this seed: the film is not synchronised
    /// with the impact, and a seed makes the draw reproducible.
    Seeded(u64),
    /// Phase given in seconds (reduced into [0, period)).
    Offset(f64),
}

/// Configuration of a [`PressureFilm`], built from the 5250 defaults.
///
/// ```
/// use dibble::instruments::film::{FilmConfig, FrameSampling, PointLoad, PressureFilm};
///
/// let config = FilmConfig::tekscan_5250()
///     .centred_at(0.0, 0.0)
///     .sampling(FrameSampling::Scan)
///     .phase_seed(7);
/// let mut film = PressureFilm::new(config).unwrap();
/// for step in 0..=5000 {
///     let t = step as f64 * 1e-5;
///     // 4 N on a 5 mm patch at the centre for the whole 50 ms.
///     film.record_step(t, &[PointLoad::new(0.0, 0.0, 4.0, 0.005)]).unwrap();
/// }
/// let summary = film.summary();
/// assert_eq!(summary.frame_count, 5);
/// assert!((summary.recorded_peak_force_n - 4.0).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilmConfig {
    /// Side of the square sensing area (m).
    pub side_m: f64,
    /// Centre of the sensing area in the film plane (m).
    pub centre_m: (f64, f64),
    /// Sensel density (sensels per cm²); the pitch is 1 / √density cm, rounded so that a
    /// whole number of sensels spans the side.
    pub sensels_per_cm2: f64,
    /// Pressure at which a sensel clips (Pa); `None` for an ideal sensor.
    pub saturation_pa: Option<f64>,
    /// Frames per second; `None` records every step.
    pub frame_rate_hz: Option<f64>,
    /// How a frame is formed (irrelevant when every step is a frame).
    pub sampling: FrameSampling,
    /// Phase of the frame clock.
    pub phase: FramePhase,
    /// Time from which the frame clock counts (s).
    pub clock_origin_s: f64,
    /// A sensel counts in the contact area when it reads more than this (Pa).
    pub contact_threshold_pa: f64,
    /// A sensel whose area-averaged pressure stays below this reads nothing (Pa; 0: an
    /// ideal sensor that senses any pressure). The force it carried is not recorded.
    pub sensitivity_pa: f64,
    /// Keep the pressure map of every frame, not only of the peak frame.
    pub keep_frame_maps: bool,
}

impl Default for FilmConfig {
    fn default() -> Self {
        Self::tekscan_5250()
    }
}

impl FilmConfig {
    /// The 5250 film of the study: 245.9 mm square centred at the origin, 3.2 sensels/cm²,
    /// clipping at 0.179 MPa, scanned at 100 frames/s with a phase drawn from seed 0, and a
    /// contact threshold of 1 % of the saturation pressure.
    pub fn tekscan_5250() -> Self {
        Self {
            side_m: TEKSCAN_5250_SIDE_M,
            centre_m: (0.0, 0.0),
            sensels_per_cm2: TEKSCAN_5250_SENSELS_PER_CM2,
            saturation_pa: Some(TEKSCAN_5250_SATURATION_PA),
            frame_rate_hz: Some(TEKSCAN_5250_FRAME_RATE_HZ),
            sampling: FrameSampling::Scan,
            phase: FramePhase::Seeded(0),
            clock_origin_s: 0.0,
            contact_threshold_pa: 0.01 * TEKSCAN_5250_SATURATION_PA,
            sensitivity_pa: 0.0,
            keep_frame_maps: false,
        }
    }

    /// Centres the sensing area at (`x_m`, `y_m`).
    pub fn centred_at(mut self, x_m: f64, y_m: f64) -> Self {
        self.centre_m = (x_m, y_m);
        self
    }

    /// Sets the side of the sensing area (m).
    pub fn side(mut self, side_m: f64) -> Self {
        self.side_m = side_m;
        self
    }

    /// Sets the sensel density (sensels per cm²).
    pub fn sensel_density(mut self, sensels_per_cm2: f64) -> Self {
        self.sensels_per_cm2 = sensels_per_cm2;
        self
    }

    /// Sets the clipping pressure (Pa), or `None` for no saturation.
    pub fn saturation(mut self, saturation_pa: Option<f64>) -> Self {
        self.saturation_pa = saturation_pa;
        self
    }

    /// Sets the frame rate (frames per second), or `None` to record every step.
    pub fn frame_rate(mut self, frame_rate_hz: Option<f64>) -> Self {
        self.frame_rate_hz = frame_rate_hz;
        self
    }

    /// Records every step as a frame (an infinite frame rate).
    pub fn every_step(self) -> Self {
        self.frame_rate(None)
    }

    /// Sets how frames are formed.
    pub fn sampling(mut self, sampling: FrameSampling) -> Self {
        self.sampling = sampling;
        self
    }

    /// Draws the frame phase from `seed`.
    pub fn phase_seed(mut self, seed: u64) -> Self {
        self.phase = FramePhase::Seeded(seed);
        self
    }

    /// Gives the frame phase (s).
    pub fn phase_offset(mut self, phase_s: f64) -> Self {
        self.phase = FramePhase::Offset(phase_s);
        self
    }

    /// Sets the time the frame clock counts from (s).
    pub fn clock_origin(mut self, origin_s: f64) -> Self {
        self.clock_origin_s = origin_s;
        self
    }

    /// Sets the pressure above which a sensel counts in the contact area (Pa).
    pub fn contact_threshold(mut self, threshold_pa: f64) -> Self {
        self.contact_threshold_pa = threshold_pa;
        self
    }

    /// Sets the pressure below which a sensel reads nothing (Pa; 0: senses any pressure).
    pub fn sensitivity(mut self, sensitivity_pa: f64) -> Self {
        self.sensitivity_pa = sensitivity_pa;
        self
    }

    /// Keeps (or not) the pressure map of every frame.
    pub fn keep_frame_maps(mut self, keep: bool) -> Self {
        self.keep_frame_maps = keep;
        self
    }

    /// Checks that every value is usable.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "pressure film: {name} must be positive and finite, got {v}"
                ))
            }
        };
        positive("side_m", self.side_m)?;
        positive("sensels_per_cm2", self.sensels_per_cm2)?;
        if let Some(p) = self.saturation_pa {
            positive("saturation_pa", p)?;
        }
        if let Some(rate) = self.frame_rate_hz {
            positive("frame_rate_hz", rate)?;
        }
        if let FramePhase::Offset(phase) = self.phase {
            if !phase.is_finite() {
                return Err(format!("pressure film: phase must be finite, got {phase}"));
            }
        }
        if !self.centre_m.0.is_finite() || !self.centre_m.1.is_finite() {
            return Err("pressure film: centre_m must be finite".into());
        }
        if !self.clock_origin_s.is_finite() {
            return Err("pressure film: clock_origin_s must be finite".into());
        }
        if !(self.contact_threshold_pa.is_finite() && self.contact_threshold_pa >= 0.0) {
            return Err(format!(
                "pressure film: contact_threshold_pa must be ≥ 0, got {}",
                self.contact_threshold_pa
            ));
        }
        if !(self.sensitivity_pa.is_finite() && self.sensitivity_pa >= 0.0) {
            return Err(format!(
                "pressure film: sensitivity_pa must be ≥ 0, got {}",
                self.sensitivity_pa
            ));
        }
        if self.sensels_per_side() > 4096 {
            return Err("pressure film: more than 4096 sensels per side".into());
        }
        Ok(())
    }

    /// Sensels along each side: the side over the nominal pitch, rounded (44 for the 5250).
    pub fn sensels_per_side(&self) -> usize {
        let nominal_pitch_m = 0.01 / self.sensels_per_cm2.sqrt();
        ((self.side_m / nominal_pitch_m).round() as usize).max(1)
    }

    /// The sensel grid this configuration describes.
    pub fn grid(&self) -> SenselGrid {
        let n = self.sensels_per_side();
        SenselGrid {
            sensels_per_side: n,
            pitch_m: self.side_m / n as f64,
            x_min_m: self.centre_m.0 - 0.5 * self.side_m,
            y_min_m: self.centre_m.1 - 0.5 * self.side_m,
        }
    }

    /// Frame period (s), `None` when every step is a frame.
    pub fn frame_period_s(&self) -> Option<f64> {
        self.frame_rate_hz.map(|rate| 1.0 / rate)
    }

    /// Phase of the frame clock in [0, period) (s); 0 when every step is a frame.
    pub fn phase_s(&self) -> f64 {
        let Some(period) = self.frame_period_s() else {
            return 0.0;
        };
        match self.phase {
            FramePhase::Seeded(seed) => unit_from_seed(seed) * period,
            FramePhase::Offset(phase) => phase.rem_euclid(period),
        }
    }
}

/// A uniform number in [0, 1) fixed by `seed`: the first output of SplitMix64.
fn unit_from_seed(seed: u64) -> f64 {
    crate::rng::SplitMix64::new(seed).next_f64()
}

/// What one frame records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Frame {
    /// Frame number from the start of the record.
    pub index: usize,
    /// Reading instant (scan, every step) or centre of the exposure period (s).
    pub time_s: f64,
    /// Σ pressure × sensel area, after saturation (N).
    pub total_force_n: f64,
    /// Area of the sensels above the contact threshold (m²).
    pub contact_area_m2: f64,
    /// Highest sensel pressure (Pa).
    pub peak_stress_pa: f64,
}

/// The record of a film in numbers, fit for a summary file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilmSummary {
    /// How frames were formed.
    pub sampling: FrameSampling,
    /// Frames per second; `None` when every step is a frame.
    pub frame_rate_hz: Option<f64>,
    /// Phase of the frame clock (s).
    pub phase_s: f64,
    /// Sensels along each side.
    pub sensels_per_side: usize,
    /// Side of one sensel (m).
    pub sensel_pitch_m: f64,
    /// Clipping pressure (Pa).
    pub saturation_pa: Option<f64>,
    /// Steps recorded.
    pub step_count: usize,
    /// Frames recorded.
    pub frame_count: usize,
    /// Highest applied total force over the steps, before the sensor (N).
    pub true_peak_force_n: f64,
    /// Time of the highest applied total force (s).
    pub true_peak_time_s: f64,
    /// Highest frame total force (N).
    pub recorded_peak_force_n: f64,
    /// Time of the frame with the highest total force (s).
    pub recorded_peak_time_s: f64,
    /// Contact area of that frame (m²).
    pub recorded_peak_contact_area_m2: f64,
    /// Highest sensel pressure over all frames (Pa).
    pub recorded_peak_stress_pa: f64,
    /// Recorded over true peak force; `None` if nothing was applied.
    pub peak_ratio: Option<f64>,
    /// ∫ applied total force dt over the steps (N s).
    pub applied_impulse_ns: f64,
    /// Σ frame force × frame period (exact for exposures, a rectangle-rule estimate for
    /// scans), or ∫ over the frames when every step is one (N s).
    pub recorded_impulse_ns: f64,
    /// ∫ force falling outside the sensing area dt (N s).
    pub lost_impulse_ns: f64,
    /// Highest force outside the sensing area at one step (N).
    pub peak_lost_force_n: f64,
    /// Patches wholly outside the sensing area, summed over steps.
    pub loads_outside: u64,
    /// Patches straddling the edge of the sensing area, summed over steps.
    pub loads_across_edge: u64,
}

/// The whole record: summary, frames and the pressure map of the peak frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilmRecord {
    /// The configuration the film ran with.
    pub config: FilmConfig,
    /// The record in numbers.
    pub summary: FilmSummary,
    /// Every frame.
    pub frames: Vec<Frame>,
    /// Pressure map of the frame with the highest total force.
    pub peak_map: Option<PressureMap>,
}

/// The state of the last step the film saw.
#[derive(Debug, Clone, Copy)]
struct LastStep {
    time_s: f64,
    applied_force_n: f64,
    lost_force_n: f64,
}

/// A virtual pressure film fed with contact loads step by step.
#[derive(Debug, Clone)]
pub struct PressureFilm {
    config: FilmConfig,
    grid: SenselGrid,
    spreader: PatchSpreader,
    phase_s: f64,
    saturation_force_n: f64,
    /// Raw (unclipped) force per sensel at the previous and at the current step (N).
    previous_forces: SparseSensels,
    current_forces: SparseSensels,
    /// ∫ clipped force dt of the exposure under way (N s).
    exposure: SparseSensels,
    /// Next frame number of the frame clock (counted from the clock origin).
    next_clock_frame: Option<i64>,
    last_step: Option<LastStep>,
    frames: Vec<Frame>,
    frame_maps: Vec<PressureMap>,
    /// Index of the frame with the highest total force (the first of equals).
    peak_frame: Option<usize>,
    peak_map: Option<PressureMap>,
    true_force_series: Vec<(f64, f64)>,
    step_count: usize,
    true_peak: (f64, f64),
    applied_impulse_ns: f64,
    lost_impulse_ns: f64,
    peak_lost_force_n: f64,
    loads_outside: u64,
    loads_across_edge: u64,
    /// Scratch list of (sensel, clipped force) of the frame being formed.
    frame_entries: Vec<(usize, f64)>,
    /// Force of the last step on sensels below the sensitivity, which read nothing (N).
    unsensed_force_n: f64,
}

impl PressureFilm {
    /// A blank film; fails if the configuration is not usable.
    pub fn new(config: FilmConfig) -> Result<Self, String> {
        config.validate()?;
        let grid = config.grid();
        let count = grid.sensel_count();
        let saturation_force_n = config
            .saturation_pa
            .map_or(f64::INFINITY, |p| p * grid.sensel_area_m2());
        Ok(Self {
            phase_s: config.phase_s(),
            spreader: PatchSpreader::new(grid),
            grid,
            saturation_force_n,
            previous_forces: SparseSensels::new(count),
            current_forces: SparseSensels::new(count),
            exposure: SparseSensels::new(count),
            next_clock_frame: None,
            last_step: None,
            frames: Vec::new(),
            frame_maps: Vec::new(),
            peak_frame: None,
            peak_map: None,
            true_force_series: Vec::new(),
            step_count: 0,
            true_peak: (0.0, f64::NAN),
            applied_impulse_ns: 0.0,
            lost_impulse_ns: 0.0,
            peak_lost_force_n: 0.0,
            loads_outside: 0,
            loads_across_edge: 0,
            frame_entries: Vec::new(),
            unsensed_force_n: 0.0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &FilmConfig {
        &self.config
    }

    /// The sensel grid.
    pub fn grid(&self) -> SenselGrid {
        self.grid
    }

    /// Phase of the frame clock in [0, period) (s).
    pub fn phase_s(&self) -> f64 {
        self.phase_s
    }

    /// Feeds the loads on the film at `time_s`; times must increase from call to call.
    /// Non-positive forces are ignored (the film senses compression only).
    pub fn record_step(&mut self, time_s: f64, loads: &[PointLoad]) -> Result<(), String> {
        if !time_s.is_finite() {
            return Err(format!("pressure film: step time {time_s} is not finite"));
        }
        if let Some(last) = self.last_step {
            if time_s <= last.time_s {
                return Err(format!(
                    "pressure film: step time {time_s} s does not follow {} s",
                    last.time_s
                ));
            }
        }
        std::mem::swap(&mut self.previous_forces, &mut self.current_forces);
        self.current_forces.clear();
        let (mut applied, mut lost) = (0.0, 0.0);
        for load in loads {
            let force = load.normal_force_n;
            if !force.is_finite() || !load.x_m.is_finite() || !load.y_m.is_finite() {
                return Err(format!("pressure film: load {load:?} is not finite"));
            }
            if force <= 0.0 {
                continue;
            }
            applied += force;
            let outside = self.spreader.deposit(
                load.x_m,
                load.y_m,
                force,
                load.contact_radius_m,
                &mut self.current_forces,
            );
            if outside > 0.0 {
                lost += outside;
                if outside >= force {
                    self.loads_outside += 1;
                } else {
                    self.loads_across_edge += 1;
                }
            }
        }
        self.unsensed_force_n = self.drop_unsensed();
        self.account_true_force(time_s, applied, lost);
        match self.last_step {
            None => self.start_clock(time_s),
            Some(last) => self.sample_interval(last.time_s, time_s),
        }
        self.last_step = Some(LastStep {
            time_s,
            applied_force_n: applied,
            lost_force_n: lost,
        });
        Ok(())
    }

    /// Force of the last step on sensels whose area-averaged pressure stayed below the
    /// sensitivity, and so was not recorded (N).
    pub fn unsensed_force_n(&self) -> f64 {
        self.unsensed_force_n
    }

    /// Zeroes the sensels of this step below the sensitivity; returns the force they held.
    fn drop_unsensed(&mut self) -> f64 {
        if self.config.sensitivity_pa <= 0.0 {
            return 0.0;
        }
        let floor_force = self.config.sensitivity_pa * self.grid.sensel_area_m2();
        let mut unsensed = 0.0;
        let sensels = &mut self.current_forces;
        for &i in &sensels.touched {
            let force = sensels.values[i];
            if force < floor_force {
                unsensed += force;
                sensels.values[i] = 0.0;
            }
        }
        unsensed
    }

    fn account_true_force(&mut self, time_s: f64, applied: f64, lost: f64) {
        if let Some(last) = self.last_step {
            let dt = time_s - last.time_s;
            self.applied_impulse_ns += 0.5 * dt * (last.applied_force_n + applied);
            self.lost_impulse_ns += 0.5 * dt * (last.lost_force_n + lost);
        }
        if self.step_count == 0 || applied > self.true_peak.0 {
            self.true_peak = (applied, time_s);
        }
        self.peak_lost_force_n = self.peak_lost_force_n.max(lost);
        self.true_force_series.push((time_s, applied));
        self.step_count += 1;
    }

    /// Frame instants are origin + phase + k × period.
    fn clock_time(&self, frame: i64) -> f64 {
        let period = self
            .config
            .frame_period_s()
            .expect("only called with a frame rate");
        self.config.clock_origin_s + self.phase_s + frame as f64 * period
    }

    /// At the first step: the first frame is the first instant (scan) or the first whole
    /// period (exposure) at or after it.
    fn start_clock(&mut self, time_s: f64) {
        let Some(period) = self.config.frame_period_s() else {
            self.emit_every_step_frame(time_s);
            return;
        };
        let from_clock = (time_s - self.config.clock_origin_s - self.phase_s) / period;
        let mut frame = from_clock.ceil() as i64;
        // Rounding may put the instant just before the step.
        while self.clock_time(frame) < time_s {
            frame += 1;
        }
        self.next_clock_frame = Some(frame);
        if self.config.sampling == FrameSampling::Scan && self.clock_time(frame) == time_s {
            self.emit_scan_frame(frame, 1.0);
            self.next_clock_frame = Some(frame + 1);
        }
    }

    fn sample_interval(&mut self, t0: f64, t1: f64) {
        let Some(period) = self.config.frame_period_s() else {
            self.emit_every_step_frame(t1);
            return;
        };
        let mut frame = self
            .next_clock_frame
            .expect("clock started at the first step");
        match self.config.sampling {
            FrameSampling::Scan => {
                while self.clock_time(frame) <= t1 {
                    let weight = (self.clock_time(frame) - t0) / (t1 - t0);
                    self.emit_scan_frame(frame, weight.clamp(0.0, 1.0));
                    frame += 1;
                }
            }
            FrameSampling::Exposure => {
                let mut a = t0.max(self.clock_time(frame));
                while a < t1 {
                    let frame_end = self.clock_time(frame + 1);
                    let b = t1.min(frame_end);
                    self.expose(t0, t1, a, b);
                    if b >= frame_end {
                        self.emit_exposure_frame(frame, period);
                        frame += 1;
                    }
                    a = b;
                }
            }
        }
        self.next_clock_frame = Some(frame);
    }

    fn clip(&self, force: f64) -> f64 {
        force.min(self.saturation_force_n)
    }

    /// Adds ∫ over [a, b] ⊂ [t0, t1] of the clipped sensel forces, linear between steps.
    fn expose(&mut self, t0: f64, t1: f64, a: f64, b: f64) {
        let weight = (0.5 * (a + b) - t0) / (t1 - t0);
        let dt = b - a;
        for k in 0..self.previous_forces.touched().len() {
            let i = self.previous_forces.touched()[k];
            let before = self.clip(self.previous_forces.get(i));
            let after = self.clip(self.current_forces.get(i));
            self.exposure
                .add(i, dt * (before + weight * (after - before)));
        }
        for k in 0..self.current_forces.touched().len() {
            let i = self.current_forces.touched()[k];
            if !self.previous_forces.is_touched(i) {
                let after = self.clip(self.current_forces.get(i));
                self.exposure.add(i, dt * weight * after);
            }
        }
    }

    fn emit_every_step_frame(&mut self, time_s: f64) {
        self.frame_entries.clear();
        for &i in self.current_forces.touched() {
            let force = self.current_forces.get(i).min(self.saturation_force_n);
            self.frame_entries.push((i, force));
        }
        self.finish_frame(time_s);
    }

    /// A reading at weight `weight` of the way from the previous to the current step; the
    /// sensel clips the pressure it sees at that instant.
    fn emit_scan_frame(&mut self, clock_frame: i64, weight: f64) {
        self.frame_entries.clear();
        let (previous, current) = (&self.previous_forces, &self.current_forces);
        for &i in previous.touched() {
            let force = previous.get(i) + weight * (current.get(i) - previous.get(i));
            self.frame_entries
                .push((i, force.min(self.saturation_force_n)));
        }
        for &i in current.touched() {
            if !previous.is_touched(i) {
                let force = weight * current.get(i);
                self.frame_entries
                    .push((i, force.min(self.saturation_force_n)));
            }
        }
        let time_s = self.clock_time(clock_frame);
        self.finish_frame(time_s);
    }

    fn emit_exposure_frame(&mut self, clock_frame: i64, period: f64) {
        self.frame_entries.clear();
        for &i in self.exposure.touched() {
            self.frame_entries.push((i, self.exposure.get(i) / period));
        }
        self.exposure.clear();
        let time_s = self.clock_time(clock_frame) + 0.5 * period;
        self.finish_frame(time_s);
    }

    /// Turns the entries of the frame being formed into a [`Frame`], and its map into the
    /// peak map when it beats the peak so far.
    fn finish_frame(&mut self, time_s: f64) {
        let area = self.grid.sensel_area_m2();
        let threshold_force = self.config.contact_threshold_pa * area;
        let mut total_force_n = 0.0;
        let mut loaded = 0usize;
        let mut peak_force = 0.0f64;
        for &(_, force) in &self.frame_entries {
            total_force_n += force;
            if force > threshold_force {
                loaded += 1;
            }
            peak_force = peak_force.max(force);
        }
        let frame = Frame {
            index: self.frames.len(),
            time_s,
            total_force_n,
            contact_area_m2: loaded as f64 * area,
            peak_stress_pa: peak_force / area,
        };
        let is_peak = self
            .peak_frame
            .is_none_or(|k| total_force_n > self.frames[k].total_force_n);
        if is_peak || self.config.keep_frame_maps {
            let map = self.entries_map(time_s);
            if self.config.keep_frame_maps {
                self.frame_maps.push(map.clone());
            }
            if is_peak {
                self.peak_map = Some(map);
            }
        }
        if is_peak {
            self.peak_frame = Some(frame.index);
        }
        self.frames.push(frame);
    }

    fn entries_map(&self, time_s: f64) -> PressureMap {
        let area = self.grid.sensel_area_m2();
        let mut pressure_pa = vec![0.0; self.grid.sensel_count()];
        for &(i, force) in &self.frame_entries {
            pressure_pa[i] += force / area;
        }
        PressureMap {
            grid: self.grid,
            time_s,
            pressure_pa,
        }
    }

    /// The frame with the highest total force (the first of equals); a blank frame before
    /// any is recorded.
    pub fn recorded_peak(&self) -> Frame {
        self.peak_frame.map_or(
            Frame {
                index: 0,
                time_s: f64::NAN,
                total_force_n: 0.0,
                contact_area_m2: 0.0,
                peak_stress_pa: 0.0,
            },
            |k| self.frames[k],
        )
    }

    /// Every frame so far.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// Pressure map of every frame, if the configuration keeps them (else empty).
    pub fn frame_maps(&self) -> &[PressureMap] {
        &self.frame_maps
    }

    /// Pressure map of the frame with the highest total force.
    pub fn peak_map(&self) -> Option<&PressureMap> {
        self.peak_map.as_ref()
    }

    /// (time, applied total force) at every step, before the sensor.
    pub fn true_force_series(&self) -> &[(f64, f64)] {
        &self.true_force_series
    }

    /// The record so far in numbers.
    pub fn summary(&self) -> FilmSummary {
        let peak = self.recorded_peak();
        let recorded_impulse_ns = match self.config.frame_period_s() {
            Some(period) => self.frames.iter().map(|f| f.total_force_n).sum::<f64>() * period,
            None => self
                .frames
                .windows(2)
                .map(|w| {
                    0.5 * (w[1].time_s - w[0].time_s) * (w[0].total_force_n + w[1].total_force_n)
                })
                .sum(),
        };
        FilmSummary {
            sampling: self.config.sampling,
            frame_rate_hz: self.config.frame_rate_hz,
            phase_s: self.phase_s,
            sensels_per_side: self.grid.sensels_per_side,
            sensel_pitch_m: self.grid.pitch_m,
            saturation_pa: self.config.saturation_pa,
            step_count: self.step_count,
            frame_count: self.frames.len(),
            true_peak_force_n: self.true_peak.0,
            true_peak_time_s: self.true_peak.1,
            recorded_peak_force_n: peak.total_force_n,
            recorded_peak_time_s: peak.time_s,
            recorded_peak_contact_area_m2: peak.contact_area_m2,
            recorded_peak_stress_pa: self
                .frames
                .iter()
                .map(|f| f.peak_stress_pa)
                .fold(0.0, f64::max),
            peak_ratio: (self.true_peak.0 > 0.0).then(|| peak.total_force_n / self.true_peak.0),
            applied_impulse_ns: self.applied_impulse_ns,
            recorded_impulse_ns,
            lost_impulse_ns: self.lost_impulse_ns,
            peak_lost_force_n: self.peak_lost_force_n,
            loads_outside: self.loads_outside,
            loads_across_edge: self.loads_across_edge,
        }
    }

    /// The whole record, consuming the film.
    pub fn into_record(self) -> FilmRecord {
        FilmRecord {
            summary: self.summary(),
            config: self.config,
            frames: self.frames,
            peak_map: self.peak_map,
        }
    }
}
