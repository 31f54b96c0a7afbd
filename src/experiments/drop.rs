//! The free-drop test of the study, in simulation: a bonded plug-seedling pot released from a
//! height onto a bonded soil bed, with the study's instruments. The pressure film under the
//! soil surface records the pot–soil contact pressure at its frame rate (the study's impact
//! force); the balance weighs what still holds to the seedling's root ball (matrix loss); the
//! pot's tracked centre gives the bounce height and restitution √(h2/h1). With
//! `[drop.seedling] shoot_mass` the whole seedling falls: its shoot rides on the root ball
//! and lands with it, but is not weighed as matrix.
//!
//! The free flight down to just above the bed is computed analytically: the pot starts 0.2 mm
//! above the surface with the speed √(2 g (h − 0.2 mm)), or, with `air_drag_coefficient`,
//! the speed of a fall through air with quadratic drag ([`AirDrag`]). Soil bed and pot come
//! from their builders and are cached by recipe, so repeated drops do not re-form soil.
//!
//! `kind = "drop"` runs until the pot rests (or `time.duration`); `kind = "bounce"` stops at
//! the apex of the first rebound. Measuring pieces: [`FilmFeed`], [`BodyTracker`],
//! [`ReboundTracker`], [`RestDetector`] and [`Balance`] (see [`crate::probes`]).

use super::run_loop::{self, Experiment, Finished, Flow, Stepping};
use crate::builders::pot_on_soil::{assemble, estimated_size, AirDrag, PotOnSoil, PotOnSoilSpec};
use crate::dem::particles::Particles;
use crate::dem::world::{Proximity, World};
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::probes::balance::Balance;
use crate::probes::body::BodyTracker;
use crate::probes::film_feed::{scan_reading_over_phases, FilmFeed, FilmSpec};
use crate::probes::rebound::{ReboundTracker, RestDetector};
use crate::probes::{Moment, Probe};
use crate::run::{RunControl, RunError, RunOptions, Summary};
use crate::scenario::kinds::{from_table, KindSchema, KindSettings, RunSize};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::sync::Arc;

/// The `[drop]` table of a drop scenario: the release height, the film, when the run ends
/// and which soil sleeps, beside the recipe of the pot-on-soil assembly
/// ([`PotOnSoilSpec`], whose keys sit in the same table).
#[derive(Clone, Debug, Serialize)]
pub struct DropSpec {
    /// Drop height: the pot's bottom above the soil surface at release, m.
    pub height: f64,
    /// The pressure film.
    pub film: FilmSpec,
    /// The run stops early once the pot's centre has been slower than this for 20 ms after
    /// the impact, m/s.
    pub rest_speed: f64,
    /// Soil farther than this from every pot particle sleeps (held still, it costs little)
    /// until the pot comes this close, m; checked every 10 steps, with the distance the pot
    /// can cover in them added. A piece broken off the pot wakes the bed within this × its
    /// size relative to the pot's ((its share of the pot's spheres)^⅓: 4.5 mm of 60 for a
    /// single sphere), since so small a body disturbs only the bed it touches. 0 (the
    /// default): the whole bed is live. Sleepers are a fixed boundary to the live bed, so
    /// this is an approximation whose error falls with the distance; see
    /// `tests/drop_far_bed.rs` for what it changes.
    pub soil_sleeps_beyond: f64,
    /// Woken soil goes back to sleep once it is slower than this (m/s, centre and surface)
    /// and farther than 1.25 × the waking distance from every pot particle: the bed under a
    /// rebounding pot and the bed a rolling pot has left. 0 (the default): woken soil stays
    /// awake. Needs `soil_sleeps_beyond`.
    pub soil_sleeps_again_below: f64,
    /// Drag coefficient C_d of the pot's fall through air onto the bed, over its top
    /// side² (0, the default: the fall is drag-free).
    pub air_drag_coefficient: f64,
    /// Air density of that fall, kg/m³.
    pub air_density: f64,
    /// The pot, the bed, their bonds and the bed's relaxation.
    #[serde(flatten)]
    pub assembly: PotOnSoilSpec,
}

/// The experiment's own keys of a `[drop]` table.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DropKeys {
    height: f64,
    #[serde(default)]
    film: FilmSpec,
    #[serde(default = "default_rest_speed")]
    rest_speed: f64,
    #[serde(default)]
    soil_sleeps_beyond: f64,
    #[serde(default)]
    soil_sleeps_again_below: f64,
    #[serde(default)]
    air_drag_coefficient: f64,
    #[serde(default = "default_air_density")]
    air_density: f64,
}

const DROP_KEYS: &[&str] = &[
    "height",
    "film",
    "rest_speed",
    "soil_sleeps_beyond",
    "soil_sleeps_again_below",
    "air_drag_coefficient",
    "air_density",
];

fn default_rest_speed() -> f64 {
    0.01
}

fn default_air_density() -> f64 {
    1.204
}

impl DropSpec {
    /// Parses and checks the `[drop]` table of the scenario `at`.
    pub fn parse(table: toml::Table, at: &str) -> Result<Self, String> {
        let (own, assembly) = PotOnSoilSpec::split_from(table, at, "drop", DROP_KEYS)?;
        let keys: DropKeys = from_table(own, at, "drop")?;
        let spec = DropSpec {
            height: keys.height,
            film: keys.film,
            rest_speed: keys.rest_speed,
            soil_sleeps_beyond: keys.soil_sleeps_beyond,
            soil_sleeps_again_below: keys.soil_sleeps_again_below,
            air_drag_coefficient: keys.air_drag_coefficient,
            air_density: keys.air_density,
            assembly,
        };
        spec.validate(at)?;
        Ok(spec)
    }

    /// Checks ranges; `at` names the scenario file.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "{at}: key 'drop.{key}': found {found}, expected {expected}"
            ))
        };
        if !(self.height > 0.0 && self.height.is_finite()) {
            return bad("height", self.height, "a height > 0 (m)");
        }
        if !(self.soil_sleeps_beyond >= 0.0 && self.soil_sleeps_beyond.is_finite()) {
            return bad(
                "soil_sleeps_beyond",
                self.soil_sleeps_beyond,
                "a distance ≥ 0 (m; 0: the whole bed is live)",
            );
        }
        if !(self.soil_sleeps_again_below >= 0.0 && self.soil_sleeps_again_below.is_finite()) {
            return bad(
                "soil_sleeps_again_below",
                self.soil_sleeps_again_below,
                "a speed ≥ 0 (m/s; 0: woken soil stays awake)",
            );
        }
        if self.soil_sleeps_again_below > 0.0 && self.soil_sleeps_beyond == 0.0 {
            return bad(
                "soil_sleeps_again_below",
                self.soil_sleeps_again_below,
                "0 while drop.soil_sleeps_beyond is 0 (the whole bed is live)",
            );
        }
        if !(self.air_drag_coefficient >= 0.0 && self.air_drag_coefficient.is_finite()) {
            return bad(
                "air_drag_coefficient",
                self.air_drag_coefficient,
                "a drag coefficient ≥ 0 (0: a drag-free fall)",
            );
        }
        if !(self.air_density > 0.0 && self.air_density.is_finite()) {
            return bad("air_density", self.air_density, "a density > 0 (kg/m³)");
        }
        self.film.validate(at, "drop.film")
    }
}

/// What a pot-drop run is after.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The study's drop test: film, balance and bounce, until the pot rests.
    Drop,
    /// The restitution test: stops at the apex of the first rebound.
    Bounce,
}

/// The settings of a drop or bounce scenario: its `[drop]` table.
#[derive(Clone, Debug, Serialize)]
pub struct DropSettings {
    /// The `[drop]` table.
    pub drop: DropSpec,
    /// Drop or bounce.
    #[serde(skip)]
    pub mode: Mode,
}

impl DropSettings {
    fn parse(mut tables: toml::Table, at: &str, mode: Mode) -> Result<Self, String> {
        let table = match tables.remove("drop") {
            Some(toml::Value::Table(t)) => t,
            Some(other) => {
                return Err(format!(
                    "{at}: key 'drop': expected a table, found {}",
                    other.type_str()
                ))
            }
            None => {
                return Err(format!(
                    "{at}: key 'drop': missing; a {} scenario needs a [drop] table (height, soil, pot, film)",
                    if mode == Mode::Drop { "drop" } else { "bounce" }
                ))
            }
        };
        Ok(Self {
            drop: DropSpec::parse(table, at)?,
            mode,
        })
    }
}

fn parse_drop(tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    Ok(Arc::new(DropSettings::parse(tables, at, Mode::Drop)?))
}

fn parse_bounce(tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    Ok(Arc::new(DropSettings::parse(tables, at, Mode::Bounce)?))
}

inventory::submit! {
    KindSchema {
        name: "drop",
        summary: "the study's free-drop test: a bonded pot dropped onto a bonded soil bed, read by the pressure film, the balance (matrix loss) and the bounce tracker, until the pot rests",
        tables: &["drop"],
        parse: parse_drop,
    }
}

inventory::submit! {
    KindSchema {
        name: "bounce",
        summary: "the restitution test: the free drop, stopped at the apex of the first rebound",
        tables: &["drop"],
        parse: parse_bounce,
    }
}

impl KindSettings for DropSettings {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut map = serde_json::Map::new();
        map.insert("drop".into(), json!(self.drop));
        map
    }

    fn describe(&self) -> Option<String> {
        Some(format!(
            "pot released {} m above the bed (soil bed and pot are built or read from the cache at run time)",
            self.drop.height
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        let mut drop = PotDrop::new(scenario, &self.drop, self.mode);
        run_loop::run(&mut drop, scenario, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        assembly_size(scenario, &self.drop.assembly)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The far bed is woken every this many steps, that far ahead of where the pot may go in
/// them (at up to twice its impact speed).
const WAKE_CHECK_EVERY: u64 = 10;
/// Bed put back to sleep lies this much farther out, so that sleeping and waking do not
/// take turns on the same particles while the pot stays where it is.
const SLEEP_AGAIN_FARTHER: f64 = 1.25;
/// How long the pot must stay slow to count as resting, s.
const REST_HOLD: f64 = 0.02;

/// A drop (or bounce) on the run loop.
pub struct PotDrop<'a> {
    scenario: &'a Scenario,
    spec: &'a DropSpec,
    mode: Mode,
    /// Set up by [`Experiment::set_up`].
    on: Option<Running>,
}

/// What a drop measures with once set up.
struct Running {
    n_soil: u32,
    origin: crate::dem::Vec3,
    impact_speed: f64,
    dt: f64,
    facts: serde_json::Map<String, serde_json::Value>,
    feed: FilmFeed,
    pot: BodyTracker,
    rebound: ReboundTracker,
    rest: RestDetector,
    balance: Balance,
    /// Total pot–soil force at each series row, for the plot.
    force_curve: Vec<(f64, f64)>,
    /// How far each pot particle wakes the bed, by id − n_soil (see [`piece_reach`]);
    /// looked at again whenever a bond breaks.
    reach_of: Vec<f64>,
    reach_at_broken: usize,
    /// Distance the pot may cover between two wake checks, m.
    travel: f64,
    /// Soil spheres awake, summed over the steps of this process (not kept in checkpoints).
    awake_soil_steps: f64,
}

impl<'a> PotDrop<'a> {
    /// The drop of `scenario` with its `[drop]` table `spec`.
    pub fn new(scenario: &'a Scenario, spec: &'a DropSpec, mode: Mode) -> Self {
        Self {
            scenario,
            spec,
            mode,
            on: None,
        }
    }

    fn running(&mut self) -> Result<&mut Running, String> {
        self.on
            .as_mut()
            .ok_or_else(|| "the drop was not set up".to_string())
    }
}

impl Experiment for PotDrop<'_> {
    fn set_up(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError> {
        let spec = self.spec;
        let mut assembly = assemble(self.scenario, &spec.assembly, spec.height, interrupted)
            .map_err(|e| {
                if interrupted() {
                    RunError::StoppedInSetup(e)
                } else {
                    RunError::Failed(e)
                }
            })?;
        if spec.soil_sleeps_beyond > 0.0 {
            // Only the far bed is stilled: the rest keeps the motion it has left (the rebound
            // reacts to even a bed that rings at 1 mm/s).
            let n_soil = assembly.n_soil;
            let is_pot = |p: &Particles, k: usize| p.id[k] >= n_soil;
            let world = &mut assembly.world;
            let near = Proximity::to(&world.particles, is_pot, spec.soil_sleeps_beyond);
            world.put_to_sleep(|p, k| is_pot(p, k) || near.contains(p.position[k]));
        }
        if spec.air_drag_coefficient > 0.0 {
            assembly.fall_through_air(&AirDrag {
                coefficient: spec.air_drag_coefficient,
                air_density: spec.air_density,
                frontal_area: spec.assembly.pot.top_side.powi(2),
            });
        }
        assembly.release();
        let PotOnSoil {
            world,
            n_soil,
            anchor,
            pot_mass,
            shoot_mass,
            origin,
            impact_speed,
            soil_m,
            pot_m,
            ts,
            released_at,
            facts,
            relax_seconds,
        } = assembly;
        let film = spec.film.film(origin.x, origin.y)?;
        let steps = (self.scenario.spec.time.duration / ts.dt).ceil() as u64;
        let columns = [
            "pot_centre_z_m",
            "pot_centre_vz_m_s",
            "pot_soil_force_n",
            "pot_soil_force_signed_n",
            "soil_kinetic_energy_j",
            "bonds_broken",
            "soil_awake",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let n_pot = world.particles.len() - n_soil as usize;
        self.on = Some(Running {
            n_soil,
            origin,
            impact_speed,
            dt: ts.dt,
            facts,
            feed: FilmFeed::new(film, pot_m, soil_m).with_spread_radius(spec.film.spread_radius()),
            pot: BodyTracker::new(n_soil, pot_mass),
            rebound: ReboundTracker::new(),
            rest: RestDetector::new(spec.rest_speed, REST_HOLD),
            balance: Balance::new(anchor, n_soil, pot_mass - shoot_mass).carrying(shoot_mass),
            force_curve: Vec::new(),
            reach_of: vec![spec.soil_sleeps_beyond; n_pot],
            reach_at_broken: usize::MAX,
            travel: 2.0 * impact_speed * ts.dt * WAKE_CHECK_EVERY as f64,
            awake_soil_steps: 0.0,
        });
        Ok(Stepping {
            world,
            time_step: ts,
            steps,
            time_origin: released_at,
            columns,
            sample_ends: false,
            steps_before: 0,
            setup_wall_seconds: relax_seconds,
        })
    }

    fn before_step(&mut self, world: &mut World, at: Moment) -> Result<(), RunError> {
        let spec = self.spec;
        let on = self.running()?;
        let n_soil = on.n_soil;
        if spec.soil_sleeps_beyond > 0.0 && at.step.is_multiple_of(WAKE_CHECK_EVERY) {
            let broken = world.bonds.broken_count();
            if broken != on.reach_at_broken {
                on.reach_at_broken = broken;
                piece_reach(world, n_soil, spec.soil_sleeps_beyond, &mut on.reach_of);
            }
            let (reach_of, travel) = (&on.reach_of, on.travel);
            let reach = |p: &Particles, k: usize| {
                (p.id[k] >= n_soil).then(|| reach_of[(p.id[k] - n_soil) as usize] + travel)
            };
            world.wake_in(&Proximity::within(&world.particles, reach));
            if spec.soil_sleeps_again_below > 0.0 {
                let keep = Proximity::within(&world.particles, |p, k| {
                    reach(p, k).map(|d| SLEEP_AGAIN_FARTHER * d)
                });
                world.sleep_still_outside(&keep, spec.soil_sleeps_again_below, |p, k| {
                    p.id[k] < n_soil
                });
            }
        }
        on.awake_soil_steps += (n_soil as usize - world.sleeping) as f64;
        Ok(())
    }

    fn after_step(&mut self, world: &World, at: Moment) -> Result<Flow, RunError> {
        let bounce = self.mode == Mode::Bounce;
        let on = self.running()?;
        on.feed.observe(world, at)?;
        on.pot.observe(world, at)?;
        let (cz, cvz) = (on.pot.centre().z, on.pot.velocity().z);
        on.rebound.observe(at.time, on.feed.total_force(), cz, cvz);
        if on.rebound.landed() {
            on.rest.observe(at.time, cvz);
        }
        // The restitution test ends once the rebound has passed its apex.
        let stop = on.rest.at_rest(at.time) || (bounce && on.rebound.rising() && cvz < 0.0);
        Ok(if stop { Flow::Stop } else { Flow::Continue })
    }

    fn sample(&mut self, world: &World, at: Moment, row: &mut Vec<f64>) -> Result<(), String> {
        let on = self.running()?;
        let p = &world.particles;
        let mut soil_ke = 0.0;
        for k in 0..p.len() {
            if p.id[k] < on.n_soil && !p.asleep[k] {
                soil_ke += 0.5 * p.mass[k] * p.velocity[k].length_squared();
            }
        }
        let total = on.feed.total_force();
        row.extend([
            on.pot.centre().z,
            on.pot.velocity().z,
            total,
            on.feed.signed_force(),
            soil_ke,
            world.bonds.broken_count() as f64,
            (on.n_soil as usize - world.sleeping) as f64,
        ]);
        on.force_curve.push((at.time, total));
        Ok(())
    }

    fn finish(
        &mut self,
        world: &World,
        out: &Path,
        run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
        let spec = self.spec;
        let name = &self.scenario.spec.name;
        let on = self.on.take().ok_or("the drop was not set up")?;
        let weighing = on.balance.weigh(world);
        let h2 = on.rebound.bounce_height();
        let film = &on.feed.film;
        let film_summary = film.summary();
        crate::instruments::film_output::write_film_outputs(film, out, "film")?;
        line_plot(
            &out.join("pot_soil_force.svg"),
            &format!("{name}: pot–soil force"),
            "time (s)",
            "force (N)",
            &[Curve {
                label: "total normal force on the soil",
                points: on.force_curve,
            }],
            false,
        )?;
        let mut obs = serde_json::Map::new();
        obs.insert("drop_height_m".into(), json!(spec.height));
        obs.insert("impact_speed_m_s".into(), json!(on.impact_speed));
        obs.insert(
            "impact_force_peak_n".into(),
            json!(film_summary.true_peak_force_n),
        );
        obs.insert(
            "impact_force_sensor_n".into(),
            json!(film_summary.recorded_peak_force_n),
        );
        obs.insert(
            "sensor_contact_area_m2".into(),
            json!(film_summary.recorded_peak_contact_area_m2),
        );
        obs.insert(
            "sensor_peak_stress_pa".into(),
            json!(film_summary.recorded_peak_stress_pa),
        );
        if spec.film.scans() {
            let (mean, lo, hi) =
                scan_reading_over_phases(on.feed.force_history(), on.dt, spec.film.frame_rate_hz);
            obs.insert("impact_force_sensor_phase_mean_n".into(), json!(mean));
            obs.insert("impact_force_sensor_phase_range_n".into(), json!([lo, hi]));
        }
        let restitution = (h2 / spec.height).sqrt();
        if spec.film.frame_rate_hz > 0.0 {
            // What this impact's momentum allows such a film to read at most: a reading
            // near it is set by the impulse, not the peak.
            obs.insert("film_frame_rate_hz".into(), json!(spec.film.frame_rate_hz));
            obs.insert(
                "film_reading_ceiling_n".into(),
                json!(crate::instruments::film::sampled_reading_ceiling_n(
                    spec.film.frame_rate_hz,
                    on.pot.mass(),
                    on.impact_speed,
                    restitution,
                    world.config.gravity.length(),
                )),
            );
        }
        obs.insert("matrix_loss_pct".into(), json!(weighing.loss_pct));
        obs.insert("bounce_height_mm".into(), json!(h2 * 1e3));
        obs.insert("restitution".into(), json!(restitution));
        obs.insert("pot_mass_kg".into(), json!(on.pot.mass()));
        // Where the root ball ended, from the centre of its footprint at release (the pieces
        // broken off are left out).
        let ball_offset = weighing.held_centre - on.origin;
        obs.insert(
            "root_ball_offset_m".into(),
            json!([ball_offset.x, ball_offset.y, ball_offset.z]),
        );
        obs.insert("bonds_broken".into(), json!(world.bonds.broken_count()));
        // Only soil sleeps once the pot is released, and none of it with the whole bed live.
        // Without sleeping again, what is awake at the end is all that ever woke.
        obs.insert(
            "soil_particles_woken".into(),
            json!(on.n_soil as usize - world.sleeping),
        );
        let stepped = run.last_step.saturating_sub(run.first_step - 1);
        if stepped > 0 {
            obs.insert(
                "soil_awake_mean".into(),
                json!(on.awake_soil_steps / stepped as f64),
            );
        }
        obs.extend(on.facts);
        obs.insert("film".into(), json!(film_summary));
        Ok(obs)
    }

    fn save(&self, out: &mut Encoder) {
        if let Some(on) = &self.on {
            on.feed.save(out);
            on.rebound.save(out);
            on.rest.save(out);
            on.force_curve.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        let on = self.running()?;
        on.feed.restore(input)?;
        on.rebound.restore(input)?;
        on.rest.restore(input)?;
        on.force_curve = Persist::load(input)?;
        Ok(())
    }
}

/// The size of a run that starts from the pot-on-soil assembly `spec` (drop, bounce,
/// transplant): its particles, and its steps over the scenario's duration after the bed's
/// relaxation under the held pot (up to that relaxation's limit).
pub fn assembly_size(scenario: &Scenario, spec: &PotOnSoilSpec) -> Option<RunSize> {
    let (particles, dt) = estimated_size(scenario, spec).ok()?;
    let time = scenario.spec.time.duration + spec.soil_relax_time;
    Some(RunSize {
        particles,
        steps: (time / dt).ceil(),
    })
}

/// Sets `reach[id − n_soil]` of every pot particle to `distance` × (its bonded piece's share
/// of the pot's spheres)^⅓: the whole pot wakes the bed within `distance`, a piece in
/// proportion to its size.
fn piece_reach(world: &World, n_soil: u32, distance: f64, reach: &mut [f64]) {
    let n_pot = reach.len();
    let roots = world.bonds.component_roots(n_soil as usize + n_pot);
    let mut size = vec![0u32; n_pot];
    for &r in &roots[n_soil as usize..] {
        size[(r - n_soil) as usize] += 1;
    }
    for (k, d) in reach.iter_mut().enumerate() {
        let root = roots[n_soil as usize + k] - n_soil;
        *d = distance * (size[root as usize] as f64 / n_pot as f64).cbrt();
    }
}
