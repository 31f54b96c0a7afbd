//! The free-drop test of the study, in simulation: a bonded plug-seedling pot released from a
//! height onto a bonded soil bed, with the study's instruments. The pressure film under the
//! soil surface records the pot–soil contact pressure at its frame rate (the study's impact
//! force); the balance weighs what still holds to the seedling's root ball (matrix loss); the
//! pot's tracked centre gives the bounce height and restitution √(h2/h1).
//!
//! The free flight down to just above the bed is computed analytically (no drag): the pot
//! starts 0.2 mm above the surface with the speed √(2 g (h − 0.2 mm)). Soil bed and pot come
//! from their builders and are cached by recipe, so repeated drops do not re-form soil.

use super::control::{RunControl, RunError, Supervisor};
use super::drop_progress::DropProgress;
use super::{RunOptions, Summary};
use crate::build::pot::{self, PotSpec};
use crate::build::snapshot;
use crate::build::soil::{self, SoilBedSpec};
use crate::dem::particles::Particles;
use crate::dem::world::{Proximity, World};
use crate::dem::Vec3;
use crate::instruments::{FilmConfig, FrameSampling, PointLoad, PressureFilm};
use crate::io::plot::{line_plot, Curve};
use crate::io::vtk::{write_pvd, write_vtu};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The `[drop]` table of a drop scenario.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DropSpec {
    /// Drop height: the pot's bottom above the soil surface at release, m.
    pub height: f64,
    /// The soil bed.
    #[serde(default)]
    pub soil: SoilBedSpec,
    /// The pot.
    #[serde(default)]
    pub pot: PotSpec,
    /// The pressure film.
    #[serde(default)]
    pub film: FilmSpec,
    /// Pairs closer than this factor × (R_i + R_j) get a bond.
    #[serde(default = "default_bond_factor")]
    pub bond_radius_factor: f64,
    /// The run stops early once the pot's centre has been slower than this for 20 ms after
    /// the impact, m/s.
    #[serde(default = "default_rest_speed")]
    pub rest_speed: f64,
    /// Soil farther than this from every pot particle sleeps (held still, it costs little)
    /// until the pot comes this close, m; checked every 10 steps, with the distance the pot
    /// can cover in them added. A piece broken off the pot wakes the bed within this × its
    /// size relative to the pot's ((its share of the pot's spheres)^⅓: 4.5 mm of 60 for a
    /// single sphere), since so small a body disturbs only the bed it touches. 0 (the
    /// default): the whole bed is live. Sleepers are a fixed boundary to the live bed, so
    /// this is an approximation whose error falls with the distance; see
    /// `tests/drop_far_bed.rs` for what it changes.
    #[serde(default)]
    pub soil_sleeps_beyond: f64,
    /// Woken soil goes back to sleep once it is slower than this (m/s, centre and surface)
    /// and farther than 1.25 × the waking distance from every pot particle: the bed under a
    /// rebounding pot and the bed a rolling pot has left. 0 (the default): woken soil stays
    /// awake. Needs `soil_sleeps_beyond`.
    #[serde(default)]
    pub soil_sleeps_again_below: f64,
    /// Longest time the loaded, freshly bonded bed is given to come to rest before the pot
    /// is released, s.
    #[serde(default = "default_relax_time")]
    pub soil_relax_time: f64,
    /// The bed counts as at rest when no particle moves faster than this, m/s.
    #[serde(default = "default_relax_speed")]
    pub soil_relax_speed: f64,
    /// Where built soil beds and pots are cached, relative to the scenario (default
    /// `cache/` beside it).
    pub cache_dir: Option<String>,
}

fn default_bond_factor() -> f64 {
    1.05
}
fn default_relax_speed() -> f64 {
    1e-3
}
fn default_relax_time() -> f64 {
    0.2
}
fn default_rest_speed() -> f64 {
    0.01
}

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
        }
    }
}

impl DropSpec {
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
        if !(self.bond_radius_factor > 0.0 && self.bond_radius_factor < 2.0) {
            return bad(
                "bond_radius_factor",
                self.bond_radius_factor,
                "a value in (0, 2)",
            );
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
        if !(self.film.frame_rate_hz >= 0.0 && self.film.frame_rate_hz.is_finite()) {
            return bad(
                "film.frame_rate_hz",
                self.film.frame_rate_hz,
                "≥ 0 (0: every step)",
            );
        }
        if !matches!(self.film.sampling.as_str(), "scan" | "exposure") {
            return Err(format!(
                "{at}: key 'drop.film.sampling': found \"{}\", expected \"scan\" or \"exposure\"",
                self.film.sampling
            ));
        }
        for (key, v) in [
            ("soil.radius", self.soil.radius),
            ("soil.depth", self.soil.depth),
            ("soil.length", self.soil.length),
            ("soil.width", self.soil.width),
            ("pot.radius", self.pot.radius),
            ("pot.height", self.pot.height),
            ("pot.mass", self.pot.mass),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, v, "a value > 0");
            }
        }
        self.soil
            .validate("drop.soil.")
            .map_err(|e| format!("{at}: {e}"))?;
        if self.pot.bottom_side <= 0.0 || self.pot.top_side < self.pot.bottom_side {
            return bad(
                "pot.top_side",
                self.pot.top_side,
                "top_side ≥ bottom_side > 0",
            );
        }
        Ok(())
    }
}

/// Builds (or reads from the cache) a soil bed or pot, keyed by its recipe.
fn cached<R: Serialize + for<'de> Deserialize<'de>>(
    cache: &Path,
    kind: &str,
    recipe: &str,
    build: impl FnOnce() -> Result<(Vec<(Vec3, f64)>, R), String>,
) -> Result<(Vec<(Vec3, f64)>, R), String> {
    let path = snapshot::cached_path(cache, kind, recipe);
    let report_path = path.with_extension("json");
    if path.exists() && report_path.exists() {
        let report: Result<R, _> = serde_json::from_str(
            &std::fs::read_to_string(&report_path)
                .map_err(|e| format!("{}: {e}", report_path.display()))?,
        );
        if let Ok(report) = report {
            return Ok((snapshot::load(&path)?, report));
        }
    }
    let (particles, report) = build()?;
    snapshot::save(
        &path,
        &[format!("dibble {kind}"), recipe.replace('\n', " ")],
        &particles,
    )?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&report_path, json.as_bytes())?;
    Ok((particles, report))
}

/// The model's entry of one material and of its interaction with itself, as recipe text.
fn material_recipe(scenario: &Scenario, name: &str) -> String {
    let mat = scenario.model.material.iter().find(|x| x.name == name);
    let ix = scenario.model.interaction.iter().find(|t| {
        t.get("materials")
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.iter().all(|s| s.as_str() == Some(name)))
    });
    format!("{mat:?} {ix:?}")
}

/// The recipe of a scenario's soil bed: the text its cached snapshot is named by (a hash)
/// and headed with. It holds the Debug text of the bed's spec, which leaves out a compaction
/// that is not asked for, so beds built before compaction existed keep their snapshots.
pub fn soil_recipe(scenario: &Scenario, soil: &SoilBedSpec) -> String {
    format!(
        "soil-v2 {soil:?} {}",
        material_recipe(scenario, &soil.material)
    )
}

/// The directory a pot-on-soil scenario caches its built beds and pots in.
fn cache_dir(scenario: &Scenario, spec: &DropSpec) -> std::path::PathBuf {
    scenario
        .base_dir
        .join(spec.cache_dir.as_deref().unwrap_or("cache"))
}

/// Where the snapshot of a pot-on-soil scenario's soil bed is cached.
pub fn soil_cache_path(scenario: &Scenario, spec: &DropSpec) -> std::path::PathBuf {
    snapshot::cached_path(
        &cache_dir(scenario, spec),
        "soil",
        &soil_recipe(scenario, &spec.soil),
    )
}

/// A bonded pot held just above a bonded, resting soil bed, released at the speed of a fall
/// from the drop height: the common start of the drop, bounce and incline experiments.
pub(crate) struct PotOnSoil {
    pub world: World,
    /// Particles with ids below this are soil, the rest pot.
    pub n_soil: u32,
    /// Stable ids of the anchor (stem and root ball).
    pub anchor: Vec<u32>,
    pub pot_mass: f64,
    /// Centre of the pot's footprint on the bed surface.
    pub origin: Vec3,
    pub impact_speed: f64,
    pub soil_m: u16,
    pub pot_m: u16,
    pub ts: crate::scenario::TimeStepReport,
    /// World time at the release (after the bed's relaxation).
    pub released_at: f64,
    /// Facts for summary.json: the bed, the pot, bonds formed, the relaxation.
    pub facts: serde_json::Map<String, serde_json::Value>,
    /// Wall-clock seconds of the bed's relaxation.
    pub relax_seconds: f64,
}

/// Builds (or reads from the cache) the bed and the pot, bonds them, lets the bed come to
/// rest and releases the pot. `stop` (an interrupt) ends the builds and the relaxation early
/// with an error, before anything is cached.
pub(crate) fn assemble(
    scenario: &Scenario,
    spec: &DropSpec,
    stop: &dyn Fn() -> bool,
) -> Result<PotOnSoil, String> {
    let table = scenario.model.build(&scenario.model_origin)?;
    let bond_params = scenario.model.bond_params(&table, &scenario.model_origin)?;
    let cache = cache_dir(scenario, spec);
    let soil_m = table.index_of(&spec.soil.material).ok_or_else(|| {
        format!(
            "{}: drop.soil.material '{}' is not in the model",
            scenario.origin, spec.soil.material
        )
    })?;
    let pot_m = table.index_of(&spec.pot.material).ok_or_else(|| {
        format!(
            "{}: drop.pot.material '{}' is not in the model",
            scenario.origin, spec.pot.material
        )
    })?;
    let soil_recipe = soil_recipe(scenario, &spec.soil);
    let (soil_particles, soil_report) = cached(&cache, "soil", &soil_recipe, || {
        soil::build(&spec.soil, &table, stop)
    })?;
    let pot_recipe = format!(
        "pot-v1 {:?} {}",
        spec.pot,
        material_recipe(scenario, &table.material(pot_m).name)
    );
    let (pot_particles, pot_report) = cached(&cache, "pot", &pot_recipe, || {
        pot::build(&spec.pot, &table, stop)
    })?;

    // Assemble: bed as built, pot centred over the bin just above the surface, falling at the
    // speed of a free fall from the drop height.
    let gravity = scenario
        .spec
        .solver
        .gravity
        .map(crate::dem::vec3)
        .unwrap_or(Vec3::new(0.0, 0.0, -9.81));
    let g = gravity.length();
    let gap = 2e-4;
    let surface = soil_particles
        .iter()
        .map(|(c, r)| c.z + r)
        .fold(f64::NEG_INFINITY, f64::max);
    let origin = Vec3::new(0.5 * spec.soil.length, 0.5 * spec.soil.width, surface + gap);
    let impact_speed = (2.0 * g * (spec.height - gap).max(0.0)).sqrt();
    let mut particles = Particles::new();
    let soil_density = table.material(soil_m).density;
    for (c, r) in &soil_particles {
        particles.push(*c, *r, soil_m, soil_density);
    }
    let n_soil = particles.len() as u32;
    let mut anchor = Vec::new();
    for (c, r) in &pot_particles {
        let id = particles.push(*c + origin, *r, pot_m, pot_report.particle_density);
        particles.velocity[id as usize] = Vec3::new(0.0, 0.0, -impact_speed);
        if spec.pot.is_anchor(*c, Vec3::ZERO) {
            anchor.push(id);
        }
    }
    let pot_mass: f64 = (n_soil as usize..particles.len())
        .map(|k| particles.mass[k])
        .sum();
    let walls = soil::bin_walls(
        soil_m,
        spec.soil.length,
        spec.soil.width,
        surface + spec.height + 0.2,
    );
    let ts = scenario.time_step(&table, &particles)?;
    for w in &ts.warnings {
        eprintln!("warning: {}: {w}", scenario.origin);
    }
    let config = scenario.spec.solver.world_config(ts.dt);
    let config = scenario
        .spec
        .guards
        .apply(config, &table, &particles, &walls);
    let mut world = World::new(particles, table.clone(), walls, config)
        .map_err(|e| format!("{}: {e}", scenario.origin))?;
    let lookup = |a: u16, b: u16| {
        bond_params
            .iter()
            .find(|(x, y, _)| *x == a && *y == b)
            .map(|(_, _, p)| *p)
    };
    let soil_bonds = world.form_bonds_where(lookup, spec.bond_radius_factor, |a, b| {
        a < n_soil && b < n_soil
    });
    let pot_bonds = world.form_bonds_where(lookup, spec.bond_radius_factor, |a, b| {
        a >= n_soil && b >= n_soil
    });
    // The bed as loaded has lost its contact history (tangential and rolling springs) and
    // has just been bonded: let it find rest again, with the pot held still in the air (so
    // the bed's own, longer time step is stable), before the pot is released.
    let relax_started = Instant::now();
    let pot_dt = world.config.dt;
    let soil_mat = table.material(soil_m);
    let soil_rmin = soil_particles
        .iter()
        .map(|(_, r)| *r)
        .fold(f64::INFINITY, f64::min);
    let soil_rayleigh = crate::dem::timestep::rayleigh_time(
        soil_rmin,
        soil_mat.density,
        soil_mat.shear_modulus(),
        soil_mat.poisson_ratio,
    );
    world.config.dt = (pot_dt * soil_rayleigh / ts.rayleigh_time).max(pot_dt);
    let held_still = world.put_to_sleep(|p, k| p.id[k] < n_soil);
    debug_assert_eq!(held_still, pot_particles.len());
    let mut relax_steps = 0u64;
    let wake_speed = world.config.wake_speed;
    let calm = spec.soil_relax_speed;
    // Nothing the settling bed does may wake the pot.
    world.config.wake_speed = f64::INFINITY;
    while world.time < spec.soil_relax_time {
        for _ in 0..50 {
            world
                .step()
                .map_err(|e| format!("{}: soil bed: {e}", scenario.origin))?;
        }
        relax_steps += 50;
        if world.max_awake_speed() < calm {
            break;
        }
        if stop() {
            return Err(soil::STOPPED.into());
        }
    }
    let relax_time = world.time;
    let relax_speed = world.max_awake_speed();
    world.config.dt = pot_dt;
    world.config.wake_speed = wake_speed;
    if spec.soil_sleeps_beyond > 0.0 {
        // Only the far bed is stilled: the rest keeps the motion it has left (the rebound
        // reacts to even a bed that rings at 1 mm/s).
        let is_pot = |p: &Particles, k: usize| p.id[k] >= n_soil;
        let near = Proximity::to(&world.particles, is_pot, spec.soil_sleeps_beyond);
        world.put_to_sleep(|p, k| is_pot(p, k) || near.contains(p.position[k]));
    }
    world.wake_where(|p, k| p.id[k] >= n_soil);
    for k in 0..world.particles.len() {
        if world.particles.id[k] >= n_soil {
            world.particles.velocity[k] = Vec3::new(0.0, 0.0, -impact_speed);
        }
    }
    // The release sets the pot moving by hand: the energy account starts from here.
    world.restart_energy_account();
    let relax_seconds = relax_started.elapsed().as_secs_f64();
    let released_at = world.time;
    let mut facts = serde_json::Map::new();
    facts.insert("pot_particles".into(), json!(pot_report.particles));
    facts.insert("soil_particles".into(), json!(soil_report.particles));
    facts.insert("soil_bed".into(), json!(soil_report));
    facts.insert("pot".into(), json!(pot_report));
    facts.insert(
        "bonds_formed".into(),
        json!({"soil": soil_bonds, "pot": pot_bonds}),
    );
    facts.insert(
        "soil_relaxation".into(),
        json!({
            "simulated_time_s": relax_time,
            "steps": relax_steps,
            "max_speed_after_m_s": relax_speed,
        }),
    );
    Ok(PotOnSoil {
        world,
        n_soil,
        anchor,
        pot_mass,
        origin,
        impact_speed,
        soil_m,
        pot_m,
        ts,
        released_at,
        facts,
        relax_seconds,
    })
}

/// What a pot-drop run is after.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The study's drop test: film, balance and bounce, until the pot rests.
    Drop,
    /// The restitution test: stops at the apex of the first rebound.
    Bounce,
}

/// Runs a drop (or bounce) scenario.
pub fn run(
    scenario: &Scenario,
    out: &Path,
    options: &RunOptions,
    control: &RunControl,
    mode: Mode,
) -> Result<Summary, RunError> {
    let spec = scenario.spec.drop.as_ref().ok_or_else(|| {
        format!(
            "{}: kind = \"{}\" needs a [drop] table",
            scenario.origin,
            scenario.spec.kind.name()
        )
    })?;
    let interrupted = || {
        control
            .interrupt
            .as_ref()
            .is_some_and(|flag| flag.load(std::sync::atomic::Ordering::SeqCst))
    };
    let PotOnSoil {
        mut world,
        n_soil,
        anchor,
        pot_mass,
        origin,
        impact_speed,
        soil_m,
        pot_m,
        ts,
        released_at,
        facts,
        relax_seconds,
    } = assemble(scenario, spec, &interrupted).map_err(|e| {
        if interrupted() {
            RunError::StoppedInSetup(e)
        } else {
            RunError::Failed(e)
        }
    })?;

    let mut film_config = FilmConfig::tekscan_5250()
        .centred_at(origin.x, origin.y)
        .phase_seed(spec.film.seed)
        .sampling(if spec.film.sampling == "scan" {
            FrameSampling::Scan
        } else {
            FrameSampling::Exposure
        })
        .saturation(if spec.film.saturation_pa > 0.0 {
            Some(spec.film.saturation_pa)
        } else {
            None
        });
    film_config = if spec.film.frame_rate_hz > 0.0 {
        film_config.frame_rate(Some(spec.film.frame_rate_hz))
    } else {
        film_config.every_step()
    };
    let mut film = PressureFilm::new(film_config)?;
    let grid = film.grid();
    let mut net = vec![(0.0f64, 0.0f64, 0.0f64, 0.0f64); grid.sensel_count()];

    let steps = (scenario.spec.time.duration / ts.dt).ceil() as u64;
    let frame_every = if scenario.spec.output.frame_interval > 0.0 {
        ((scenario.spec.output.frame_interval / ts.dt).round() as u64).max(1)
    } else {
        0
    };
    let series_every = ((scenario.spec.output.series_interval / ts.dt).round() as u64).max(1);
    let frames_dir = out.join("frames");
    if frame_every > 0 {
        std::fs::create_dir_all(&frames_dir)
            .map_err(|e| format!("{}: {e}", frames_dir.display()))?;
    }
    let columns: Vec<String> = [
        "time_s",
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
    let mut supervisor = Supervisor::new(scenario, out, control);
    let mut series = supervisor.open_series(&out.join("series.csv"), &columns)?;
    let mut frames = Vec::new();
    let bar = super::settle::progress_bar(options.progress, steps);
    let (mut impact_time, mut impact_z, mut apex_z) = (None::<f64>, 0.0, f64::NEG_INFINITY);
    let mut rising = false;
    let mut rest_since: Option<f64> = None;
    let mut force_curve = Vec::new();
    let mut force_history: Vec<f64> = Vec::new();
    let mut loads: Vec<PointLoad> = Vec::new();
    let mut taken = 0;
    // Soil spheres awake, summed over the steps of this run (not restored on a resume).
    let mut awake_soil_steps = 0.0;
    macro_rules! progress {
        () => {
            DropProgress {
                film: &mut film,
                impact_time: &mut impact_time,
                impact_z: &mut impact_z,
                apex_z: &mut apex_z,
                rising: &mut rising,
                rest_since: &mut rest_since,
                force_curve: &mut force_curve,
                force_history: &mut force_history,
                frames: &mut frames,
                taken: &mut taken,
            }
        };
    }
    let first = supervisor
        .restore(&mut world, &mut progress!())?
        .map_or(1, |done| done + 1);
    // The far bed is woken every 10 steps, that far ahead of where the pot may go in them
    // (at up to twice its impact speed).
    const WAKE_CHECK_EVERY: u64 = 10;
    // Bed put back to sleep lies this much farther out, so that sleeping and waking do not
    // take turns on the same particles while the pot stays where it is.
    const SLEEP_AGAIN_FARTHER: f64 = 1.25;
    let travel = 2.0 * impact_speed * ts.dt * WAKE_CHECK_EVERY as f64;
    let n_pot = world.particles.len() - n_soil as usize;
    // How far each pot particle wakes the bed, by id − n_soil: the whole pot wakes it within
    // `soil_sleeps_beyond`, a piece broken off within that × its size relative to the pot's
    // ((its share of the pot's spheres)^⅓). Looked at again whenever a bond breaks.
    let mut reach_of = vec![spec.soil_sleeps_beyond; n_pot];
    let mut reach_at_broken = usize::MAX;
    for step in first..=steps {
        if spec.soil_sleeps_beyond > 0.0 && step % WAKE_CHECK_EVERY == 0 {
            let broken = world.bonds.broken_count();
            if broken != reach_at_broken {
                reach_at_broken = broken;
                piece_reach(&world, n_soil, spec.soil_sleeps_beyond, &mut reach_of);
            }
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
        awake_soil_steps += (n_soil as usize - world.sleeping) as f64;
        supervisor.step(&mut world)?;
        taken = step;
        // Pot–soil contacts as the film sees them. Under the soil layer the film feels the
        // net vertical push of each sensel's patch: with cohesion some contacts pull while
        // others push, so the signed forces are summed per sensel and only a net push is
        // recorded (at the sensel's force-weighted centre).
        loads.clear();
        let p = &world.particles;
        net.iter_mut().for_each(|c| *c = (0.0, 0.0, 0.0, 0.0));
        let mut signed_total = 0.0;
        for c in world
            .contact_loads_where(|a, b| (a == pot_m && b == soil_m) || (a == soil_m && b == pot_m))
        {
            let pot_is_i = p.material[c.i as usize] == pot_m;
            let on_soil = if pot_is_i {
                -c.force_on_i
            } else {
                c.force_on_i
            };
            let down = -on_soil.z;
            signed_total += down;
            match grid.sensel_at(c.point.x, c.point.y) {
                Some(k) => {
                    let cell = &mut net[k];
                    cell.0 += down;
                    cell.1 += down.abs() * c.point.x;
                    cell.2 += down.abs() * c.point.y;
                    cell.3 += down.abs();
                }
                // Off the film: passed on so that the film counts it as lost.
                None if down > 0.0 => loads.push(PointLoad::new(c.point.x, c.point.y, down, 0.0)),
                None => {}
            }
        }
        for &(f, wx, wy, w) in &net {
            if f > 0.0 && w > 0.0 {
                loads.push(PointLoad::new(wx / w, wy / w, f, 0.0));
            }
        }
        let total: f64 = loads.iter().map(|l| l.normal_force_n).sum();
        force_history.push(total);
        film.record_step(world.time - released_at, &loads)?;
        // The pot's centre of mass.
        // The soil's kinetic energy is only written with a series row.
        let write_row = step % series_every == 0;
        let (mut mz, mut mvz, mut soil_ke) = (0.0, 0.0, 0.0);
        for k in 0..p.len() {
            if p.id[k] >= n_soil {
                mz += p.mass[k] * p.position[k].z;
                mvz += p.mass[k] * p.velocity[k].z;
            } else if write_row && !p.asleep[k] {
                soil_ke += 0.5 * p.mass[k] * p.velocity[k].length_squared();
            }
        }
        let (cz, cvz) = (mz / pot_mass, mvz / pot_mass);
        if impact_time.is_none() && total > 0.0 {
            impact_time = Some(world.time - released_at);
            impact_z = cz;
        }
        if impact_time.is_some() {
            if cvz > 0.0 {
                rising = true;
            }
            if rising {
                apex_z = apex_z.max(cz);
            }
            let speed_ok = cvz.abs() < spec.rest_speed;
            rest_since = if speed_ok {
                rest_since.or(Some(world.time - released_at))
            } else {
                None
            };
        }
        if write_row {
            series.row(&[
                world.time - released_at,
                cz,
                cvz,
                total,
                signed_total,
                soil_ke,
                world.bonds.broken_count() as f64,
                (n_soil as usize - world.sleeping) as f64,
            ])?;
            force_curve.push((world.time - released_at, total));
        }
        if frame_every > 0 && step % frame_every == 0 {
            let name = format!("frame_{:06}.vtu", frames.len());
            write_vtu(&frames_dir.join(&name), &world.particles)?;
            frames.push((world.time - released_at, format!("frames/{name}")));
            write_pvd(&out.join("particles.pvd"), &frames)?;
        }
        if step % 200 == 0 {
            bar.set_position(step);
        }
        if rest_since.is_some_and(|t| world.time - released_at - t > 0.02) {
            break;
        }
        // The restitution test ends once the rebound has passed its apex.
        if mode == Mode::Bounce && rising && cvz < 0.0 {
            break;
        }
        if step < steps {
            supervisor.end_of_step(step, &world, &progress!(), &series)?;
        }
    }
    bar.finish_and_clear();
    let wall_seconds = supervisor.wall_seconds();

    // The balance: what still holds to the root ball through intact bonds.
    let held = world.bonded_components(&anchor);
    let index = world.particles.index_of_ids();
    let (mut held_mass, mut held_moment) = (0.0, Vec3::ZERO);
    for k in held
        .iter()
        .filter(|&&id| id >= n_soil)
        .filter_map(|&id| index.get(id as usize).copied().flatten())
    {
        let m = world.particles.mass[k as usize];
        held_mass += m;
        held_moment += world.particles.position[k as usize] * m;
    }
    let matrix_loss = 100.0 * (pot_mass - held_mass) / pot_mass;
    let h2 = if apex_z.is_finite() {
        (apex_z - impact_z).max(0.0)
    } else {
        0.0
    };
    let film_summary = film.summary();
    crate::instruments::film_output::write_film_outputs(&film, out, "film")?;
    line_plot(
        &out.join("pot_soil_force.svg"),
        &format!("{}: pot–soil force", scenario.spec.name),
        "time (s)",
        "force (N)",
        &[Curve {
            label: "total normal force on the soil",
            points: force_curve,
        }],
        false,
    )?;
    let mut obs = serde_json::Map::new();
    obs.insert("drop_height_m".into(), json!(spec.height));
    obs.insert("impact_speed_m_s".into(), json!(impact_speed));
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
    if spec.film.frame_rate_hz > 0.0 && spec.film.sampling == "scan" {
        let (mean, lo, hi) =
            scan_reading_over_phases(&force_history, ts.dt, spec.film.frame_rate_hz);
        obs.insert("impact_force_sensor_phase_mean_n".into(), json!(mean));
        obs.insert("impact_force_sensor_phase_range_n".into(), json!([lo, hi]));
    }
    obs.insert("matrix_loss_pct".into(), json!(matrix_loss));
    obs.insert("bounce_height_mm".into(), json!(h2 * 1e3));
    obs.insert("restitution".into(), json!((h2 / spec.height).sqrt()));
    obs.insert("pot_mass_kg".into(), json!(pot_mass));
    // Where the root ball ended, from the centre of its footprint at release (the pieces
    // broken off are left out).
    let ball_offset = held_moment / held_mass.max(f64::MIN_POSITIVE) - origin;
    obs.insert(
        "root_ball_offset_m".into(),
        json!([ball_offset.x, ball_offset.y, ball_offset.z]),
    );
    obs.insert("bonds_broken".into(), json!(world.bonds.broken_count()));
    // Only soil sleeps once the pot is released, and none of it with the whole bed live.
    // Without sleeping again, what is awake at the end is all that ever woke.
    obs.insert(
        "soil_particles_woken".into(),
        json!(n_soil as usize - world.sleeping),
    );
    let stepped = taken.saturating_sub(first - 1);
    if stepped > 0 {
        obs.insert(
            "soil_awake_mean".into(),
            json!(awake_soil_steps / stepped as f64),
        );
    }
    obs.extend(facts);

    obs.insert("film".into(), json!(film_summary));
    Ok(Summary::of_world(
        scenario,
        &world,
        ts,
        super::RunFacts {
            steps: taken,
            simulated_time_s: world.time - released_at,
            wall_seconds,
            setup_wall_seconds: relax_seconds,
        },
        obs,
    ))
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
