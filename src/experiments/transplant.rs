//! The transplanting run of the study, in simulation: a duckbill planter (the `[mechanism]`
//! table: URDF, carriage speed, rotor rate from λ or plant spacing, jaw cam) passes over a
//! bonded, compacted soil bin with a bonded plug-seedling pot in one of its cups. The pot
//! starts at rest in the closed cup, seated on the jaws; the cup carries it down, its tip
//! punches the hole, the cam opens the jaws near the lowest point, the pot falls into the
//! hole and the planter leaves. The balance then weighs what still holds to the root ball
//! (matrix loss), and the pot's tilt and depth in the hole are measured.
//!
//! Two variants (`planter_enters_hole`): the planter enters the soil and makes the hole, or
//! the hole is made beforehand (every soil sphere the carrying cup and its jaws would touch
//! on their scheduled way down to the lowest point removed, the jaws' opening there
//! included: the hole the entering planter holds open as the pot drops) and the planter
//! passes `no_entry_clearance` above the surface, releasing the pot into it.
//!
//! The planter is placed by the experiment: its root is shifted so that the carrying cup's
//! tip reaches its next lowest point at `depth` below the surface, over the middle of the
//! bin, and the mechanism's clock is set so that the run starts with that tip
//! `start_above_surface` above the soil on its way down (so a study over speeds and depths
//! needs no start angle per point). The pot is seated in the cup with a little play
//! (`seat_play`, drawn from `seat_seed`: the replicates of a transplant vary it with the
//! pot's packing). The coupling is [`crate::coupling::PlanterCoupling`]; every
//! `inside_check_every` steps the run checks that no particle got inside a planter wall.
//!
//! Pictures: the pot and the planter cut through the hole at the start, when the jaws open,
//! just past the lowest point and at the end (`pictures/`, side by side in `phases.png`),
//! rendered by [`crate::io::render`]; the loose matrix is drawn apart from the root ball.

use super::run_loop::{self, Experiment, Finished, Flow, Stepping};
use crate::builders::pot;
use crate::builders::pot_on_soil::{
    bond_and_relax, cache_dir, cached, cached_soil_bed, pot_recipe, BondAndRelax, PotOnSoilSpec,
};
use crate::coupling::PlanterCoupling;
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::dem::world::{Proximity, World};
use crate::dem::Vec3;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::io::render::{Camera, Image, Scene, Section, Sphere, Triangle};
use crate::io::vtk::write_pvd;
use crate::mechanism::{Mechanism, MechanismConfig, UrdfModel};
use crate::probes::balance::Balance;
use crate::probes::body::BodyTracker;
use crate::probes::{Moment, Probe};
use crate::rng::SplitMix64;
use crate::run::{RunControl, RunError, RunOptions, Summary};
use crate::scenario::kinds::{from_table, KindSchema, KindSettings, RunSize};
use crate::scenario::Scenario;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::Cuboid;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::sync::Arc;

/// The `[transplant]` table: the variant, the depth, which cup carries the pot, how the
/// planter is read, beside the recipe of the bin and the pot ([`PotOnSoilSpec`], whose keys
/// sit in the same table).
#[derive(Clone, Debug, Serialize)]
pub struct TransplantSpec {
    /// The planter punches the hole (true), or the hole is made beforehand and the planter
    /// passes above the surface (false).
    pub planter_enters_hole: bool,
    /// Planting depth: the carrying cup's tip at its lowest below the soil surface, m.
    pub depth: f64,
    /// Which of the mechanism's `tips` is the carrying cup's.
    pub cup: usize,
    /// The pot's bottom sits this far above the closed cup's tip at the start, m (on the
    /// jaws, with a small gap).
    pub pot_seat_above_tip: f64,
    /// The joint whose load is the jaw opening load (default: the carrying cup's front jaw,
    /// `cup<N>_jaw_front`).
    pub jaw_joint: String,
    /// DEM material of the planter's walls.
    pub planter_material: String,
    /// Without entry: the tip's lowest point is this far above the surface, m.
    pub no_entry_clearance: f64,
    /// The run stops once, after the lowest point, the tip is this far above the surface and
    /// the pot's centre is slower than `rest_speed`, m.
    pub leave_height: f64,
    /// See `leave_height`, m/s.
    pub rest_speed: f64,
    /// The run starts with the carrying cup's tip this far above the surface, on its way
    /// down to the lowest point (the mechanism's clock is set there), m.
    pub start_above_surface: f64,
    /// Every this many steps the run checks that no particle's centre lies inside a
    /// planter wall (tunnelled into a jaw), and stops naming it if one does; 0: never.
    pub inside_check_every: u64,
    /// How far the pot may sit off the cup's centre line, each way in x and y, m: each
    /// pot is seated at an offset and turned about the vertical (up to ±10°) drawn from
    /// `seat_seed`, as pots dropped into a cup by a feeder come to rest.
    pub seat_play: f64,
    /// The seed of the seat's offset and turn (a replicate of a transplant varies it).
    pub seat_seed: u64,
    /// The bin sleeps from the start (held still, it costs little) and wakes where the
    /// planter's walls touch it or a neighbour moves faster than `[solver] wake_speed`.
    pub soil_sleeps: bool,
    /// Soil farther than this from every pot particle and from every planter wall's bounding
    /// box sleeps (held still, it costs little) until the pot or the planter comes this
    /// close, m; checked every 10 steps, with the distance they can cover in them added.
    /// Sleepers are a fixed, rough boundary to the live soil, so this is an approximation
    /// whose error falls with the distance; set `[solver] wake_speed = inf` with it (the
    /// bonded bed's waves would otherwise wake the whole bin), and see
    /// `scenarios/study-transplant-far-bin-asleep.toml` for what it changes. 0 (the default):
    /// the whole bin is live. Not with `soil_sleeps`.
    pub soil_sleeps_beyond: f64,
    /// Woken soil goes back to sleep once it is slower than this (m/s, centre and surface)
    /// and farther than 1.25 × the waking distance from the pot and the planter: the soil
    /// the planter has passed. 0 (the default): woken soil stays awake. Needs
    /// `soil_sleeps_beyond`.
    pub soil_sleeps_again_below: f64,
    /// The soil within one sphere diameter of the bin's floor and side walls is held fixed
    /// once the bed has come to rest: the bin is a cut of a larger soil bin, and the soil
    /// beyond it holds its edges. Without it the bonded bed is one block a planter gripping
    /// soil between its jaws lifts and tips out of the bin.
    pub anchor_bin_edges: bool,
    /// A piece of the pot flung this far beyond the bin's footprint (or as far above the
    /// space a metre over it) and no longer bonded to the pot it broke from is matrix lost
    /// for good: it is held still where it is, so that it does not fly on out of the guarded
    /// domain and end the pass; soil flung that far is held still too, m (0: never).
    pub stray_beyond: f64,
    /// The soil bin, the pot, their bonds and the bin's relaxation.
    #[serde(flatten)]
    pub assembly: PotOnSoilSpec,
}

/// The experiment's own keys of a `[transplant]` table.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransplantKeys {
    #[serde(default = "yes")]
    planter_enters_hole: bool,
    depth: f64,
    #[serde(default)]
    cup: usize,
    #[serde(default = "default_seat")]
    pot_seat_above_tip: f64,
    jaw_joint: Option<String>,
    #[serde(default = "default_planter_material")]
    planter_material: String,
    #[serde(default = "default_clearance")]
    no_entry_clearance: f64,
    #[serde(default = "default_leave_height")]
    leave_height: f64,
    #[serde(default = "default_rest_speed")]
    rest_speed: f64,
    #[serde(default = "default_start_above_surface")]
    start_above_surface: f64,
    #[serde(default = "default_inside_check_every")]
    inside_check_every: u64,
    #[serde(default = "default_seat_play")]
    seat_play: f64,
    #[serde(default)]
    seat_seed: u64,
    #[serde(default)]
    soil_sleeps: bool,
    #[serde(default)]
    soil_sleeps_beyond: f64,
    #[serde(default)]
    soil_sleeps_again_below: f64,
    #[serde(default = "yes")]
    anchor_bin_edges: bool,
    #[serde(default = "default_stray_beyond")]
    stray_beyond: f64,
}

const TRANSPLANT_KEYS: &[&str] = &[
    "planter_enters_hole",
    "depth",
    "cup",
    "pot_seat_above_tip",
    "jaw_joint",
    "planter_material",
    "no_entry_clearance",
    "leave_height",
    "rest_speed",
    "start_above_surface",
    "inside_check_every",
    "seat_play",
    "seat_seed",
    "soil_sleeps",
    "soil_sleeps_beyond",
    "soil_sleeps_again_below",
    "anchor_bin_edges",
    "stray_beyond",
];

fn yes() -> bool {
    true
}
/// The closed jaws' inner faces are 12 mm apart (with their 2 mm half-thickness) 46 mm
/// above the tip: where the 20 mm bottom of a 72-cell pot rests; 3 mm more of gap.
fn default_seat() -> f64 {
    0.049
}
fn default_planter_material() -> String {
    "steel".into()
}
fn default_clearance() -> f64 {
    0.005
}
fn default_leave_height() -> f64 {
    0.02
}
fn default_rest_speed() -> f64 {
    0.02
}
fn default_start_above_surface() -> f64 {
    0.01
}
fn default_inside_check_every() -> u64 {
    10
}
fn default_stray_beyond() -> f64 {
    0.3
}
fn default_seat_play() -> f64 {
    0.002
}

/// The settings of a transplant scenario: its `[transplant]` and `[mechanism]` tables.
#[derive(Clone, Debug, Serialize)]
pub struct TransplantSettings {
    /// The `[transplant]` table.
    pub transplant: TransplantSpec,
    /// The `[mechanism]` table.
    pub mechanism: MechanismConfig,
}

fn take_table(tables: &mut toml::Table, at: &str, name: &str) -> Result<toml::Table, String> {
    match tables.remove(name) {
        Some(toml::Value::Table(t)) => Ok(t),
        Some(other) => Err(format!(
            "{at}: key '{name}': expected a table, found {}",
            other.type_str()
        )),
        None => Err(format!(
            "{at}: key '{name}': missing; a transplant scenario needs [transplant] (depth, soil, pot) and [mechanism] (urdf, joints)"
        )),
    }
}

impl TransplantSettings {
    fn parse(mut tables: toml::Table, at: &str) -> Result<Self, String> {
        let transplant = take_table(&mut tables, at, "transplant")?;
        let mechanism = take_table(&mut tables, at, "mechanism")?;
        let (own, assembly) =
            PotOnSoilSpec::split_from(transplant, at, "transplant", TRANSPLANT_KEYS)?;
        let keys: TransplantKeys = from_table(own, at, "transplant")?;
        let mechanism: MechanismConfig = from_table(mechanism, at, "mechanism")?;
        let spec = TransplantSpec {
            planter_enters_hole: keys.planter_enters_hole,
            depth: keys.depth,
            cup: keys.cup,
            pot_seat_above_tip: keys.pot_seat_above_tip,
            jaw_joint: keys
                .jaw_joint
                .unwrap_or_else(|| format!("cup{}_jaw_front", keys.cup)),
            planter_material: keys.planter_material,
            no_entry_clearance: keys.no_entry_clearance,
            leave_height: keys.leave_height,
            rest_speed: keys.rest_speed,
            start_above_surface: keys.start_above_surface,
            inside_check_every: keys.inside_check_every,
            seat_play: keys.seat_play,
            seat_seed: keys.seat_seed,
            soil_sleeps: keys.soil_sleeps,
            soil_sleeps_beyond: keys.soil_sleeps_beyond,
            soil_sleeps_again_below: keys.soil_sleeps_again_below,
            anchor_bin_edges: keys.anchor_bin_edges,
            stray_beyond: keys.stray_beyond,
            assembly,
        };
        let settings = Self {
            transplant: spec,
            mechanism,
        };
        settings.validate(at)?;
        Ok(settings)
    }

    fn validate(&self, at: &str) -> Result<(), String> {
        let s = &self.transplant;
        let bad = |key: &str, found: String, expected: &str| {
            Err(format!(
                "{at}: key '{key}': found {found}, expected {expected}"
            ))
        };
        for (key, v) in [
            ("transplant.depth", s.depth),
            ("transplant.pot_seat_above_tip", s.pot_seat_above_tip),
            ("transplant.leave_height", s.leave_height),
            ("transplant.rest_speed", s.rest_speed),
            ("transplant.start_above_surface", s.start_above_surface),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, v.to_string(), "a value > 0");
            }
        }
        if !(s.seat_play >= 0.0 && s.seat_play.is_finite()) {
            return bad(
                "transplant.seat_play",
                s.seat_play.to_string(),
                "a distance ≥ 0 (m)",
            );
        }
        if !(s.no_entry_clearance >= 0.0 && s.no_entry_clearance.is_finite()) {
            return bad(
                "transplant.no_entry_clearance",
                s.no_entry_clearance.to_string(),
                "a distance ≥ 0 (m)",
            );
        }
        for (key, v) in [
            ("transplant.soil_sleeps_beyond", s.soil_sleeps_beyond),
            (
                "transplant.soil_sleeps_again_below",
                s.soil_sleeps_again_below,
            ),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(key, v.to_string(), "a value ≥ 0 (0: off)");
            }
        }
        if s.soil_sleeps_again_below > 0.0 && s.soil_sleeps_beyond == 0.0 {
            return bad(
                "transplant.soil_sleeps_again_below",
                s.soil_sleeps_again_below.to_string(),
                "0 while transplant.soil_sleeps_beyond is 0 (the whole bin is live)",
            );
        }
        if s.soil_sleeps && s.soil_sleeps_beyond > 0.0 {
            return bad(
                "transplant.soil_sleeps_beyond",
                s.soil_sleeps_beyond.to_string(),
                "0 while transplant.soil_sleeps is true (that puts the whole bin to sleep; set one of the two)",
            );
        }
        if s.depth >= s.assembly.soil.depth {
            return bad(
                "transplant.depth",
                s.depth.to_string(),
                &format!(
                    "less than the bin's depth transplant.soil.depth = {}",
                    s.assembly.soil.depth
                ),
            );
        }
        let m = &self.mechanism;
        if m.urdf.is_empty() {
            return bad(
                "mechanism.urdf",
                "nothing".into(),
                "the planter's URDF file",
            );
        }
        if s.cup >= m.tips.len() {
            return bad(
                "transplant.cup",
                s.cup.to_string(),
                &format!("the index of one of the {} mechanism.tips", m.tips.len()),
            );
        }
        if m.rotor_joint.is_none() {
            return bad(
                "mechanism.rotor_joint",
                "nothing".into(),
                "the rotor's joint (its torque is reported)",
            );
        }
        Ok(())
    }
}

fn parse_transplant(tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    Ok(Arc::new(TransplantSettings::parse(tables, at)?))
}

inventory::submit! {
    KindSchema {
        name: "transplant",
        summary: "the study's transplanting run: a duckbill planter from URDF carries a bonded pot in one cup into a bonded soil bin, punches the hole (or releases over a ready one), opens its jaws; matrix loss, pot tilt and depth, hole size, jaw and drive loads",
        tables: &["transplant", "mechanism"],
        parse: parse_transplant,
    }
}

impl KindSettings for TransplantSettings {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut map = serde_json::Map::new();
        map.insert("transplant".into(), json!(self.transplant));
        map.insert("mechanism".into(), json!(self.mechanism));
        map
    }

    fn describe(&self) -> Option<String> {
        Some(format!(
            "planting depth {} m, the planter {} the hole (bin and pot are built or read from the cache at run time)",
            self.transplant.depth,
            if self.transplant.planter_enters_hole {
                "punches"
            } else {
                "does not enter"
            }
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        let mut run = Transplant {
            scenario,
            settings: self,
            out,
            on: None,
        };
        run_loop::run(&mut run, scenario, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        super::drop::assembly_size(scenario, &self.transplant.assembly)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// A transplanting run on the run loop.
pub struct Transplant<'a> {
    scenario: &'a Scenario,
    settings: &'a TransplantSettings,
    /// The output directory (the planter's frames go there as the run goes).
    out: &'a Path,
    on: Option<Running>,
}

/// Peaks of the loads over the run (absolute values but the draft's).
#[derive(Clone, Copy, Debug, Default)]
struct Peaks {
    draft: f64,
    vertical: f64,
    jaw_load: f64,
    drive_torque: f64,
}

crate::persist_fields!(Peaks {
    draft,
    vertical,
    jaw_load,
    drive_torque
});

/// When the phases of the run happened (s from the start, NaN until they do).
#[derive(Clone, Copy, Debug)]
struct Phases {
    tip_in_soil: f64,
    jaws_open: f64,
    lowest_point: f64,
    lowest_tip_z: f64,
    pot_in_hole: f64,
    tip_out_of_soil: f64,
}

impl Default for Phases {
    fn default() -> Self {
        Self {
            tip_in_soil: f64::NAN,
            jaws_open: f64::NAN,
            lowest_point: f64::NAN,
            lowest_tip_z: f64::INFINITY,
            pot_in_hole: f64::NAN,
            tip_out_of_soil: f64::NAN,
        }
    }
}

crate::persist_fields!(Phases {
    tip_in_soil,
    jaws_open,
    lowest_point,
    lowest_tip_z,
    pot_in_hole,
    tip_out_of_soil
});

/// What a transplanting run keeps between steps.
struct Running {
    coupling: PlanterCoupling,
    n_soil: u32,
    surface: f64,
    /// Where the hole is meant to be (the tip's scheduled lowest point), x and y.
    hole_centre: Vec3,
    soil_radius: f64,
    dt: f64,
    /// How deep (× its radius) a centre may lie inside a planter wall: the overlap the
    /// guards allow beyond one radius ([`crate::coupling::particle_inside_link`]).
    inside_allowance: f64,
    tip_link: usize,
    jaw_joint: usize,
    rotor_joint: usize,
    pot: BodyTracker,
    balance: Balance,
    /// Stable ids of the pot's top and bottom thirds (the tilt is between their centroids).
    pot_top: Vec<u32>,
    pot_bottom: Vec<u32>,
    peaks: Peaks,
    phases: Phases,
    /// (time, draft, vertical force) and (time, jaw load, drive torque) per series row.
    force_curve: Vec<(f64, f64, f64)>,
    torque_curve: Vec<(f64, f64, f64)>,
    /// (time, planter's lift on the pot, soil's lift on it) per series row.
    support_curve: Vec<(f64, f64, f64)>,
    /// Planter frames written: (time, file relative to the output directory).
    planter_frames: Vec<(f64, String)>,
    /// Phase pictures written: (time, file relative to the output directory).
    pictures: Vec<(f64, String)>,
    /// The side view of the pictures, and the plane (y) cutting the bin through the hole.
    camera: Camera,
    section_y: f64,
    frame_every: u64,
    /// Beyond it a pot piece no longer bonded to the pot is held still (`stray_beyond`).
    scene: PlantingSpace,
    /// Awake soil particles summed over the steps (their mean is reported).
    awake_soil_steps: f64,
    facts: serde_json::Map<String, serde_json::Value>,
}

impl Transplant<'_> {
    fn running(&mut self) -> Result<&mut Running, String> {
        self.on
            .as_mut()
            .ok_or_else(|| "the transplant was not set up".to_string())
    }
}

/// The lowest point of `tip_link`'s scheduled path over `window` seconds of the mechanism's
/// clock from `t0`: (time, position).
fn lowest_scheduled(mechanism: &Mechanism, tip_link: usize, t0: f64, window: f64) -> (f64, Vec3) {
    const SAMPLES: usize = 4000;
    let mut best = (t0, Vec3::splat(f64::INFINITY));
    for k in 0..=SAMPLES {
        let t = t0 + window * k as f64 / SAMPLES as f64;
        let p = mechanism.scheduled_motion(t)[tip_link].pose.translation;
        if p.z < best.1.z {
            best = (t, p);
        }
    }
    best
}

/// The last time before `t_low`, within `window` seconds, at which `tip_link`'s scheduled
/// height is `z` or more (to a ten-thousandth of the window), if any.
fn last_time_above(
    mechanism: &Mechanism,
    tip_link: usize,
    t_low: f64,
    window: f64,
    z: f64,
) -> Option<f64> {
    const SAMPLES: usize = 10_000;
    (0..=SAMPLES)
        .map(|k| t_low - window * k as f64 / SAMPLES as f64)
        .find(|&t| mechanism.scheduled_motion(t)[tip_link].pose.translation.z >= z)
}

/// Whether `link` is `ancestor` or hangs from it.
fn hangs_from(model: &UrdfModel, link: usize, ancestor: usize) -> bool {
    let mut at = link;
    loop {
        if at == ancestor {
            return true;
        }
        match model.links[at].parent_joint {
            Some(j) => at = model.joints[j].parent,
            None => return false,
        }
    }
}

/// Removes from `soil` every sphere that the carrying cup (the link `cup` and every link
/// hanging from it) touches anywhere on its scheduled path over `window` seconds from the
/// mechanism's clock: the hole the planter would punch, made before the run. Returns how
/// many were removed.
fn carve_swept_hole(
    mechanism: &Mechanism,
    cup: usize,
    window: f64,
    step_length: f64,
    soil: &mut Vec<(Vec3, f64)>,
) -> usize {
    let model = mechanism.model();
    let colliders: Vec<_> = mechanism
        .colliders()
        .iter()
        .filter(|c| hangs_from(model, c.link, cup))
        .collect();
    let top = soil
        .iter()
        .map(|(c, r)| c.z + r)
        .fold(f64::NEG_INFINITY, f64::max);
    // Samples close enough that no sphere slips between two poses of a wall.
    let t0 = mechanism.time();
    let coarse = 400;
    let mut longest: f64 = 0.0;
    let mut last = mechanism.scheduled_motion(t0)[cup].pose.translation;
    for k in 1..=coarse {
        let p = mechanism.scheduled_motion(t0 + window * k as f64 / coarse as f64)[cup]
            .pose
            .translation;
        longest = longest.max((p - last).length());
        last = p;
    }
    let samples = ((coarse as f64 * longest / step_length).ceil() as usize).max(coarse);
    let mut gone = vec![false; soil.len()];
    for k in 0..=samples {
        let t = t0 + window * k as f64 / samples as f64;
        let motions = mechanism.scheduled_motion(t);
        for c in &colliders {
            let pose = motions[c.link].pose * c.local_pose;
            let aabb = c.shape.compute_aabb(&pose);
            if aabb.mins.z > top {
                continue;
            }
            for (i, (centre, r)) in soil.iter().enumerate() {
                if gone[i]
                    || centre.x < aabb.mins.x - r
                    || centre.x > aabb.maxs.x + r
                    || centre.y < aabb.mins.y - r
                    || centre.y > aabb.maxs.y + r
                    || centre.z < aabb.mins.z - r
                    || centre.z > aabb.maxs.z + r
                {
                    continue;
                }
                if c.shape.distance_to_point(&pose, *centre, true) < *r {
                    gone[i] = true;
                }
            }
        }
    }
    let before = soil.len();
    let mut k = 0;
    soil.retain(|_| {
        k += 1;
        !gone[k - 1]
    });
    before - soil.len()
}

/// The bin's floor and four side walls; the sides are boxes reaching `rim` above the floor,
/// so that the pot carried round outside the bin's footprint meets none of them.
/// Holds fixed the soil particles (ids below `n_soil`) within one diameter of the floor or
/// the side walls of a `length` × `width` bin; returns how many.
fn anchor_bin_edges(particles: &mut Particles, n_soil: u32, length: f64, width: f64) -> usize {
    let mut anchored = 0;
    for k in 0..particles.len() {
        if particles.id[k] >= n_soil {
            continue;
        }
        let (c, d) = (particles.position[k], 2.0 * particles.radius[k]);
        let near_edge = c.z < d || c.x < d || c.x > length - d || c.y < d || c.y > width - d;
        if near_edge {
            particles.fix(k);
            anchored += 1;
        }
    }
    anchored
}

/// The pot's own broken bonds: both ends pot spheres (ids at or above `n_soil`; a bond's
/// smaller id comes first).
fn pot_bonds_broken(world: &World, n_soil: u32) -> usize {
    world.bonds.broken_count_where(|ids| ids[0] >= n_soil)
}

/// Steps between two looks for pot pieces flung out of the scene.
const STRAY_CHECK_EVERY: u64 = 100;
/// Steps between two looks at which far soil wakes or goes back to sleep.
const WAKE_CHECK_EVERY: u64 = 10;
/// Soil put back to sleep lies this much farther out than soil woken, so that sleeping and
/// waking do not take turns on the same particles.
const SLEEP_AGAIN_FARTHER: f64 = 1.25;

/// The space within `reach` of the pot's free particles and of the planter walls' bounding
/// boxes (`walls` of the world's walls): the soil that must be live.
fn near_pot_and_planter(
    world: &World,
    n_soil: u32,
    walls: std::ops::Range<usize>,
    reach: f64,
) -> Proximity {
    let boxes = world.walls[walls]
        .iter()
        .filter_map(|w| w.world_aabb())
        .map(|(lo, hi)| (lo, hi, reach));
    // A piece held still for good (flung off, `stray_beyond`) disturbs nothing.
    Proximity::within_and_around(
        &world.particles,
        |p, k| (p.id[k] >= n_soil && p.inv_mass[k] > 0.0).then_some(reach),
        boxes,
    )
}

/// Soil spheres stepped now: the bin less its sleepers (the pot never sleeps).
fn awake_soil(world: &World, n_soil: u32) -> usize {
    n_soil as usize - world.sleeping
}

/// The fastest a pot particle or a point of a planter wall near the particles moves, m/s.
fn fastest(world: &World, n_soil: u32, walls: std::ops::Range<usize>) -> f64 {
    let p = &world.particles;
    let pot = (0..p.len())
        .filter(|&k| p.id[k] >= n_soil)
        .map(|k| p.velocity[k].length())
        .fold(0.0, f64::max);
    world.walls[walls]
        .iter()
        .map(|w| w.speed_bound())
        .fold(pot, f64::max)
}

/// The space a transplant happens in: the bin's footprint and a metre above its surface,
/// grown by a margin on every side.
#[derive(Clone, Copy, Debug)]
struct PlantingSpace {
    lo: Vec3,
    hi: Vec3,
}

impl PlantingSpace {
    fn new(length: f64, width: f64, surface: f64, margin: f64) -> Self {
        Self {
            lo: Vec3::new(-margin, -margin, f64::NEG_INFINITY),
            hi: Vec3::new(length + margin, width + margin, surface + 1.0 + margin),
        }
    }

    fn holds(&self, x: Vec3) -> bool {
        x.cmpge(self.lo).all() && x.cmple(self.hi).all()
    }
}

/// Holds still every soil sphere outside `scene`, and every pot sphere (id ≥ `n_soil`)
/// outside it whose id is not in `held` (the sorted ids bonded to the pot's anchor): a piece
/// of the pot flung off is lost matrix, soil flung that far (squeezed out by the jaws) is out
/// of the bin, and held where they are they cannot leave the guarded domain. `held` is asked
/// for only when some pot sphere is outside. Returns how many were newly held.
fn hold_strays(
    p: &mut Particles,
    n_soil: u32,
    scene: &PlantingSpace,
    held: impl FnOnce() -> Vec<u32>,
) -> usize {
    let out: Vec<usize> = (0..p.len())
        .filter(|&k| p.inv_mass[k] > 0.0 && !scene.holds(p.position[k]))
        .collect();
    if out.is_empty() {
        return 0;
    }
    let held = if out.iter().any(|&k| p.id[k] >= n_soil) {
        held()
    } else {
        Vec::new()
    };
    let mut newly = 0;
    for k in out {
        if p.id[k] < n_soil || held.binary_search(&p.id[k]).is_err() {
            p.fix(k);
            newly += 1;
        }
    }
    newly
}

fn bin(material: u16, length: f64, width: f64, rim: f64) -> Vec<Wall> {
    let t = 0.01;
    let side = |name: &str, centre: Vec3, half: Vec3| {
        Wall::shape(
            name,
            material,
            Arc::new(Cuboid::new(half)),
            true,
            Pose::from_translation(centre),
        )
    };
    let h = 0.5 * rim;
    vec![
        Wall::plane("bin.floor", material, Vec3::ZERO, Vec3::Z),
        side(
            "bin.xmin",
            Vec3::new(-t, 0.5 * width, h),
            Vec3::new(t, 0.5 * width + 2.0 * t, h),
        ),
        side(
            "bin.xmax",
            Vec3::new(length + t, 0.5 * width, h),
            Vec3::new(t, 0.5 * width + 2.0 * t, h),
        ),
        side(
            "bin.ymin",
            Vec3::new(0.5 * length, -t, h),
            Vec3::new(0.5 * length, t, h),
        ),
        side(
            "bin.ymax",
            Vec3::new(0.5 * length, width + t, h),
            Vec3::new(0.5 * length, t, h),
        ),
    ]
}

impl Experiment for Transplant<'_> {
    fn set_up(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError> {
        let scenario = self.scenario;
        let spec = &self.settings.transplant;
        let recipe = &spec.assembly;
        let at = &scenario.origin;
        let fail = |e: String| {
            if interrupted() {
                RunError::StoppedInSetup(e)
            } else {
                RunError::Failed(e)
            }
        };
        let table = scenario.model.build(&scenario.model_origin)?;
        let bond_params = scenario.model.bond_params(&table, &scenario.model_origin)?;
        let material = |key: &str, name: &str| {
            table
                .index_of(name)
                .ok_or_else(|| format!("{at}: {key} '{name}' is not in the model"))
        };
        let soil_m = material("transplant.soil.material", &recipe.soil.material)?;
        let pot_m = material("transplant.pot.material", &recipe.pot.material)?;
        let steel_m = material("transplant.planter_material", &spec.planter_material)?;
        let cache = cache_dir(scenario, recipe);
        let (mut soil_particles, soil_report) =
            cached_soil_bed(scenario, &cache, &recipe.soil, interrupted).map_err(fail)?;
        let pot_recipe = pot_recipe(scenario, &recipe.pot);
        let (pot_particles, pot_report) = cached(&cache, "pot", &pot_recipe, || {
            pot::build(&recipe.pot, &table, interrupted)
        })
        .map_err(fail)?;
        let surface = soil_particles
            .iter()
            .map(|(c, r)| c.z + r)
            .fold(f64::NEG_INFINITY, f64::max);
        let soil_radius = soil_particles
            .iter()
            .map(|(_, r)| *r)
            .fold(f64::INFINITY, f64::min);

        // Place the planter: the carrying tip's lowest point at the depth, mid-bin.
        let duration = scenario.spec.time.duration;
        let mut config = self.settings.mechanism.clone();
        let probe =
            Mechanism::new(&config, &scenario.base_dir).map_err(|e| format!("{at}: {e}"))?;
        let tip_link = probe.tip_link(spec.cup);
        let rotor_name = config.rotor_joint.clone().unwrap_or_default();
        let rotor_joint = probe
            .joint_index(&rotor_name)
            .map_err(|e| format!("{at}: key 'mechanism.rotor_joint': {e}"))?;
        let t0 = probe.time();
        let rate = probe.scheduled_joints(t0 + 1e-9).1[rotor_joint];
        if !(rate.abs() > 0.0 && rate.is_finite()) {
            return Err(RunError::Failed(format!(
                "{at}: key 'mechanism.joints.{rotor_name}': the rotor does not turn (rate {rate} rad/s); a transplant needs a turning rotor"
            )));
        }
        let period = std::f64::consts::TAU / rate.abs();
        // The next lowest point at least half a turn on, so that the way down lies ahead.
        let (t_low, lowest) = lowest_scheduled(&probe, tip_link, t0 + 0.5 * period, period);
        let hole_centre = Vec3::new(0.5 * recipe.soil.length, 0.5 * recipe.soil.width, surface);
        let shift = hole_centre - spec.depth * Vec3::Z - lowest;
        let start_z = surface + spec.start_above_surface - shift.z;
        let t_start = last_time_above(&probe, tip_link, t_low, 0.5 * period, start_z).ok_or_else(
            || {
                format!(
                    "{at}: key 'transplant.start_above_surface': the carrying tip is never {} m above the surface in the half turn before its lowest point",
                    spec.start_above_surface
                )
            },
        )?;
        config.initial_time_s = t_start;
        for (r, s) in config
            .root_xyz_m
            .iter_mut()
            .zip([shift.x, shift.y, shift.z])
        {
            *r += s;
        }
        let mut facts = serde_json::Map::new();
        if !spec.planter_enters_hole {
            let placed =
                Mechanism::new(&config, &scenario.base_dir).map_err(|e| format!("{at}: {e}"))?;
            let model = placed.model();
            let cup = model.joints[model.links[tip_link]
                .parent_joint
                .ok_or_else(|| format!("{at}: the tip link has no parent joint"))?]
            .parent;
            // The hole the entering planter holds open when the pot drops: what the cup and
            // its jaws sweep from the start to the lowest point (the way down with the jaws
            // shut, then their opening); the rise with the jaws open cuts no new hole.
            let removed = carve_swept_hole(
                &placed,
                cup,
                t_low - t_start,
                0.5 * soil_radius,
                &mut soil_particles,
            );
            facts.insert("soil_removed_for_hole".into(), json!(removed));
            config.root_xyz_m[2] += spec.depth + spec.no_entry_clearance;
        }
        let mechanism =
            Mechanism::new(&config, &scenario.base_dir).map_err(|e| format!("{at}: {e}"))?;
        let jaw_joint = mechanism
            .joint_index(&spec.jaw_joint)
            .map_err(|e| format!("{at}: key 'transplant.jaw_joint': {e}"))?;

        // Particles: the bin, then the pot seated in the closed cup, moving with it.
        let mut particles = Particles::new();
        let soil_density = table.material(soil_m).density;
        for (c, r) in &soil_particles {
            particles.push(*c, *r, soil_m, soil_density);
        }
        let n_soil = particles.len() as u32;
        let tip = mechanism.link_motion(tip_link);
        let mut draw = SplitMix64::new(spec.seat_seed ^ 0x5ea7_5eed);
        let offset = Vec3::new(
            draw.range(-spec.seat_play, spec.seat_play),
            draw.range(-spec.seat_play, spec.seat_play),
            0.0,
        );
        let turn = Rotation::from_rotation_z(draw.range(-10.0, 10.0).to_radians());
        let seat = tip.pose.translation + spec.pot_seat_above_tip * Vec3::Z + offset;
        let mut anchor = Vec::new();
        let (mut pot_top, mut pot_bottom) = (Vec::new(), Vec::new());
        let third = recipe.pot.height / 3.0;
        for (c, r) in &pot_particles {
            let id = particles.push(turn * *c + seat, *r, pot_m, pot_report.particle_density);
            if recipe.pot.is_anchor(*c, Vec3::ZERO) {
                anchor.push(id);
            }
            if c.z > 2.0 * third {
                pot_top.push(id);
            } else if c.z < third {
                pot_bottom.push(id);
            }
        }
        let pot_mass: f64 = (n_soil as usize..particles.len())
            .map(|k| particles.mass[k])
            .sum();
        let mut walls = bin(
            soil_m,
            recipe.soil.length,
            recipe.soil.width,
            surface + 4.0 * soil_radius,
        );
        let first_wall = walls.len();
        walls.extend(PlanterCoupling::walls(&mechanism, steel_m));
        let coupling = PlanterCoupling::new(mechanism, first_wall);
        // A planter that starts in the soil would be met by overlaps no step resolves.
        if let Some((id, wall)) =
            crate::coupling::particle_touching_link(&particles, &walls[first_wall..], |id| {
                id < n_soil
            })
        {
            return Err(RunError::Failed(format!(
                "{at}: soil particle {id} lies in the planter's '{wall}' at the start: start the rotor earlier ([mechanism.joints.<rotor>] initial_deg) or plant shallower"
            )));
        }
        let ts = scenario.time_step(&table, &particles)?;
        for w in &ts.warnings {
            eprintln!("warning: {at}: {w}");
        }
        let world_config = scenario.spec.solver.world_config(&ts);
        let world_config = scenario
            .spec
            .guards
            .apply(world_config, &table, &particles, &walls);
        // A centre may sink into a wall as far as the overlap guard lets two particles
        // overlap beyond one radius (and no further than a quarter of the wall's thickness).
        let inside_allowance = (world_config.max_overlap_ratio - 1.0).max(0.0);
        let mut world = World::new(particles, table.clone(), walls, world_config)
            .map_err(|e| format!("{at}: {e}"))?;
        let relaxed = bond_and_relax(
            &mut world,
            &bond_params,
            BondAndRelax {
                // Roots are placed over the pot as seated in the cup.
                roots: recipe.roots.place(seat.x, seat.y, recipe.pot.bottom_side),
                n_soil,
                bond_radius_factor: recipe.bond_radius_factor,
                soil_rmin: soil_radius,
                pot_rayleigh_time: ts.rayleigh_time,
                relax_time: recipe.soil_relax_time,
                relax_speed: recipe.soil_relax_speed,
            },
            interrupted,
        )
        .map_err(|e| fail(format!("{at}: {e}")))?;
        if spec.anchor_bin_edges {
            let anchored = anchor_bin_edges(
                &mut world.particles,
                n_soil,
                recipe.soil.length,
                recipe.soil.width,
            );
            facts.insert("soil_anchored_at_bin_edges".into(), json!(anchored));
        }
        // The feed: the pot wakes at rest relative to its cup.
        world.wake_where(|p, k| p.id[k] >= n_soil);
        if spec.soil_sleeps {
            world.put_to_sleep(|p, k| p.id[k] >= n_soil);
        }
        if spec.soil_sleeps_beyond > 0.0 {
            let near = near_pot_and_planter(
                &world,
                n_soil,
                coupling.wall_range(),
                spec.soil_sleeps_beyond,
            );
            world.put_to_sleep(|p, k| p.id[k] >= n_soil || near.contains(p.position[k]));
        }
        for k in 0..world.particles.len() {
            if world.particles.id[k] >= n_soil {
                world.particles.velocity[k] = tip.velocity_at(world.particles.position[k]);
            }
        }
        world.restart_energy_account();
        let started_at = world.time;

        facts.insert("pot_particles".into(), json!(pot_report.particles));
        facts.insert("soil_particles".into(), json!(n_soil));
        facts.insert("soil_bed".into(), json!(soil_report));
        facts.insert("pot".into(), json!(pot_report));
        relaxed.insert_facts(&mut facts);
        facts.insert(
            "planter_walls".into(),
            json!(coupling.mechanism.colliders().len()),
        );
        facts.insert("planter_root_xyz_m".into(), json!(config.root_xyz_m));
        facts.insert("soil_surface_z_m".into(), json!(surface));

        let steps = (duration / ts.dt).ceil() as u64;
        let output = &scenario.spec.output;
        let frame_every = if output.frame_interval > 0.0 {
            ((output.frame_interval / ts.dt).round() as u64).max(1)
        } else {
            0
        };
        let columns = [
            "tip_x_m",
            "tip_z_m",
            "rotor_deg",
            "jaw_deg",
            "draft_n",
            "vertical_force_n",
            "jaw_opening_load_nm",
            "drive_torque_nm",
            "pot_centre_z_m",
            "bonds_broken",
            "pot_bonds_broken",
            "pot_lift_by_planter_n",
            "pot_lift_by_soil_n",
            "soil_awake",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        self.on = Some(Running {
            coupling,
            n_soil,
            surface,
            hole_centre,
            soil_radius,
            dt: ts.dt,
            inside_allowance,
            tip_link,
            jaw_joint,
            rotor_joint,
            pot: BodyTracker::new(n_soil, pot_mass),
            balance: Balance::new(anchor, n_soil, pot_mass),
            pot_top,
            pot_bottom,
            peaks: Peaks::default(),
            phases: Phases::default(),
            force_curve: Vec::new(),
            torque_curve: Vec::new(),
            support_curve: Vec::new(),
            planter_frames: Vec::new(),
            pictures: Vec::new(),
            camera: side_view(recipe.soil.length, surface, hole_centre.y),
            section_y: hole_centre.y,
            frame_every,
            scene: PlantingSpace::new(
                recipe.soil.length,
                recipe.soil.width,
                surface,
                spec.stray_beyond,
            ),
            awake_soil_steps: 0.0,
            facts,
        });
        Ok(Stepping {
            world,
            time_step: ts,
            steps,
            time_origin: started_at,
            columns,
            sample_ends: false,
            steps_before: 0,
            setup_wall_seconds: relaxed.relax_seconds,
        })
    }

    fn before_step(&mut self, world: &mut World, at: Moment) -> Result<(), RunError> {
        let spec = &self.settings.transplant;
        let (beyond, beyond_pot, again_below) = (
            spec.stray_beyond,
            spec.soil_sleeps_beyond,
            spec.soil_sleeps_again_below,
        );
        let on = self.running()?;
        on.coupling.before_step(world, on.dt);
        if beyond_pot > 0.0 && at.step.is_multiple_of(WAKE_CHECK_EVERY) {
            let walls = on.coupling.wall_range();
            // Room for what the pot and the planter can cover before the next check.
            let travel =
                2.0 * fastest(world, on.n_soil, walls.clone()) * on.dt * WAKE_CHECK_EVERY as f64;
            let reach = beyond_pot + travel;
            world.wake_in(&near_pot_and_planter(
                world,
                on.n_soil,
                walls.clone(),
                reach,
            ));
            if again_below > 0.0 {
                let keep =
                    near_pot_and_planter(world, on.n_soil, walls, SLEEP_AGAIN_FARTHER * reach);
                let n_soil = on.n_soil;
                world.sleep_still_outside(&keep, again_below, |p, k| p.id[k] < n_soil);
            }
        }
        on.awake_soil_steps += awake_soil(world, on.n_soil) as f64;
        if beyond > 0.0 && at.step.is_multiple_of(STRAY_CHECK_EVERY) {
            let anchor = on.balance.anchor().to_vec();
            let bonds = &world.bonds;
            hold_strays(&mut world.particles, on.n_soil, &on.scene, || {
                bonds.bonded_components(&anchor)
            });
        }
        Ok(())
    }

    fn after_step(&mut self, world: &World, at: Moment) -> Result<Flow, RunError> {
        let spec = &self.settings.transplant;
        let out = self.out;
        let on = self.running()?;
        on.coupling.after_step(world);
        if spec.inside_check_every > 0 && at.step.is_multiple_of(spec.inside_check_every) {
            if let Some((id, wall, depth)) =
                crate::coupling::particle_inside_link(world, &on.coupling, on.inside_allowance)
            {
                return Err(RunError::Unstable(format!(
                    "{}: step {}: particle {id}'s centre is {:.2} mm inside the planter's '{wall}', deeper than the overlap the guards allow or a quarter of the wall's thickness: it is going through the wall (a smaller time step, [time] rayleigh_fraction, or a thicker part in the URDF keeps it out)",
                    self.scenario.origin, at.step, depth * 1e3
                )));
            }
        }
        on.pot.observe(world, at)?;
        let force = on.coupling.total_force();
        let peaks = &mut on.peaks;
        peaks.draft = peaks.draft.max(-force.x);
        peaks.vertical = peaks.vertical.max(force.z.abs());
        peaks.jaw_load = peaks
            .jaw_load
            .max(on.coupling.load_about_joint(on.jaw_joint).abs());
        peaks.drive_torque = peaks
            .drive_torque
            .max(on.coupling.load_about_joint(on.rotor_joint).abs());
        let tip = on
            .coupling
            .mechanism
            .link_motion(on.tip_link)
            .pose
            .translation;
        let ph = &mut on.phases;
        if tip.z < on.surface && ph.tip_in_soil.is_nan() {
            ph.tip_in_soil = at.time;
        }
        if tip.z < ph.lowest_tip_z {
            ph.lowest_tip_z = tip.z;
            ph.lowest_point = at.time;
        }
        let past_lowest = at.time > ph.lowest_point && tip.z > ph.lowest_tip_z + 1e-4;
        if past_lowest
            && tip.z > on.surface
            && ph.tip_out_of_soil.is_nan()
            && !ph.tip_in_soil.is_nan()
        {
            ph.tip_out_of_soil = at.time;
        }
        if ph.jaws_open.is_nan()
            && on.coupling.mechanism.joint_position(on.jaw_joint).abs() > 1f64.to_radians()
        {
            ph.jaws_open = at.time;
        }
        if ph.pot_in_hole.is_nan() && on.pot.centre().z < on.surface {
            ph.pot_in_hole = at.time;
        }
        let in_hole = !ph.pot_in_hole.is_nan();
        let (jaws_open, past) = (!ph.jaws_open.is_nan(), past_lowest);
        let next = match on.pictures.len() {
            0 => Some("a-start"),
            1 if jaws_open => Some("b-jaws-open"),
            2 if past => Some("c-lowest-point"),
            _ => None,
        };
        if let Some(label) = next {
            take_picture(world, on, out, label, at.time)?;
        }
        if on.frame_every > 0 && at.step.is_multiple_of(on.frame_every) {
            write_planter_frame(on, out, at.time)?;
        }
        let left = past_lowest && tip.z > on.surface + spec.leave_height;
        let resting = on.pot.velocity().length() < spec.rest_speed;
        Ok(if left && resting && in_hole {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }

    fn sample(&mut self, world: &World, at: Moment, row: &mut Vec<f64>) -> Result<(), String> {
        let on = self.running()?;
        let m = &on.coupling.mechanism;
        let tip = m.link_motion(on.tip_link).pose.translation;
        let force = on.coupling.total_force();
        let jaw = on.coupling.load_about_joint(on.jaw_joint);
        let drive = on.coupling.load_about_joint(on.rotor_joint);
        // What holds the pot up (or carries it): the planter's push and the soil's, apart.
        let ids = &world.particles.id;
        let in_pot = |k: usize| ids[k] >= on.n_soil;
        let lift_by_planter = world.wall_force_on(in_pot, on.coupling.wall_range()).z;
        let lift_by_soil = world.contact_force_on(in_pot).z;
        row.extend([
            tip.x,
            tip.z,
            m.joint_position(on.rotor_joint).to_degrees(),
            m.joint_position(on.jaw_joint).to_degrees(),
            -force.x,
            force.z,
            jaw,
            drive,
            on.pot.centre().z,
            world.bonds.broken_count() as f64,
            pot_bonds_broken(world, on.n_soil) as f64,
            lift_by_planter,
            lift_by_soil,
            awake_soil(world, on.n_soil) as f64,
        ]);
        on.force_curve.push((at.time, -force.x, force.z));
        on.torque_curve.push((at.time, jaw, drive));
        on.support_curve
            .push((at.time, lift_by_planter, lift_by_soil));
        Ok(())
    }

    fn finish(
        &mut self,
        world: &World,
        out: &Path,
        run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
        let spec = &self.settings.transplant;
        let name = &self.scenario.spec.name;
        let on = self.on.take().ok_or("the transplant was not set up")?;
        let weighing = on.balance.weigh(world);
        let held = world.bonded_components(on.balance.anchor());
        let index = world.particles.index_of_ids();
        let p = &world.particles;
        let is_held = |id: &u32| held.binary_search(id).is_ok();
        let centroid = |ids: &[u32]| {
            let (mut sum, mut n) = (Vec3::ZERO, 0.0);
            for id in ids.iter().filter(|id| is_held(id)) {
                if let Some(k) = index.get(*id as usize).copied().flatten() {
                    sum += p.position[k as usize];
                    n += 1.0;
                }
            }
            (n > 0.0).then(|| sum / n)
        };
        let tilt_deg = match (centroid(&on.pot_top), centroid(&on.pot_bottom)) {
            (Some(top), Some(bottom)) => {
                let axis = (top - bottom).normalize();
                axis.z.clamp(-1.0, 1.0).acos().to_degrees()
            }
            _ => f64::NAN,
        };
        let pot_top = held
            .iter()
            .filter(|&&id| id >= on.n_soil)
            .filter_map(|&id| index.get(id as usize).copied().flatten())
            .map(|k| p.position[k as usize].z + p.radius[k as usize])
            .fold(f64::NEG_INFINITY, f64::max);
        let (hole_length, hole_width) =
            hole_size(world, on.n_soil, on.surface, on.hole_centre, on.soil_radius);
        line_plot(
            &out.join("planter_forces.svg"),
            &format!("{name}: soil forces on the planter"),
            "time (s)",
            "force (N)",
            &[
                Curve {
                    label: "draft (−x)",
                    points: on.force_curve.iter().map(|r| (r.0, r.1)).collect(),
                },
                Curve {
                    label: "vertical (+z)",
                    points: on.force_curve.iter().map(|r| (r.0, r.2)).collect(),
                },
            ],
            false,
        )?;
        line_plot(
            &out.join("planter_torques.svg"),
            &format!("{name}: jaw opening load and drive torque"),
            "time (s)",
            "moment (N·m)",
            &[
                Curve {
                    label: "jaw opening load",
                    points: on.torque_curve.iter().map(|r| (r.0, r.1)).collect(),
                },
                Curve {
                    label: "drive torque about the rotor",
                    points: on.torque_curve.iter().map(|r| (r.0, r.2)).collect(),
                },
            ],
            false,
        )?;
        let weight = on.pot.mass() * world.config.gravity.length();
        let span = |curve: &[(f64, f64, f64)]| {
            curve
                .first()
                .zip(curve.last())
                .map_or(vec![], |(a, b)| vec![(a.0, weight), (b.0, weight)])
        };
        line_plot(
            &out.join("pot_support.svg"),
            &format!("{name}: what holds the pot up"),
            "time (s)",
            "vertical force on the pot (N)",
            &[
                Curve {
                    label: "by the planter",
                    points: on.support_curve.iter().map(|r| (r.0, r.1)).collect(),
                },
                Curve {
                    label: "by the soil",
                    points: on.support_curve.iter().map(|r| (r.0, r.2)).collect(),
                },
                Curve {
                    label: "the pot's weight",
                    points: span(&on.support_curve),
                },
            ],
            false,
        )?;
        let mut on = on;
        take_picture(world, &mut on, out, "d-end", world.time)?;
        let montage: Vec<Image> = on
            .pictures
            .iter()
            .map(|(_, file)| Image::read_png(&out.join(file)))
            .collect::<Result<_, _>>()?;
        Image::row(&montage, 8, BACKGROUND).write_png(&out.join("phases.png"))?;
        let ph = on.phases;
        let mut obs = serde_json::Map::new();
        obs.insert(
            "planter_enters_hole".into(),
            json!(spec.planter_enters_hole),
        );
        obs.insert("planting_depth_m".into(), json!(spec.depth));
        obs.insert("matrix_loss_pct".into(), json!(weighing.loss_pct));
        obs.insert("pot_tilt_deg".into(), json!(tilt_deg));
        obs.insert(
            "pot_top_depth_mm".into(),
            json!((on.surface - pot_top) * 1e3),
        );
        obs.insert("hole_length_mm".into(), json!(hole_length * 1e3));
        obs.insert("hole_width_mm".into(), json!(hole_width * 1e3));
        obs.insert("peak_jaw_opening_load_nm".into(), json!(on.peaks.jaw_load));
        obs.insert("peak_draft_n".into(), json!(on.peaks.draft));
        obs.insert("peak_vertical_force_n".into(), json!(on.peaks.vertical));
        obs.insert("peak_drive_torque_nm".into(), json!(on.peaks.drive_torque));
        obs.insert(
            "phase_times_s".into(),
            json!({
                "feed": 0.0,
                "tip_in_soil": ph.tip_in_soil,
                "jaws_open": ph.jaws_open,
                "lowest_point": ph.lowest_point,
                "pot_in_hole": ph.pot_in_hole,
                "tip_out_of_soil": ph.tip_out_of_soil,
            }),
        );
        obs.insert(
            "lowest_tip_depth_mm".into(),
            json!((on.surface - ph.lowest_tip_z) * 1e3),
        );
        obs.insert("bonds_broken".into(), json!(world.bonds.broken_count()));
        obs.insert(
            "pot_bonds_broken".into(),
            json!(pot_bonds_broken(world, on.n_soil)),
        );
        let flung = (0..p.len())
            .filter(|&k| p.id[k] >= on.n_soil && p.inv_mass[k] == 0.0)
            .count();
        obs.insert("pot_spheres_flung_off".into(), json!(flung));
        // Soil held still outside the scene (the bin's anchored edges are inside it).
        let soil_flung = (0..p.len())
            .filter(|&k| {
                p.id[k] < on.n_soil && p.inv_mass[k] == 0.0 && !on.scene.holds(p.position[k])
            })
            .count();
        obs.insert("soil_spheres_flung_off".into(), json!(soil_flung));
        obs.insert(
            "soil_awake_at_end".into(),
            json!(awake_soil(world, on.n_soil)),
        );
        // The sum runs over every step since the start (a checkpoint keeps it).
        if run.last_step > 0 {
            obs.insert(
                "soil_awake_mean".into(),
                json!(on.awake_soil_steps / run.last_step as f64),
            );
        }
        obs.insert("pot_mass_kg".into(), json!(on.pot.mass()));
        obs.extend(on.facts);
        Ok(obs)
    }

    fn save(&self, out: &mut Encoder) {
        if let Some(on) = &self.on {
            on.coupling.save(out);
            on.peaks.save(out);
            on.phases.save(out);
            on.force_curve.save(out);
            on.torque_curve.save(out);
            on.support_curve.save(out);
            on.planter_frames.save(out);
            on.pictures.save(out);
            on.awake_soil_steps.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        let on = self.running()?;
        on.coupling.restore(input)?;
        on.peaks = Persist::load(input)?;
        on.phases = Persist::load(input)?;
        on.force_curve = Persist::load(input)?;
        on.torque_curve = Persist::load(input)?;
        on.support_curve = Persist::load(input)?;
        on.planter_frames = Persist::load(input)?;
        on.pictures = Persist::load(input)?;
        on.awake_soil_steps = Persist::load(input)?;
        Ok(())
    }
}

const BACKGROUND: [u8; 3] = [255, 255, 255];
const SOIL_COLOUR: [u8; 3] = [150, 112, 74];
const POT_COLOUR: [u8; 3] = [64, 150, 62];
const LOST_COLOUR: [u8; 3] = [235, 150, 30];
const PLANTER_COLOUR: [u8; 3] = [168, 174, 186];

/// The pictures' camera: looking along +y at the bin (`length` long, its surface at
/// `surface`) through the plane y = `section_y`, from the floor to 0.2 m above the surface.
fn side_view(length: f64, surface: f64, section_y: f64) -> Camera {
    let top = surface + 0.2;
    let (aspect, margin) = (0.8, 1.1);
    Camera {
        centre: [0.5 * length, section_y, 0.5 * top],
        direction: [0.0, 1.0, 0.0],
        up: [0.0, 0.0, 1.0],
        width_m: margin * length.max(aspect * top),
    }
}

/// Renders the run as it is now, cut through the hole: a slab of the bin behind the cut,
/// the planter's near walls removed, the pot whole (green where it still holds to its root
/// ball, orange where it came loose), into `pictures/phase-<label>.png`.
fn take_picture(
    world: &World,
    on: &mut Running,
    out: &Path,
    label: &str,
    time: f64,
) -> Result<(), String> {
    let p = &world.particles;
    let held = world.bonded_components(on.balance.anchor());
    let mut scene = Scene::default();
    for k in 0..p.len() {
        let (id, c) = (p.id[k], p.position[k]);
        let colour = if id < on.n_soil {
            // A slab of the bin two spheres thick behind the cut: the hole shows as a gap
            // in it, not hidden by the bin behind.
            if c.y < on.section_y || c.y > on.section_y + 4.0 * on.soil_radius {
                continue;
            }
            SOIL_COLOUR
        } else if held.binary_search(&id).is_ok() {
            POT_COLOUR
        } else {
            LOST_COLOUR
        };
        scene.spheres.push(Sphere {
            centre: c.to_array(),
            radius: p.radius[k],
            colour,
        });
    }
    let (points, triangles, _) = on.coupling.surfaces();
    scene.triangles = triangles
        .iter()
        .map(|t| Triangle {
            vertices: t.map(|i| points[i as usize].to_array()),
            colour: PLANTER_COLOUR,
        })
        .collect();
    // The cut lies in front of the pot's near face (half of its 40 mm top) so that the pot
    // stays whole while the cup's near wall goes.
    let section = Section {
        point: [0.0, on.section_y - 0.025, 0.0],
        normal: [0.0, 1.0, 0.0],
    };
    let image = Image::render_section(&scene, &on.camera, Some(&section), 640, 800, BACKGROUND);
    let name = format!("pictures/phase-{label}.png");
    std::fs::create_dir_all(out.join("pictures")).map_err(|e| format!("{}: {e}", out.display()))?;
    image.write_png(&out.join(&name))?;
    on.pictures.push((time, name));
    Ok(())
}

/// Writes the planter as it is now into `frames/planter_NNNNNN.vtu`, listed in `planter.pvd`.
fn write_planter_frame(on: &mut Running, out: &Path, time: f64) -> Result<(), String> {
    let name = format!("frames/planter_{:06}.vtu", on.planter_frames.len());
    std::fs::create_dir_all(out.join("frames")).map_err(|e| format!("{}: {e}", out.display()))?;
    on.coupling.write_vtu(&out.join(&name))?;
    on.planter_frames.push((time, name));
    write_pvd(&out.join("planter.pvd"), &on.planter_frames)
}

/// How far from the scheduled hole centre the hole's deepest column is looked for, m: about
/// half the cup (the pot may have pushed the soil about, a lump may have fallen in at the
/// centre).
const HOLE_SEARCH: f64 = 0.03;

/// The hole's length (along x) and width (along y) at the end: the runs of soil columns
/// (squares of one sphere diameter) along x and y through the deepest column within
/// [`HOLE_SEARCH`] of `centre` whose top lies more than one sphere diameter below the
/// surface; none (0, 0) when no column there is that deep.
fn hole_size(world: &World, n_soil: u32, surface: f64, centre: Vec3, radius: f64) -> (f64, f64) {
    let cell = 2.0 * radius;
    let p = &world.particles;
    let top_of = |x: f64, y: f64| {
        (0..p.len())
            .filter(|&k| p.id[k] < n_soil)
            .filter(|&k| {
                (p.position[k].x - x).abs() < 0.5 * cell && (p.position[k].y - y).abs() < 0.5 * cell
            })
            .map(|k| p.position[k].z + p.radius[k])
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let deep = |x: f64, y: f64| top_of(x, y) < surface - cell;
    // The deepest column near the centre; of equally deep ones the nearest to the centre
    // (then the first in grid order).
    let reach = (HOLE_SEARCH / cell).round() as i64;
    let mut deepest = (f64::INFINITY, i64::MAX, centre);
    for i in -reach..=reach {
        for j in -reach..=reach {
            let q = centre + Vec3::new(i as f64 * cell, j as f64 * cell, 0.0);
            let (top, off) = (top_of(q.x, q.y), i * i + j * j);
            if top < deepest.0 || (top == deepest.0 && off < deepest.1) {
                deepest = (top, off, q);
            }
        }
    }
    let start = deepest.2;
    if !deep(start.x, start.y) {
        return (0.0, 0.0);
    }
    let extent = |along: Vec3| {
        let mut length = 0.0;
        for sign in [-1.0, 1.0] {
            let mut k = 1.0;
            while k < 200.0 {
                let q = start + along * (sign * k * cell);
                if !deep(q.x, q.y) {
                    break;
                }
                k += 1.0;
            }
            length += (k - 0.5) * cell;
        }
        length
    };
    (extent(Vec3::X), extent(Vec3::Y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soil_at_the_bins_floor_and_sides_is_anchored_and_the_rest_and_the_pot_are_free() {
        let (r, length, width) = (0.003, 0.1, 0.08);
        let mut p = Particles::new();
        let soil = [
            Vec3::new(0.05, 0.04, 0.004), // on the floor
            Vec3::new(0.004, 0.04, 0.05), // at x = 0
            Vec3::new(0.097, 0.04, 0.05), // at x = length
            Vec3::new(0.05, 0.075, 0.05), // at y = width
            Vec3::new(0.05, 0.04, 0.05),  // inside
        ];
        for c in soil {
            p.push(c, r, 0, 1500.0);
        }
        // A pot sphere on the floor is not soil.
        p.push(Vec3::new(0.05, 0.04, 0.002), 0.0013, 1, 700.0);
        assert_eq!(anchor_bin_edges(&mut p, 5, length, width), 4);
        let fixed: Vec<bool> = (0..p.len()).map(|k| p.inv_mass[k] == 0.0).collect();
        assert_eq!(fixed, [true, true, true, true, false, false]);
    }

    #[test]
    fn the_hole_is_measured_through_its_deepest_column_near_the_centre() {
        // A bed of 6 mm columns, its top at 60 mm, with a hole 5 columns long (x) and 3 wide
        // (y) that begins one column past the scheduled centre: the soil at the centre
        // stands to the surface (a lump fallen in, or the hole off the schedule).
        let (r, cell, surface) = (0.003, 0.006, 0.06);
        let centre = Vec3::new(0.06, 0.06, surface);
        let bed = |with_hole: bool| {
            let hole = |i: i64, j: i64| (1..=5).contains(&i) && (-1..=1).contains(&j);
            let mut p = Particles::new();
            for i in -8..=8i64 {
                for j in -8..=8i64 {
                    let top = if with_hole && hole(i, j) {
                        0.02
                    } else {
                        surface
                    };
                    let x = centre.x + i as f64 * cell;
                    let y = centre.y + j as f64 * cell;
                    p.push(Vec3::new(x, y, top - r), r, 0, 1500.0);
                }
            }
            p
        };
        let world = |p: Particles| {
            let mut table = crate::dem::material::MaterialTable::new();
            table
                .add_material(crate::dem::material::Material::from_shear(
                    "soil", 1500.0, 1e6, 0.4,
                ))
                .unwrap();
            World::new(p, table, vec![], crate::dem::world::WorldConfig::default()).unwrap()
        };
        let open = world(bed(true));
        let n = open.particles.len() as u32;
        let (length, width) = hole_size(&open, n, surface, centre, r);
        assert!((length - 5.0 * cell).abs() < 1e-9, "length {length}");
        assert!((width - 3.0 * cell).abs() < 1e-9, "width {width}");
        // No column deep enough near the centre: no hole.
        let flat = world(bed(false));
        assert_eq!(hole_size(&flat, n, surface, centre, r), (0.0, 0.0));
    }

    #[test]
    fn a_pot_piece_flung_out_of_the_scene_and_broken_off_is_held_still() {
        // A 0.1 × 0.08 m bin, its surface at 0.05 m, a 0.3 m margin.
        let scene = PlantingSpace::new(0.1, 0.08, 0.05, 0.3);
        let mut p = Particles::new();
        p.push(Vec3::new(-0.5, 0.04, 0.05), 0.003, 0, 1500.0); // soil, flung out along x
        for (c, v) in [
            (Vec3::new(0.05, 0.04, 0.30), 1.0),  // in the cup above the bin
            (Vec3::new(0.45, 0.04, 0.05), 6.0),  // flung off along x, broken off
            (Vec3::new(0.05, -0.35, 0.05), 6.0), // flung off along y, still bonded
            (Vec3::new(0.05, 0.04, 1.40), 6.0),  // flung high, broken off
        ] {
            let id = p.push(c, 0.0013, 1, 700.0);
            p.velocity[id as usize] = Vec3::new(v, 0.0, 0.0);
        }
        let mut asked = 0;
        let newly = hold_strays(&mut p, 1, &scene, || {
            asked += 1;
            vec![1, 3]
        });
        assert_eq!((newly, asked), (3, 1));
        let fixed: Vec<bool> = (0..p.len()).map(|k| p.inv_mass[k] == 0.0).collect();
        assert_eq!(fixed, [true, false, true, false, true]);
        assert_eq!(p.velocity[2], Vec3::ZERO);
        // Held ones are not counted again; with none outside the bonds are not looked at.
        let again = hold_strays(&mut p, 1, &scene, || vec![1, 3]);
        assert_eq!(again, 0);
        let mut inside = Particles::new();
        inside.push(Vec3::new(0.05, 0.04, 0.05), 0.0013, 1, 700.0);
        let none = hold_strays(&mut inside, 0, &scene, || panic!("no bonds needed"));
        assert_eq!(none, 0);
        // Only soil outside: held without looking at the pot's bonds.
        let mut soil = Particles::new();
        soil.push(Vec3::new(0.05, 0.04, 1.40), 0.003, 0, 1500.0);
        let one = hold_strays(&mut soil, 1, &scene, || panic!("no bonds needed"));
        assert_eq!(one, 1);
    }
}
