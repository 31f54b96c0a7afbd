//! The pressure film under the contacts between two materials, as the study's Tekscan film
//! lay under a thin soil layer: each step the contacts of the pressing material (the pot) on
//! the pressed one (the soil) are binned into the film's sensels, and the film records what
//! it would (its frame clock, saturation, losses off its edge; see
//! [`crate::instruments::film`]).
//!
//! Under the soil layer the film feels the net vertical push of each sensel's patch: with
//! cohesion some contacts pull while others push, so the signed forces are summed per sensel
//! and only a net push is recorded, at the sensel's force-weighted centre. The total recorded
//! each step is also kept, to read the film at every frame phase afterwards
//! ([`scan_reading_over_phases`]).

use super::{Moment, Probe};
use crate::dem::world::World;
use crate::instruments::{FilmConfig, FrameSampling, PointLoad, PressureFilm, SenselGrid};
use crate::io::binary::{Decoder, Encoder, Persist};
use serde::{Deserialize, Serialize};

/// Settings of the virtual pressure film.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FilmSpec {
    /// Frames per second (0: every step).
    #[serde(default = "default_rate")]
    pub frame_rate_hz: f64,
    /// "scan" (instantaneous frames) or "exposure" (frame means).
    #[serde(default = "default_sampling")]
    pub sampling: String,
    /// Seed of the frame clock's phase.
    #[serde(default)]
    pub seed: u64,
    /// Saturation pressure, Pa (0: none).
    #[serde(default = "default_saturation")]
    pub saturation_pa: f64,
    /// Thickness of the soil layer over the film, m (0: the film is the surface). The
    /// study's film lay on plastic wrap under a thin layer of soil.
    #[serde(default)]
    pub layer_thickness: f64,
    /// How far a load spreads per unit depth of that layer (0.5: the 2:1 rule of
    /// foundation engineering): each contact presses on a disc of radius slope × thickness.
    #[serde(default = "default_spread_slope")]
    pub layer_spread_slope: f64,
    /// Sensel density, sensels per cm² (the 5250's 3.2: a 5.6 mm pitch). Each sensel reads
    /// the pressure averaged over its area.
    #[serde(default = "default_sensel_density")]
    pub sensels_per_cm2: f64,
    /// Pressure below which a sensel reads nothing, Pa (0: it senses any pressure).
    #[serde(default)]
    pub sensitivity_pa: f64,
}

fn default_sensel_density() -> f64 {
    crate::instruments::film::TEKSCAN_5250_SENSELS_PER_CM2
}

fn default_spread_slope() -> f64 {
    0.5
}

fn default_rate() -> f64 {
    100.0
}
fn default_sampling() -> String {
    "scan".into()
}
fn default_saturation() -> f64 {
    0.179e6
}

impl Default for FilmSpec {
    fn default() -> Self {
        Self {
            frame_rate_hz: default_rate(),
            sampling: default_sampling(),
            seed: 0,
            saturation_pa: default_saturation(),
            layer_thickness: 0.0,
            layer_spread_slope: default_spread_slope(),
            sensels_per_cm2: default_sensel_density(),
            sensitivity_pa: 0.0,
        }
    }
}

impl FilmSpec {
    /// Checks ranges; `at` names the file, `table` the table the film's keys are in.
    pub fn validate(&self, at: &str, table: &str) -> Result<(), String> {
        if !(self.frame_rate_hz >= 0.0 && self.frame_rate_hz.is_finite()) {
            return Err(format!(
                "{at}: key '{table}.frame_rate_hz': found {}, expected ≥ 0 (0: every step)",
                self.frame_rate_hz
            ));
        }
        for (key, value) in [
            ("layer_thickness", self.layer_thickness),
            ("layer_spread_slope", self.layer_spread_slope),
            ("sensitivity_pa", self.sensitivity_pa),
        ] {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(format!(
                    "{at}: key '{table}.{key}': found {value}, expected a value ≥ 0"
                ));
            }
        }
        if !(self.sensels_per_cm2 > 0.0 && self.sensels_per_cm2.is_finite()) {
            return Err(format!(
                "{at}: key '{table}.sensels_per_cm2': found {}, expected a value > 0",
                self.sensels_per_cm2
            ));
        }
        if !matches!(self.sampling.as_str(), "scan" | "exposure") {
            return Err(format!(
                "{at}: key '{table}.sampling': found \"{}\", expected \"scan\" or \"exposure\"",
                self.sampling
            ));
        }
        Ok(())
    }

    /// Radius over which the layer spreads each contact's load, m.
    pub fn spread_radius(&self) -> f64 {
        self.layer_thickness * self.layer_spread_slope
    }

    /// Whether the film scans at a frame rate (its reading then depends on the frame phase).
    pub fn scans(&self) -> bool {
        self.frame_rate_hz > 0.0 && self.sampling == "scan"
    }

    /// The film these settings describe, a Tekscan 5250 centred at (x, y).
    pub fn film(&self, x: f64, y: f64) -> Result<PressureFilm, String> {
        let config = FilmConfig::tekscan_5250()
            .centred_at(x, y)
            .phase_seed(self.seed)
            .sensel_density(self.sensels_per_cm2)
            .sensitivity(self.sensitivity_pa)
            .sampling(if self.sampling == "scan" {
                FrameSampling::Scan
            } else {
                FrameSampling::Exposure
            })
            .saturation(if self.saturation_pa > 0.0 {
                Some(self.saturation_pa)
            } else {
                None
            });
        let config = if self.frame_rate_hz > 0.0 {
            config.frame_rate(Some(self.frame_rate_hz))
        } else {
            config.every_step()
        };
        PressureFilm::new(config)
    }
}

/// A film fed each step with the contacts of `pressing` on `pressed`.
pub struct FilmFeed {
    /// The film.
    pub film: PressureFilm,
    grid: SenselGrid,
    pressing: u16,
    pressed: u16,
    /// Per sensel: net downward force, force-weighted x and y, weight.
    net: Vec<(f64, f64, f64, f64)>,
    loads: Vec<PointLoad>,
    /// Total force the film recorded at each step (before its frame clock and saturation).
    force_history: Vec<f64>,
    /// This step's total recorded force, N.
    total: f64,
    /// This step's signed vertical force of every contact, pulls included, N.
    signed_total: f64,
    /// Radius each sensel's net load is spread over by a layer above the film, m.
    spread_radius: f64,
}

impl FilmFeed {
    /// This feed with each load spread over a disc of `radius` (a layer over the film).
    pub fn with_spread_radius(mut self, radius: f64) -> Self {
        self.spread_radius = radius.max(0.0);
        self
    }

    /// A feed of `film` with the contacts of material `pressing` on material `pressed`.
    pub fn new(film: PressureFilm, pressing: u16, pressed: u16) -> Self {
        let grid = film.grid();
        Self {
            net: vec![(0.0, 0.0, 0.0, 0.0); grid.sensel_count()],
            film,
            grid,
            pressing,
            pressed,
            loads: Vec::new(),
            force_history: Vec::new(),
            spread_radius: 0.0,
            total: 0.0,
            signed_total: 0.0,
        }
    }

    /// This step's total recorded force (net pushes on the film and pushes off it), N.
    pub fn total_force(&self) -> f64 {
        self.total
    }

    /// This step's signed vertical force of every contact between the two materials, N.
    pub fn signed_force(&self) -> f64 {
        self.signed_total
    }

    /// The total recorded at each step so far.
    pub fn force_history(&self) -> &[f64] {
        &self.force_history
    }
}

impl Probe for FilmFeed {
    fn observe(&mut self, world: &World, at: Moment) -> Result<(), String> {
        let (pressing, pressed) = (self.pressing, self.pressed);
        self.loads.clear();
        let p = &world.particles;
        self.net.iter_mut().for_each(|c| *c = (0.0, 0.0, 0.0, 0.0));
        let mut signed_total = 0.0;
        for c in world.contact_loads_where(|a, b| {
            (a == pressing && b == pressed) || (a == pressed && b == pressing)
        }) {
            let pressing_is_i = p.material[c.i as usize] == pressing;
            let on_pressed = if pressing_is_i {
                -c.force_on_i
            } else {
                c.force_on_i
            };
            let down = -on_pressed.z;
            signed_total += down;
            match self.grid.sensel_at(c.point.x, c.point.y) {
                Some(k) => {
                    let cell = &mut self.net[k];
                    cell.0 += down;
                    cell.1 += down.abs() * c.point.x;
                    cell.2 += down.abs() * c.point.y;
                    cell.3 += down.abs();
                }
                // Off the film: passed on so that the film counts it as lost.
                None if down > 0.0 => self.loads.push(PointLoad::new(
                    c.point.x,
                    c.point.y,
                    down,
                    self.spread_radius,
                )),
                None => {}
            }
        }
        for &(f, wx, wy, w) in &self.net {
            if f > 0.0 && w > 0.0 {
                self.loads
                    .push(PointLoad::new(wx / w, wy / w, f, self.spread_radius));
            }
        }
        self.film.record_step(at.time, &self.loads)?;
        // What sensels below the film's sensitivity carried is not recorded.
        let total: f64 =
            self.loads.iter().map(|l| l.normal_force_n).sum::<f64>() - self.film.unsensed_force_n();
        self.force_history.push(total);
        self.total = total;
        self.signed_total = signed_total;
        Ok(())
    }

    fn save(&self, out: &mut Encoder) {
        self.film.save_state(out);
        self.force_history.save(out);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        self.film.restore_state(input)?;
        self.force_history = Persist::load(input)?;
        Ok(())
    }
}

/// What a scanning film at `rate_hz` reads as the peak of the total force `history` (one
/// value per step of `dt`), over 100 evenly spaced frame phases: (mean, least, largest). The
/// recorded peak of one run depends on where its frames fall; repeats of the real test fall
/// anywhere, so the mean is what their average compares with. Saturation and loads off the
/// film are left out here (the film itself applies them to the seeded phase it records).
pub fn scan_reading_over_phases(history: &[f64], dt: f64, rate_hz: f64) -> (f64, f64, f64) {
    if history.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let period = 1.0 / rate_hz;
    let phases = 100;
    let duration = history.len() as f64 * dt;
    let readings: Vec<f64> = (0..phases)
        .map(|i| {
            let mut t = period * i as f64 / phases as f64;
            let mut best: f64 = 0.0;
            while t < duration {
                let k = ((t / dt) as usize).min(history.len() - 1);
                best = best.max(history[k]);
                t += period;
            }
            best
        })
        .collect();
    let mean = readings.iter().sum::<f64>() / phases as f64;
    let lo = readings.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = readings.iter().copied().fold(0.0, f64::max);
    (mean, lo, hi)
}
