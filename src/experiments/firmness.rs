//! The firmness tester (a soil hardness meter, a cone penetrometer), in simulation: a rigid
//! tip on a thin shaft is pushed down into the bonded soil bed at constant speed, and the
//! firmness is the force on the tip over the tip's base area, in N/cm², as the meter reads
//! it. The study compacted its bin "to a firmness of 90–100 N/cm²"; this experiment reads
//! dibble's beds on the same scale.
//!
//! The tip is a cone (apex down; ASABE S313's 30° cone of 12.83 mm base by default) or a
//! flat-ended rod, and the shaft a narrower cylinder above it; both are solid walls moving at
//! the push speed, and the force on each is recorded apart (a meter's load cell at the tip
//! reads the tip's alone). Depth counts from the bed's surface over the tip (the highest
//! sphere top within the tip's radius of its axis) to the cone's base (a flat tip's face).
//! The reading is the mean of force / area over the steps whose depth lies in
//! `[read_from, read_to]`, with the peak beside it; the profile is in series.csv and
//! `firmness.svg`.
//!
//! The bed is the soil bed recipe of the drop tests (the same keys, the same cache): it is
//! built or read, bonded and let come to rest as the drop's bed is, and then pushed into.

use super::run_loop::{self, Experiment, Finished, Flow, Stepping};
use crate::builders::pot::PotSpec;
use crate::builders::pot_on_soil::RootSpec;
use crate::builders::pot_on_soil::{bond_and_relax, cached_soil_bed, BondAndRelax};
use crate::builders::soil::{self, SoilBedSpec};
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::dem::world::World;
use crate::dem::Vec3;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::probes::Moment;
use crate::run::{RunControl, RunError, RunOptions, Summary};
use crate::scenario::kinds::{parse_tables, KindSchema, KindTables, RunSize};
use crate::scenario::Scenario;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::{Cone, Cylinder};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The shape of the tester's tip.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TipShape {
    /// A cone, apex down.
    Cone,
    /// A flat-ended rod.
    Flat,
}

/// The `[firmness]` table: the tester and the bed it is pushed into.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FirmnessSpec {
    /// The tip's shape.
    #[serde(default = "default_tip")]
    pub tip: TipShape,
    /// Diameter of the tip's base (a cone's) or face (a flat tip's), m.
    #[serde(default = "default_diameter")]
    pub tip_diameter: f64,
    /// A cone's included angle, degrees.
    #[serde(default = "default_cone_angle")]
    pub cone_angle_deg: f64,
    /// Diameter of the shaft above the tip, m (narrower than the tip).
    #[serde(default = "default_shaft")]
    pub shaft_diameter: f64,
    /// Push speed, m/s.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Depth range whose mean reading is the firmness, m (of the cone's base).
    #[serde(default = "default_read_from")]
    pub read_from: f64,
    /// See `read_from`.
    #[serde(default = "default_read_to")]
    pub read_to: f64,
    /// Depth at which the push ends, m (default: `read_to`).
    pub max_depth: Option<f64>,
    /// Where the tip's axis meets the bed, as fractions of the bin's length and width.
    #[serde(default = "default_at")]
    pub at: [f64; 2],
    /// The material of the tip and shaft in the model (their contacts with the soil are
    /// the model's interaction of it with the soil).
    #[serde(default = "default_tester_material")]
    pub tester_material: String,
    /// Gap between the apex and the surface at the start, m.
    #[serde(default = "default_start_gap")]
    pub start_gap: f64,
    /// The bed sleeps once at rest and wakes where the tip or a moving neighbour disturbs
    /// it (the far bed is held as it lies; on the test's small bed the disturbance wakes it
    /// all and the reading stays within 5 %).
    #[serde(default)]
    pub soil_sleeps: bool,
    /// The soil bed (the drop tests' `soil` keys and defaults).
    #[serde(default)]
    pub soil: SoilBedSpec,
    /// Pairs closer than this factor × (R_i + R_j) get a bond.
    #[serde(default = "crate::builders::pot_on_soil::default_bond_factor")]
    pub bond_radius_factor: f64,
    /// Longest time the loaded, freshly bonded bed is given to come to rest, s.
    #[serde(default = "crate::builders::pot_on_soil::default_relax_time")]
    pub soil_relax_time: f64,
    /// The bed counts as at rest when no particle moves faster than this, m/s.
    #[serde(default = "crate::builders::pot_on_soil::default_relax_speed")]
    pub soil_relax_speed: f64,
    /// Where built soil beds are cached, relative to the scenario (default `cache/`).
    pub cache_dir: Option<String>,
}

fn default_tip() -> TipShape {
    TipShape::Cone
}
fn default_diameter() -> f64 {
    0.01283
}
fn default_cone_angle() -> f64 {
    30.0
}
fn default_shaft() -> f64 {
    0.00953
}
fn default_speed() -> f64 {
    0.03
}
fn default_read_from() -> f64 {
    0.01
}
fn default_read_to() -> f64 {
    0.04
}
fn default_at() -> [f64; 2] {
    [0.5, 0.5]
}
fn default_tester_material() -> String {
    "steel".into()
}
fn default_start_gap() -> f64 {
    0.002
}

impl FirmnessSpec {
    /// The cone's height from apex to base (0 for a flat tip), m.
    pub fn cone_height(&self) -> f64 {
        match self.tip {
            TipShape::Cone => {
                0.5 * self.tip_diameter / (0.5 * self.cone_angle_deg).to_radians().tan()
            }
            TipShape::Flat => 0.0,
        }
    }

    /// The tip's base (or face) area, m².
    pub fn area(&self) -> f64 {
        std::f64::consts::PI * 0.25 * self.tip_diameter * self.tip_diameter
    }

    /// Depth of the cone's base (a flat face) at which the push ends, m.
    pub fn end_depth(&self) -> f64 {
        self.max_depth.unwrap_or(self.read_to)
    }

    /// Travel of the tip from its start to the end depth, m.
    pub fn travel(&self) -> f64 {
        self.start_gap + self.cone_height() + self.end_depth()
    }
}

/// Settings of a firmness scenario.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FirmnessSettings {
    /// The `[firmness]` table.
    #[serde(default = "default_spec")]
    pub firmness: FirmnessSpec,
}

fn default_spec() -> FirmnessSpec {
    toml::from_str("").expect("every firmness key has a default")
}

impl KindTables for FirmnessSettings {
    fn validate(&self, at: &str) -> Result<(), String> {
        let f = &self.firmness;
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "{at}: key 'firmness.{key}': found {found}, expected {expected}"
            ))
        };
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(f.tip_diameter) {
            return bad("tip_diameter", f.tip_diameter, "a diameter > 0 (m)");
        }
        if !(f.cone_angle_deg > 0.0 && f.cone_angle_deg < 180.0) {
            return bad(
                "cone_angle_deg",
                f.cone_angle_deg,
                "an included angle in (0, 180) degrees",
            );
        }
        if !(positive(f.shaft_diameter) && f.shaft_diameter <= f.tip_diameter) {
            return bad(
                "shaft_diameter",
                f.shaft_diameter,
                "a diameter > 0 and no wider than tip_diameter (m)",
            );
        }
        if !positive(f.speed) {
            return bad("speed", f.speed, "a speed > 0 (m/s)");
        }
        if !(f.read_from >= 0.0 && f.read_from.is_finite()) {
            return bad("read_from", f.read_from, "a depth ≥ 0 (m)");
        }
        if !(f.read_to > f.read_from && f.read_to.is_finite()) {
            return bad("read_to", f.read_to, "a depth deeper than read_from (m)");
        }
        if f.end_depth() < f.read_to {
            return bad("max_depth", f.end_depth(), "a depth at least read_to (m)");
        }
        if f.end_depth() + f.cone_height() >= f.soil.depth {
            return bad(
                "max_depth",
                f.end_depth(),
                &format!(
                    "a depth whose apex stays above the bin's floor (bed {} m deep, cone {} m tall)",
                    f.soil.depth,
                    f.cone_height()
                ),
            );
        }
        if !(0.0..=1.0).contains(&f.at[0]) || !(0.0..=1.0).contains(&f.at[1]) {
            return Err(format!(
                "{at}: key 'firmness.at': found {:?}, expected two fractions of the bin's length and width in [0, 1]",
                f.at
            ));
        }
        if !(f.start_gap >= 0.0 && f.start_gap.is_finite()) {
            return bad("start_gap", f.start_gap, "a gap ≥ 0 (m)");
        }
        if !(f.bond_radius_factor > 0.0 && f.bond_radius_factor < 2.0) {
            return bad(
                "bond_radius_factor",
                f.bond_radius_factor,
                "a value in (0, 2)",
            );
        }
        f.soil
            .validate("firmness.soil.")
            .map_err(|e| format!("{at}: {e}"))
    }

    fn describe(&self) -> Option<String> {
        let f = &self.firmness;
        Some(format!(
            "{} tip of {} mm pushed at {} mm/s to {} mm, read over {}–{} mm (the bed is built or read from the cache at run time)",
            match f.tip {
                TipShape::Cone => format!("{}° cone", f.cone_angle_deg),
                TipShape::Flat => "flat".to_string(),
            },
            f.tip_diameter * 1e3,
            f.speed * 1e3,
            f.end_depth() * 1e3,
            f.read_from * 1e3,
            f.read_to * 1e3
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        let mut push = Push {
            scenario,
            spec: &self.firmness,
            on: None,
        };
        run_loop::run(&mut push, scenario, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        let f = &self.firmness;
        let table = scenario.model.build(&scenario.model_origin).ok()?;
        let soil_m = table.index_of(&f.soil.material)?;
        let density = table.material(soil_m).density;
        let particles = crate::builders::pot_on_soil::estimated_soil_particles(
            scenario,
            &cache_dir(scenario, f),
            &f.soil,
            density,
        );
        let mut probe = Particles::new();
        probe.push(
            Vec3::ZERO,
            f.soil.radius * (1.0 - f.soil.radius_spread),
            soil_m,
            density,
        );
        let dt = scenario.time_step(&table, &probe).ok()?.dt;
        Some(RunSize {
            particles,
            steps: ((f.soil_relax_time + f.travel() / f.speed) / dt).ceil(),
        })
    }
}

inventory::submit! {
    KindSchema {
        name: "firmness",
        summary: "the firmness tester: a cone (or flat tip) pushed into the soil bed at constant speed, read as force over tip area in N/cm²",
        tables: &["firmness"],
        parse: parse_tables::<FirmnessSettings>,
    }
}

fn cache_dir(scenario: &Scenario, f: &FirmnessSpec) -> std::path::PathBuf {
    scenario
        .base_dir
        .join(f.cache_dir.as_deref().unwrap_or("cache"))
}

/// The push on the run loop.
struct Push<'a> {
    scenario: &'a Scenario,
    spec: &'a FirmnessSpec,
    on: Option<Pushing>,
}

/// What the push measures with once the bed rests.
struct Pushing {
    /// Index of the tip's wall and the shaft's.
    tip_wall: usize,
    shaft_wall: usize,
    /// The surface over the tip, m.
    surface: f64,
    /// The apex (a flat tip's face) height at the start, m.
    apex_start: f64,
    dt: f64,
    facts: serde_json::Map<String, serde_json::Value>,
    reading: Reading,
}

/// The readings so far: saved in checkpoints.
#[derive(Default)]
struct Reading {
    /// Σ force / area over the steps in the reading window, Pa.
    window_sum: f64,
    /// Steps in the window.
    window_steps: u64,
    /// Largest force / area, Pa.
    peak: f64,
    /// (depth mm, firmness N/cm²) at each series row, for the plot.
    curve: Vec<(f64, f64)>,
}

crate::persist_fields!(Reading {
    window_sum,
    window_steps,
    peak,
    curve
});

impl Pushing {
    /// Depth of the cone's base (a flat face) below the surface after `step` steps, m.
    fn depth(&self, spec: &FirmnessSpec, step: u64) -> f64 {
        let apex = self.apex_start - spec.speed * self.dt * step as f64;
        self.surface - (apex + spec.cone_height())
    }
}

/// The tip and shaft walls of a tester whose apex is at `apex` (world), its axis vertical.
fn tester_walls(spec: &FirmnessSpec, material: u16, apex: Vec3) -> [Wall; 2] {
    // parry's cones and cylinders stand along +y: turned so the cone's apex points down.
    let down = Rotation::from_rotation_arc(Vec3::Y, -Vec3::Z);
    let radius = 0.5 * spec.tip_diameter;
    let tip = match spec.tip {
        TipShape::Cone => {
            let half = 0.5 * spec.cone_height();
            Wall::shape(
                "tester.tip",
                material,
                Arc::new(Cone::new(half, radius)),
                true,
                Pose::from_parts(apex + half * Vec3::Z, down),
            )
        }
        TipShape::Flat => {
            // A short disc whose face is at the apex height.
            let half = 0.5 * radius;
            Wall::shape(
                "tester.tip",
                material,
                Arc::new(Cylinder::new(half, radius)),
                true,
                Pose::from_parts(apex + half * Vec3::Z, down),
            )
        }
    };
    // The shaft starts at the tip's base and reaches above any bed.
    let shaft_half = 0.1;
    let base = apex + spec.cone_height().max(radius) * Vec3::Z;
    let shaft = Wall::shape(
        "tester.shaft",
        material,
        Arc::new(Cylinder::new(shaft_half, 0.5 * spec.shaft_diameter)),
        true,
        Pose::from_parts(base + shaft_half * Vec3::Z, down),
    );
    [tip, shaft]
}

impl Experiment for Push<'_> {
    fn set_up(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError> {
        let scenario = self.scenario;
        let spec = self.spec;
        let at = &scenario.origin;
        let started = Instant::now();
        let fail = |e: String| {
            if interrupted() {
                RunError::StoppedInSetup(e)
            } else {
                RunError::Failed(e)
            }
        };
        let table = scenario.model.build(&scenario.model_origin)?;
        let bond_params = scenario.model.bond_params(&table, &scenario.model_origin)?;
        let soil_m = table.index_of(&spec.soil.material).ok_or_else(|| {
            format!(
                "{at}: key 'firmness.soil.material': '{}' is not in the model",
                spec.soil.material
            )
        })?;
        let steel_m = table.index_of(&spec.tester_material).ok_or_else(|| {
            format!(
                "{at}: key 'firmness.tester_material': '{}' is not in the model (models/transplant-72cell.toml has \"steel\")",
                spec.tester_material
            )
        })?;
        let (soil_particles, soil_report) = cached_soil_bed(
            scenario,
            &cache_dir(scenario, spec),
            &spec.soil,
            interrupted,
        )
        .map_err(fail)?;
        let axis = Vec3::new(
            spec.at[0] * spec.soil.length,
            spec.at[1] * spec.soil.width,
            0.0,
        );
        let radius = 0.5 * spec.tip_diameter;
        let surface = soil_particles
            .iter()
            .filter(|(c, r)| {
                let d = Vec3::new(c.x - axis.x, c.y - axis.y, 0.0).length();
                d < radius + r
            })
            .map(|(c, r)| c.z + r)
            .fold(f64::NEG_INFINITY, f64::max);
        if !surface.is_finite() {
            return Err(RunError::Failed(format!(
                "{at}: key 'firmness.at': no soil lies under the tip at {:?}",
                spec.at
            )));
        }
        let mut particles = Particles::new();
        let density = table.material(soil_m).density;
        for (c, r) in &soil_particles {
            particles.push(*c, *r, soil_m, density);
        }
        let n_soil = particles.len() as u32;
        let apex_start = surface + spec.start_gap;
        let mut walls = soil::bin_walls(
            soil_m,
            spec.soil.length,
            spec.soil.width,
            surface + spec.travel() + 0.3,
        );
        let tip_wall = walls.len();
        walls.extend(tester_walls(
            spec,
            steel_m,
            Vec3::new(axis.x, axis.y, apex_start),
        ));
        let ts = scenario.time_step(&table, &particles)?;
        for w in &ts.warnings {
            eprintln!("warning: {at}: {w}");
        }
        let config = scenario.spec.solver.world_config(&ts);
        let config = scenario
            .spec
            .guards
            .apply(config, &table, &particles, &walls);
        let mut world = World::new(particles, table.clone(), walls, config)
            .map_err(|e| format!("{at}: {e}"))?;
        let relaxed = bond_and_relax(
            &mut world,
            &bond_params,
            BondAndRelax {
                roots: RootSpec::default().place(0.0, 0.0, PotSpec::default().bottom_side),
                n_soil,
                bond_radius_factor: spec.bond_radius_factor,
                soil_rmin: soil_particles
                    .iter()
                    .map(|(_, r)| *r)
                    .fold(f64::INFINITY, f64::min),
                pot_rayleigh_time: ts.rayleigh_time,
                relax_time: spec.soil_relax_time,
                relax_speed: spec.soil_relax_speed,
            },
            interrupted,
        )
        .map_err(|e| fail(format!("{at}: {e}")))?;
        let mut facts = serde_json::Map::new();
        facts.insert("soil_particles".into(), json!(n_soil));
        facts.insert("soil_bed".into(), json!(soil_report));
        relaxed.insert_facts(&mut facts);
        facts.insert("surface_over_tip_m".into(), json!(surface));
        if spec.soil_sleeps {
            world.put_to_sleep(|_, _| false);
        }
        let down = Vec3::new(0.0, 0.0, -spec.speed);
        for w in [tip_wall, tip_wall + 1] {
            world.walls[w].linear_velocity = down;
        }
        world.restart_energy_account();
        let steps = (spec.travel() / spec.speed / ts.dt).ceil() as u64;
        let time_origin = world.time;
        self.on = Some(Pushing {
            tip_wall,
            shaft_wall: tip_wall + 1,
            surface,
            apex_start,
            dt: ts.dt,
            facts,
            reading: Reading::default(),
        });
        Ok(Stepping {
            world,
            time_step: ts,
            steps,
            time_origin,
            columns: [
                "tip_depth_m",
                "tip_force_n",
                "shaft_force_n",
                "firmness_n_cm2",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            sample_ends: false,
            steps_before: relaxed.relax_steps,
            setup_wall_seconds: started.elapsed().as_secs_f64(),
        })
    }

    fn after_step(&mut self, world: &World, at: Moment) -> Result<Flow, RunError> {
        let spec = self.spec;
        let on = self.on.as_mut().ok_or("the push was not set up")?;
        let depth = on.depth(spec, at.step);
        let pressure = world.walls[on.tip_wall].force.z / spec.area();
        if depth >= spec.read_from && depth <= spec.read_to {
            on.reading.window_sum += pressure;
            on.reading.window_steps += 1;
        }
        if depth >= 0.0 {
            on.reading.peak = on.reading.peak.max(pressure);
        }
        Ok(if depth >= spec.end_depth() {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }

    fn sample(&mut self, world: &World, at: Moment, row: &mut Vec<f64>) -> Result<(), String> {
        let spec = self.spec;
        let on = self.on.as_mut().ok_or("the push was not set up")?;
        let depth = on.depth(spec, at.step);
        let tip = world.walls[on.tip_wall].force.z;
        let firmness = tip / spec.area() * 1e-4;
        row.extend([depth, tip, world.walls[on.shaft_wall].force.z, firmness]);
        on.reading.curve.push((depth * 1e3, firmness));
        Ok(())
    }

    fn finish(
        &mut self,
        world: &World,
        out: &Path,
        _run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
        let spec = self.spec;
        let on = self.on.take().ok_or("the push was not set up")?;
        let r = &on.reading;
        line_plot(
            &out.join("firmness.svg"),
            &format!("{}: firmness against depth", self.scenario.spec.name),
            "depth of the tip's base (mm)",
            "force / tip area (N/cm²)",
            &[Curve {
                label: "tip",
                points: r.curve.clone(),
            }],
            false,
        )?;
        let mut obs = serde_json::Map::new();
        let mean = (r.window_steps > 0).then(|| r.window_sum / r.window_steps as f64 * 1e-4);
        obs.insert("firmness_n_cm2".into(), json!(mean));
        obs.insert("firmness_kpa".into(), json!(mean.map(|m| m * 10.0)));
        obs.insert("peak_firmness_n_cm2".into(), json!(r.peak * 1e-4));
        obs.insert(
            "read_depth_mm".into(),
            json!([spec.read_from * 1e3, spec.read_to * 1e3]),
        );
        obs.insert("tip_area_cm2".into(), json!(spec.area() * 1e4));
        obs.insert(
            "soil_awake_at_end".into(),
            json!(world.particles.len() - world.sleeping),
        );
        obs.insert("bonds_broken".into(), json!(world.bonds.broken_count()));
        obs.insert("tester".into(), json!(spec));
        obs.extend(on.facts);
        Ok(obs)
    }

    fn save(&self, out: &mut Encoder) {
        if let Some(on) = &self.on {
            on.reading.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        let on = self.on.as_mut().ok_or("the push was not set up")?;
        on.reading = Persist::load(input)?;
        Ok(())
    }
}
