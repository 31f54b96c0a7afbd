//! The study's friction test, in simulation: the pot is set down on the soil bed, and the bed
//! is tilted slowly until the pot slides; the static friction coefficient is μ = tan φ at the
//! onset of sliding.
//!
//! Tilting the bed is done by turning gravity (about the y axis) at the tilt rate, which is the
//! same thing in the bed's frame. The bed is held as a rigid rough surface while it tilts (its
//! particles sleep and nothing wakes them), so only the pot responds. The onset is the first
//! moment the pot's base has travelled `slide_distance` down the slope since the tilt began
//! (a distance, so that the settling pot's tremor is not taken for sliding); if the pot's top
//! travels a quarter of the pot's height while its base has gone less than half the slide
//! distance, the pot is reported as tipping over instead (a tall pot
//! on a narrow base tips before it slides: use a low block cut from the substrate, as
//! `scenarios/incline.toml` does).

use super::run_loop::{self, Experiment, Finished, Flow, Stepping};
use crate::builders::pot_on_soil::{assemble, PotOnSoil, PotOnSoilSpec};
use crate::dem::world::World;
use crate::dem::Vec3;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::probes::Moment;
use crate::run::{RunControl, RunError, RunOptions, Summary};
use crate::scenario::kinds::{from_table, KindSchema, KindSettings, RunSize};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The `[incline]` table of an incline scenario.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InclineSpec {
    /// Tilt at which the turning starts, degrees.
    #[serde(default = "default_start")]
    pub start_angle_deg: f64,
    /// Tilt at which the run gives up, degrees.
    #[serde(default = "default_max")]
    pub max_angle_deg: f64,
    /// Tilt rate, degrees per second.
    #[serde(default = "default_rate")]
    pub rate_deg_s: f64,
    /// Time the pot is given to come to rest on the level bed before the tilt, s: at least
    /// this long, and on until it is at rest (`rest_speed`) or `max_settle_time` has passed.
    #[serde(default = "default_settle")]
    pub settle_time: f64,
    /// The pot's root-mean-square particle speed below which it is at rest on the level bed,
    /// m/s: a pot still ringing from being set down (an adhesive contact snaps it onto the
    /// bed) walks its base past the slide distance on a slope of a degree.
    #[serde(default = "default_rest_speed")]
    pub rest_speed: f64,
    /// Longest the pot is given to come to rest, s; past it the tilt begins anyway and the
    /// summary says the pot had not come to rest (`settled_at_rest`).
    #[serde(default = "default_max_settle")]
    pub max_settle_time: f64,
    /// Down-slope travel of the pot's base (since the tilt began) that counts as sliding, m.
    #[serde(default = "default_slide_distance")]
    pub slide_distance: f64,
}

fn default_start() -> f64 {
    20.0
}
fn default_max() -> f64 {
    60.0
}
fn default_rate() -> f64 {
    20.0
}
fn default_settle() -> f64 {
    0.1
}
fn default_slide_distance() -> f64 {
    1e-3
}
fn default_rest_speed() -> f64 {
    5e-3
}
fn default_max_settle() -> f64 {
    1.0
}

impl Default for InclineSpec {
    fn default() -> Self {
        Self {
            start_angle_deg: default_start(),
            max_angle_deg: default_max(),
            rate_deg_s: default_rate(),
            settle_time: default_settle(),
            rest_speed: default_rest_speed(),
            max_settle_time: default_max_settle(),
            slide_distance: default_slide_distance(),
        }
    }
}

impl InclineSpec {
    /// Checks ranges; `at` names the scenario file.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "{at}: key 'incline.{key}': found {found}, expected {expected}"
            ))
        };
        if !(0.0..90.0).contains(&self.start_angle_deg) {
            return bad(
                "start_angle_deg",
                self.start_angle_deg,
                "an angle in [0, 90)",
            );
        }
        if !(self.max_angle_deg > self.start_angle_deg && self.max_angle_deg < 90.0) {
            return bad(
                "max_angle_deg",
                self.max_angle_deg,
                "an angle above start_angle_deg and below 90",
            );
        }
        if !(self.rate_deg_s > 0.0 && self.rate_deg_s.is_finite()) {
            return bad(
                "rate_deg_s",
                self.rate_deg_s,
                "a rate > 0 (degrees per second)",
            );
        }
        if !(self.settle_time >= 0.0 && self.settle_time.is_finite()) {
            return bad("settle_time", self.settle_time, "≥ 0 (s)");
        }
        if self.rest_speed.is_nan() || self.rest_speed <= 0.0 {
            return bad("rest_speed", self.rest_speed, "a speed > 0 (m/s)");
        }
        if !(self.max_settle_time >= self.settle_time && self.max_settle_time.is_finite()) {
            return bad(
                "max_settle_time",
                self.max_settle_time,
                "a time ≥ settle_time (s)",
            );
        }
        if !(self.slide_distance > 0.0 && self.slide_distance.is_finite()) {
            return bad("slide_distance", self.slide_distance, "a distance > 0 (m)");
        }
        Ok(())
    }
}

/// How the tilt test ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Onset {
    /// The pot slid: μ = tan φ.
    Slide,
    /// The pot tipped over before sliding.
    Tip,
    /// Neither happened up to the largest tilt.
    None,
}

/// The settings of an incline scenario: the pot, the bed and the set-down height (`[drop]`:
/// `height` and the pot-on-soil recipe's keys) and the tilt (`[incline]`).
#[derive(Clone, Debug, Serialize)]
pub struct InclineSettings {
    /// The `[drop]` table.
    pub drop: SetDown,
    /// The `[incline]` table.
    pub incline: InclineSpec,
}

/// The `[drop]` table of an incline scenario.
#[derive(Clone, Debug, Serialize)]
pub struct SetDown {
    /// Height above the bed from which the pot is set down, m.
    pub height: f64,
    /// The pot, the bed, their bonds and the bed's relaxation.
    #[serde(flatten)]
    pub assembly: PotOnSoilSpec,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SetDownKeys {
    height: f64,
}

fn parse(mut tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    let drop = match tables.remove("drop") {
        Some(toml::Value::Table(t)) => t,
        _ => {
            return Err(format!(
                "{at}: key 'drop': missing; kind = \"incline\" needs a [drop] table (the pot, the bed, the set-down height)"
            ))
        }
    };
    let (own, assembly) = PotOnSoilSpec::split_from(drop, at, "drop", &["height"])?;
    let keys: SetDownKeys = from_table(own, at, "drop")?;
    if !(keys.height > 0.0 && keys.height.is_finite()) {
        return Err(format!(
            "{at}: key 'drop.height': found {}, expected a height > 0 (m)",
            keys.height
        ));
    }
    let incline: InclineSpec = match tables.remove("incline") {
        Some(toml::Value::Table(t)) => from_table(t, at, "incline")?,
        Some(other) => {
            return Err(format!(
                "{at}: key 'incline': expected a table, found {}",
                other.type_str()
            ))
        }
        None => InclineSpec::default(),
    };
    incline.validate(at)?;
    Ok(Arc::new(InclineSettings {
        drop: SetDown {
            height: keys.height,
            assembly,
        },
        incline,
    }))
}

inventory::submit! {
    KindSchema {
        name: "incline",
        summary: "the study's friction test: the pot set down on the bed, the bed tilted until the pot slides (μ = tan φ) or tips",
        tables: &["drop", "incline"],
        parse,
    }
}

impl KindSettings for InclineSettings {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        }
    }

    fn describe(&self) -> Option<String> {
        Some(format!(
            "pot set down from {} m, tilted from {}° to {}° at {}°/s (soil bed and pot are built or read from the cache at run time)",
            self.drop.height,
            self.incline.start_angle_deg,
            self.incline.max_angle_deg,
            self.incline.rate_deg_s
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        let mut tilt = Tilt {
            scenario,
            settings: self,
            on: None,
        };
        run_loop::run(&mut tilt, scenario, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        // After the set-down (the assembly's relaxation and the settling), the tilt to its
        // largest angle.
        let (particles, dt) =
            crate::builders::pot_on_soil::estimated_size(scenario, &self.drop.assembly).ok()?;
        let tilt = &self.incline;
        let time = self.drop.assembly.soil_relax_time
            + tilt.settle_time
            + (tilt.max_angle_deg - tilt.start_angle_deg) / tilt.rate_deg_s;
        Some(RunSize {
            particles,
            steps: (time / dt).ceil(),
        })
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The tilt test on the run loop.
struct Tilt<'a> {
    scenario: &'a Scenario,
    settings: &'a InclineSettings,
    on: Option<Tilting>,
}

/// What the tilt test measures with once the pot rests on the level bed.
struct Tilting {
    g: f64,
    dt: f64,
    n_soil: u32,
    pot_mass: f64,
    facts: serde_json::Map<String, serde_json::Value>,
    /// Stable ids of the pot's base and top layers as it rests.
    base_ids: Vec<u32>,
    top_ids: Vec<u32>,
    base_start: f64,
    top_start: f64,
    start_centre: Vec3,
    tip_distance: f64,
    /// The tilt of the last step, rad.
    phi: f64,
    onset: Onset,
    onset_angle: f64,
    /// (tilt in degrees, pot displacement in mm) at each series row, for the plot.
    curve: Vec<(f64, f64)>,
}

impl Tilting {
    fn pot_centre(&self, w: &World) -> Vec3 {
        let p = &w.particles;
        let mut x = Vec3::ZERO;
        for k in 0..p.len() {
            if p.id[k] >= self.n_soil {
                x += p.position[k] * p.mass[k];
            }
        }
        x / self.pot_mass
    }
}

/// Mean down-slope position (x) and speed of a set of pot particles.
fn mean_along(w: &World, ids: &[u32]) -> (f64, f64) {
    let index = w.particles.index_of_ids();
    let (mut x, mut v, mut mass) = (0.0, 0.0, 0.0);
    for &id in ids {
        if let Some(k) = index.get(id as usize).copied().flatten() {
            let k = k as usize;
            let m = w.particles.mass[k];
            x += m * w.particles.position[k].x;
            v += m * w.particles.velocity[k].x;
            mass += m;
        }
    }
    if mass > 0.0 {
        (x / mass, v / mass)
    } else {
        (0.0, 0.0)
    }
}

/// Steps between two looks at whether the pot has come to rest on the level bed.
const REST_CHECK_EVERY: u64 = 100;

/// Root-mean-square speed of the particles `chosen` picks by id (mass-weighted: the speed of
/// their kinetic energy).
fn rms_speed(world: &World, chosen: impl Fn(u32) -> bool) -> f64 {
    let p = &world.particles;
    let (mut energy, mut mass) = (0.0, 0.0);
    for k in 0..p.len() {
        if chosen(p.id[k]) {
            energy += p.mass[k] * p.velocity[k].length_squared();
            mass += p.mass[k];
        }
    }
    if mass > 0.0 {
        (energy / mass).sqrt()
    } else {
        0.0
    }
}

/// Steps between two looks for the onset of sliding or tipping.
const ONSET_CHECK_EVERY: u64 = 20;

impl Experiment for Tilt<'_> {
    fn set_up(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError> {
        let spec = &self.settings.drop;
        let tilt = &self.settings.incline;
        let started = Instant::now();
        let in_setup = |e: String| {
            if interrupted() {
                RunError::StoppedInSetup(e)
            } else {
                RunError::Failed(e)
            }
        };
        let mut assembly =
            assemble(self.scenario, &spec.assembly, spec.height, interrupted).map_err(in_setup)?;
        assembly.release();
        let PotOnSoil {
            mut world,
            n_soil,
            pot_mass,
            ts,
            released_at,
            facts,
            ..
        } = assembly;
        let g = world.config.gravity.length();
        let is_pot = |id: u32| id >= n_soil;
        // Set down and come to rest on the level bed: the settle time at least, then on
        // until the pot is at rest, up to the longest settle time.
        let min_settle_steps = (tilt.settle_time / ts.dt).ceil() as u64;
        let max_settle_steps = (tilt.max_settle_time / ts.dt).ceil() as u64;
        let mut settle_steps = 0;
        let mut at_rest = false;
        while settle_steps < max_settle_steps {
            world
                .step()
                .map_err(|e| RunError::Unstable(format!("{}: {e}", self.scenario.origin)))?;
            settle_steps += 1;
            if settle_steps % 500 == 0 && interrupted() {
                return Err(RunError::StoppedInSetup(
                    "the pot was coming to rest on the level bed".into(),
                ));
            }
            if settle_steps >= min_settle_steps && settle_steps % REST_CHECK_EVERY == 0 {
                at_rest = rms_speed(&world, is_pot) < tilt.rest_speed;
                if at_rest {
                    break;
                }
            }
        }
        let mut facts = facts;
        facts.insert("settled_s".into(), json!(settle_steps as f64 * ts.dt));
        facts.insert("settled_at_rest".into(), json!(at_rest));
        // The bed becomes a rigid rough surface: every soil particle sleeps for good.
        world.put_to_sleep(|p, k| is_pot(p.id[k]));
        world.config.wake_speed = f64::INFINITY;
        // Turning gravity is not work the energy balance can book: the guard stays off.
        world.config.guards.energy = None;
        // Base and top layers of the pot as it rests.
        let p = &world.particles;
        let pot_z: Vec<(usize, f64)> = (0..p.len())
            .filter(|&k| is_pot(p.id[k]))
            .map(|k| (k, p.position[k].z))
            .collect();
        let lowest = pot_z.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        let highest = pot_z.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
        let layer = 2.0 * spec.assembly.pot.radius;
        let base_ids: Vec<u32> = pot_z
            .iter()
            .filter(|x| x.1 < lowest + layer)
            .map(|x| p.id[x.0])
            .collect();
        let top_ids: Vec<u32> = pot_z
            .iter()
            .filter(|x| x.1 > highest - layer)
            .map(|x| p.id[x.0])
            .collect();
        // The soft block leans elastically before anything gives way: only a top that has
        // gone a quarter of the block's height further than the base counts as tipping.
        let tip_distance = (0.25 * (highest - lowest)).max(3.0 * tilt.slide_distance);
        let (base_start, _) = mean_along(&world, &base_ids);
        let (top_start, _) = mean_along(&world, &top_ids);
        let mut on = Tilting {
            g,
            dt: ts.dt,
            n_soil,
            pot_mass,
            facts,
            base_ids,
            top_ids,
            base_start,
            top_start,
            start_centre: Vec3::ZERO,
            tip_distance,
            phi: tilt.start_angle_deg.to_radians(),
            onset: Onset::None,
            onset_angle: f64::NAN,
            curve: Vec::new(),
        };
        on.start_centre = on.pot_centre(&world);
        self.on = Some(on);
        let tilt_steps =
            ((tilt.max_angle_deg - tilt.start_angle_deg) / tilt.rate_deg_s / ts.dt).ceil() as u64;
        Ok(Stepping {
            world,
            time_step: ts,
            steps: tilt_steps,
            time_origin: released_at,
            columns: [
                "tilt_deg",
                "pot_downslope_displacement_m",
                "base_downslope_speed_m_s",
                "top_downslope_speed_m_s",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            sample_ends: false,
            steps_before: settle_steps,
            setup_wall_seconds: started.elapsed().as_secs_f64(),
        })
    }

    fn before_step(&mut self, world: &mut World, at: Moment) -> Result<(), RunError> {
        let tilt = &self.settings.incline;
        let on = self.on.as_mut().ok_or("the tilt was not set up")?;
        on.phi = (tilt.start_angle_deg + tilt.rate_deg_s * at.step as f64 * on.dt).to_radians();
        // In the bed's frame gravity turns about y; down the slope is +x of the bed.
        world.config.gravity = Vec3::new(on.g * on.phi.sin(), 0.0, -on.g * on.phi.cos());
        Ok(())
    }

    fn after_step(&mut self, world: &World, at: Moment) -> Result<Flow, RunError> {
        let tilt = &self.settings.incline;
        let on = self.on.as_mut().ok_or("the tilt was not set up")?;
        if !at.step.is_multiple_of(ONSET_CHECK_EVERY) {
            return Ok(Flow::Continue);
        }
        let (base_x, _) = mean_along(world, &on.base_ids);
        let (top_x, _) = mean_along(world, &on.top_ids);
        let (base_moved, top_moved) = (base_x - on.base_start, top_x - on.top_start);
        if base_moved > tilt.slide_distance {
            on.onset = Onset::Slide;
        } else if top_moved > on.tip_distance && base_moved < 0.5 * tilt.slide_distance {
            on.onset = Onset::Tip;
        }
        if on.onset == Onset::None {
            return Ok(Flow::Continue);
        }
        on.onset_angle = on.phi.to_degrees();
        Ok(Flow::Stop)
    }

    fn sample(&mut self, world: &World, _at: Moment, row: &mut Vec<f64>) -> Result<(), String> {
        let on = self.on.as_mut().ok_or("the tilt was not set up")?;
        let (_, base) = mean_along(world, &on.base_ids);
        let (_, top) = mean_along(world, &on.top_ids);
        let moved = (on.pot_centre(world) - on.start_centre).x;
        row.extend([on.phi.to_degrees(), moved, base, top]);
        on.curve.push((on.phi.to_degrees(), moved * 1e3));
        Ok(())
    }

    fn finish(
        &mut self,
        _world: &World,
        out: &Path,
        _run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
        let on = self.on.take().ok_or("the tilt was not set up")?;
        line_plot(
            &out.join("incline.svg"),
            &format!(
                "{}: pot displacement down the slope",
                self.scenario.spec.name
            ),
            "tilt (degrees)",
            "displacement (mm)",
            &[Curve {
                label: "pot centre",
                points: on.curve,
            }],
            false,
        )?;
        let (onset, angle) = (on.onset, on.onset_angle);
        let at_onset = |kind: Onset, value: f64| (onset == kind).then_some(value);
        let mut obs = serde_json::Map::new();
        obs.insert("onset".into(), json!(onset));
        obs.insert(
            "slide_angle_deg".into(),
            json!(at_onset(Onset::Slide, angle)),
        );
        obs.insert(
            "static_friction".into(),
            json!(at_onset(Onset::Slide, angle.to_radians().tan())),
        );
        obs.insert("tip_angle_deg".into(), json!(at_onset(Onset::Tip, angle)));
        // A number whatever happened, for a calibration to aim at: the angle the pot slid
        // or tipped at, or, where it held, the largest tilt it held at (a lower bound).
        let held_to = if onset == Onset::None {
            on.phi.to_degrees()
        } else {
            angle
        };
        obs.insert("onset_or_held_angle_deg".into(), json!(held_to));
        obs.insert("pot_mass_kg".into(), json!(on.pot_mass));
        obs.insert("tilt".into(), json!(self.settings.incline));
        obs.extend(on.facts);
        Ok(obs)
    }

    fn save(&self, out: &mut Encoder) {
        if let Some(on) = &self.on {
            on.curve.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        let on = self.on.as_mut().ok_or("the tilt was not set up")?;
        on.curve = Persist::load(input)?;
        Ok(())
    }
}
