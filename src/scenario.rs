//! Scenario files: an experiment as TOML. A scenario names its kind, a model (a file, or an
//! inline `[model]` table), the particles and walls to build, the time step rule and the
//! outputs. Unknown keys are errors, and every error names the file, the key and what was
//! expected.
//!
//! ```toml
//! name = "settle-soil-bed"
//! kind = "settle"
//! model = "../models/soil-sandy-loam.toml"
//!
//! [time]
//! duration = 0.5            # s of simulated time
//! rayleigh_fraction = 0.2   # or: dt = 7.6e-5
//!
//! [[particles]]
//! material = "soil"
//! radius = 0.003
//! region_min = [0.0, 0.0, 0.0]
//! region_max = [0.1, 0.1, 0.1]
//! spacing = 0.007
//! jitter = 0.0004
//!
//! [[wall]]
//! type = "box_container"
//! name = "bin"
//! material = "soil"
//! min = [0.0, 0.0, 0.0]
//! max = [0.1, 0.1, 0.3]
//! ```

use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::timestep::{self, MAX_RAYLEIGH_FRACTION, MIN_STEPS_PER_CONTACT};
use crate::dem::walls::Wall;
use crate::dem::world::{World, WorldConfig};
use crate::dem::{vec3, Vec3};
use crate::model::ModelSpec;
pub use crate::rng::SplitMix64;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Cylinder, TriMesh, TriMeshFlags};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod guards;
pub use guards::GuardSpec;

/// Most spheres a lattice block may place (ten million take about 2 GB; far more would fill
/// memory before a step runs, as a mistyped spacing can ask).
const MAX_LATTICE_PARTICLES: f64 = 1e7;

/// The scenario built into the binary: `dibble run` with no file runs it (the study's 350 mm
/// free drop; its soil bed and pot are cached in `scenarios/cache/` under the working
/// directory).
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/drop-350mm.toml");
/// The model the default scenario names.
pub const DEFAULT_MODEL: &str = include_str!("../models/pot-72cell.toml");

/// Where the model comes from.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(untagged)]
pub enum ModelRef {
    /// Path to a model file, relative to the scenario file.
    File(String),
    /// The model written inline.
    Inline(toml::Table),
}

/// Time-step and duration settings.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Simulated time, s.
    pub duration: f64,
    /// Time step as a fraction of the Rayleigh time (default 0.2).
    pub rayleigh_fraction: Option<f64>,
    /// Explicit time step, s (instead of `rayleigh_fraction`).
    pub dt: Option<f64>,
    /// Allows a step above 40 % of the Rayleigh time.
    #[serde(default)]
    pub allow_large_dt: bool,
    /// Fastest impact speed expected, m/s, for the contact-time check (default: free fall
    /// over the height of the particle cloud plus the fastest initial speed).
    pub max_impact_speed: Option<f64>,
}

/// Solver settings.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Verlet skin, m (default 0.2 × the largest diameter).
    pub skin: Option<f64>,
    /// Gravity vector, m/s² (default [0, 0, −9.81]).
    pub gravity: Option<[f64; 3]>,
    /// Reorder particles along a space-filling curve every this many list builds (0: never).
    pub reorder_every: Option<u32>,
    /// Speed of a neighbour that wakes a sleeping particle, m/s (default 0.05; `inf`: moving
    /// neighbours never wake sleepers, which spares the pass over every pair and bond).
    pub wake_speed: Option<f64>,
}

impl SolverSpec {
    /// The world settings these solver settings give, with time step `dt`.
    pub fn world_config(&self, dt: f64) -> WorldConfig {
        let defaults = WorldConfig::default();
        WorldConfig {
            dt,
            gravity: self.gravity.map(vec3).unwrap_or(defaults.gravity),
            skin: self.skin.unwrap_or(0.0),
            reorder_every: self.reorder_every.unwrap_or(defaults.reorder_every),
            wake_speed: self.wake_speed.unwrap_or(defaults.wake_speed),
            ..defaults
        }
    }
}

/// How a block of particles is placed.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Arrangement {
    /// A simple-cubic lattice with seeded uniform jitter.
    #[default]
    JitteredLattice,
    /// Centres read from a file: `x y z r` per line.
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
    /// Initial velocity, m/s.
    pub velocity: Option<[f64; 3]>,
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

/// A wall.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum WallSpec {
    /// Infinite plane through `point`, particles on the side of `normal`.
    Plane {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// A point of the plane.
        point: [f64; 3],
        /// Normal towards the particles.
        normal: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
    },
    /// Six inward planes bounding an axis-aligned box (named name.xmin … name.zmax).
    BoxContainer {
        /// Name prefix.
        name: String,
        /// Material name.
        material: String,
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
    /// A solid cuboid.
    Cuboid {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Centre.
        center: [f64; 3],
        /// Half extents along the local axes.
        half_extents: [f64; 3],
        /// Orientation as a rotation vector (axis × angle in radians).
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity of the centre, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity about the centre, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// A solid cylinder; its axis is the local y axis.
    Cylinder {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Centre.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Half of the height, m.
        half_height: f64,
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// The convex hull of a set of points.
    ConvexMesh {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Points, in the wall frame.
        points: Vec<[f64; 3]>,
        /// Frame origin.
        #[serde(default)]
        center: [f64; 3],
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// A triangle mesh.
    TriangleMesh {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Vertices, in the wall frame.
        vertices: Vec<[f64; 3]>,
        /// Triangles as vertex indices (counter-clockwise seen from outside).
        triangles: Vec<[u32; 3]>,
        /// A closed, outward-oriented mesh: spheres whose centre got inside are pushed out.
        #[serde(default)]
        solid: bool,
        /// Frame origin.
        #[serde(default)]
        center: [f64; 3],
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
}

/// Output settings.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Simulated seconds between ParaView frames (0: none).
    #[serde(default = "default_frame_interval")]
    pub frame_interval: f64,
    /// Simulated seconds between rows of the time series.
    #[serde(default = "default_series_interval")]
    pub series_interval: f64,
}

fn default_frame_interval() -> f64 {
    0.05
}
fn default_series_interval() -> f64 {
    0.002
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            frame_interval: default_frame_interval(),
            series_interval: default_series_interval(),
        }
    }
}

/// The experiment a scenario runs.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Build the particles, let them fall and come to rest.
    Settle,
    /// Drop a bonded pot onto a bonded soil bed (the study's free-drop test).
    Drop,
    /// Drop the pot and stop at the apex of its first rebound (the restitution test).
    Bounce,
    /// Set the pot down on the bed and tilt the bed until the pot slides (the friction test).
    Incline,
    /// Drops from several heights, compared with measured impact forces (the study's Table 4).
    DropSeries,
}

impl Kind {
    /// The name as written in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Settle => "settle",
            Kind::Drop => "drop",
            Kind::Bounce => "bounce",
            Kind::Incline => "incline",
            Kind::DropSeries => "drop_series",
        }
    }

    /// Whether the kind sets a bonded pot on a bonded bed (and needs a `[drop]` table).
    pub fn is_pot_on_soil(self) -> bool {
        matches!(
            self,
            Kind::Drop | Kind::Bounce | Kind::Incline | Kind::DropSeries
        )
    }
}

/// A scenario file as written.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Name in reports.
    pub name: String,
    /// Experiment kind.
    pub kind: Kind,
    /// Seed of every random choice (jitter, radii).
    #[serde(default)]
    pub seed: u64,
    /// The model.
    pub model: ModelRef,
    /// Time settings.
    pub time: TimeSpec,
    /// Solver settings.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Particle blocks.
    #[serde(default)]
    pub particles: Vec<ParticleBlock>,
    /// Walls.
    #[serde(default, rename = "wall")]
    pub walls: Vec<WallSpec>,
    /// Outputs.
    #[serde(default)]
    pub output: OutputSpec,
    /// The pot, the bed and the release height (kinds "drop", "bounce", "incline").
    pub drop: Option<crate::experiments::drop::DropSpec>,
    /// The tilt of the bed (kind = "incline").
    pub incline: Option<crate::experiments::incline::InclineSpec>,
    /// The heights and measurements of a drop series (kind = "drop_series").
    pub series: Option<crate::experiments::drop_series::SeriesSpec>,
    /// Guards against a run going wrong.
    #[serde(default)]
    pub guards: GuardSpec,
}

/// A loaded, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file it came from (for messages and relative paths).
    pub origin: String,
    /// Its directory.
    pub base_dir: PathBuf,
    /// The scenario as written.
    pub spec: ScenarioSpec,
    /// The model as read.
    pub model: ModelSpec,
    /// Where the model came from.
    pub model_origin: String,
}

/// Facts about the chosen time step, reported in summaries.
#[derive(Clone, Debug, Serialize)]
pub struct TimeStepReport {
    /// The step, s.
    pub dt: f64,
    /// Rayleigh time of the smallest, stiffest particle, s.
    pub rayleigh_time: f64,
    /// dt / Rayleigh time.
    pub rayleigh_fraction: f64,
    /// Impact speed used for the contact-time check, m/s.
    pub impact_speed: f64,
    /// Hertz contact time at that speed for the smallest particle pair, s.
    pub contact_time: f64,
    /// Steps per contact.
    pub steps_per_contact: f64,
    /// Warnings (under-resolved contacts).
    pub warnings: Vec<String>,
}

impl Scenario {
    /// Reads and validates a scenario file and the model it names.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read scenario file: {e}", path.display()))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str(&text, &path.display().to_string(), &base, None)
    }

    /// The scenario and its model as resolved (defaults filled in), as JSON: what a
    /// checkpoint records so that a resumed run can be refused when either changed.
    pub fn resolved_json(&self) -> String {
        serde_json::json!({ "scenario": &self.spec, "model": &self.model }).to_string()
    }

    /// The built-in default scenario.
    pub fn builtin_default() -> Self {
        Self::from_str(
            DEFAULT_SCENARIO,
            "<built-in scenarios/drop-350mm.toml>",
            Path::new("scenarios"),
            Some(DEFAULT_MODEL),
        )
        .expect("the built-in scenario is valid")
    }

    /// Parses scenario text; `origin` names it in messages, `base_dir` resolves relative
    /// paths, `model_text` (if given) replaces reading the model file.
    pub fn from_str(
        text: &str,
        origin: &str,
        base_dir: &Path,
        model_text: Option<&str>,
    ) -> Result<Self, String> {
        let spec: ScenarioSpec = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let (model, model_origin) = match (&spec.model, model_text) {
            (ModelRef::File(f), Some(t)) => (
                toml::from_str(t).map_err(|e| format!("{f}: {e}"))?,
                format!("<built-in {f}>"),
            ),
            (ModelRef::File(f), None) => {
                let p = base_dir.join(f);
                (ModelSpec::load(&p)?, p.display().to_string())
            }
            (ModelRef::Inline(t), _) => (
                t.clone()
                    .try_into()
                    .map_err(|e| format!("{origin}: [model]: {e}"))?,
                format!("{origin} [model]"),
            ),
        };
        let s = Self {
            origin: origin.to_string(),
            base_dir: base_dir.to_path_buf(),
            spec,
            model,
            model_origin,
        };
        s.validate()?;
        Ok(s)
    }

    fn err(&self, key: &str, msg: impl std::fmt::Display) -> String {
        format!("{}: key '{}': {}", self.origin, key, msg)
    }

    fn validate(&self) -> Result<(), String> {
        let t = &self.spec.time;
        if !(t.duration > 0.0 && t.duration.is_finite()) {
            return Err(self.err(
                "time.duration",
                format!("found {}, expected a value > 0 (s)", t.duration),
            ));
        }
        match (t.dt, t.rayleigh_fraction) {
            (Some(_), Some(_)) => {
                return Err(self.err(
                    "time.dt",
                    "give either 'dt' or 'rayleigh_fraction', not both",
                ))
            }
            (Some(dt), None) if !(dt > 0.0 && dt.is_finite()) => {
                return Err(self.err("time.dt", format!("found {dt}, expected a value > 0 (s)")))
            }
            (None, Some(f)) if !(f > 0.0 && f.is_finite()) => {
                return Err(self.err(
                    "time.rayleigh_fraction",
                    format!("found {f}, expected a value > 0"),
                ))
            }
            _ => {}
        }
        if let Some(skin) = self.spec.solver.skin {
            if !(skin > 0.0 && skin.is_finite()) {
                return Err(self.err("solver.skin", format!("found {skin}, expected > 0 (m)")));
            }
        }
        if let Some(v) = self.spec.solver.wake_speed {
            if v.is_nan() || v < 0.0 {
                return Err(self.err(
                    "solver.wake_speed",
                    format!("found {v}, expected ≥ 0 (m/s), or inf for never"),
                ));
            }
        }
        let o = &self.spec.output;
        if !(o.frame_interval >= 0.0 && o.frame_interval.is_finite()) {
            return Err(self.err(
                "output.frame_interval",
                format!("found {}, expected ≥ 0 (s)", o.frame_interval),
            ));
        }
        if !(o.series_interval > 0.0 && o.series_interval.is_finite()) {
            return Err(self.err(
                "output.series_interval",
                format!("found {}, expected > 0 (s)", o.series_interval),
            ));
        }
        self.spec.guards.validate(&self.origin)?;
        let table = self.model.build(&self.model_origin)?;
        self.model.bond_params(&table, &self.model_origin)?;
        let kind = self.spec.kind;
        match (kind.is_pot_on_soil(), &self.spec.drop) {
            (true, Some(d)) => d.validate(&self.origin)?,
            (true, None) => {
                return Err(self.err(
                    "drop",
                    format!("missing; kind = \"{}\" needs a [drop] table", kind.name()),
                ))
            }
            (false, Some(_)) => {
                return Err(self.err(
                    "drop",
                    "a [drop] table belongs to kinds \"drop\", \"bounce\" and \"incline\" only",
                ))
            }
            _ => {}
        }
        match (kind, &self.spec.series) {
            (Kind::DropSeries, Some(x)) => x.validate(&self.origin)?,
            (Kind::DropSeries, None) => {
                return Err(self.err(
                    "series",
                    "missing; kind = \"drop_series\" needs a [series] table with 'heights'",
                ))
            }
            (_, Some(_)) => {
                return Err(self.err(
                    "series",
                    "a [series] table belongs to kind = \"drop_series\" only",
                ))
            }
            _ => {}
        }
        match (kind, &self.spec.incline) {
            (Kind::Incline, Some(i)) => i.validate(&self.origin)?,
            (Kind::Incline, None) => {}
            (_, Some(_)) => {
                return Err(self.err(
                    "incline",
                    "an [incline] table belongs to kind = \"incline\" only",
                ))
            }
            _ => {}
        }
        for (k, b) in self.spec.particles.iter().enumerate() {
            let key = |f: &str| format!("particles[{k}].{f}");
            if table.index_of(&b.material).is_none() {
                return Err(self.err(&key("material"), unknown_material(&b.material, &table)));
            }
            match b.arrangement {
                Arrangement::JitteredLattice => {
                    let r = b.radius.ok_or_else(|| {
                        self.err(&key("radius"), "missing; expected a radius > 0 (m)")
                    })?;
                    if !(r > 0.0 && r.is_finite()) {
                        return Err(
                            self.err(&key("radius"), format!("found {r}, expected > 0 (m)"))
                        );
                    }
                    let (Some(lo), Some(hi)) = (b.region_min, b.region_max) else {
                        return Err(self.err(
                            &key("region_min"),
                            "a lattice needs 'region_min' and 'region_max' ([x, y, z] in m)",
                        ));
                    };
                    if !increasing(lo, hi) {
                        return Err(self.err(
                            &key("region_max"),
                            format!("found {hi:?}, expected each coordinate > region_min {lo:?}"),
                        ));
                    }
                    if let Some(s) = b.spacing {
                        if !(s > 0.0 && s.is_finite()) {
                            return Err(
                                self.err(&key("spacing"), format!("found {s}, expected > 0 (m)"))
                            );
                        }
                    }
                    // A lattice far finer than its region would fill memory before anything
                    // runs: refuse it here, naming the sites it would hold.
                    let (a, [nx, ny, nz]) = b.lattice().expect("radius and region checked");
                    let sites = nx * ny * nz;
                    let placed = sites.min(b.count.map_or(f64::INFINITY, |c| c as f64));
                    if placed > MAX_LATTICE_PARTICLES {
                        return Err(self.err(
                            &key("spacing"),
                            format!(
                                "the lattice of spacing {a} m in its region would hold {sites:.3e} spheres; expected at most {MAX_LATTICE_PARTICLES:.0e} (a larger spacing or radius, or a count)"
                            ),
                        ));
                    }
                }
                Arrangement::File => {
                    if b.file.is_none() {
                        return Err(self.err(
                            &key("file"),
                            "missing; arrangement = \"file\" needs a coordinate file",
                        ));
                    }
                }
            }
            if !(0.0..1.0).contains(&b.radius_spread) {
                return Err(self.err(
                    &key("radius_spread"),
                    format!("found {}, expected a value in [0, 1)", b.radius_spread),
                ));
            }
            if !(b.jitter >= 0.0 && b.jitter.is_finite()) {
                return Err(self.err(
                    &key("jitter"),
                    format!("found {}, expected ≥ 0 (m)", b.jitter),
                ));
            }
        }
        for (k, w) in self.spec.walls.iter().enumerate() {
            let material =
                match w {
                    WallSpec::Plane {
                        material, normal, ..
                    } => {
                        if vec3(*normal).length() == 0.0 {
                            return Err(self
                                .err(&format!("wall[{k}].normal"), "expected a non-zero vector"));
                        }
                        material
                    }
                    WallSpec::BoxContainer {
                        material, min, max, ..
                    } => {
                        if !increasing(*min, *max) {
                            return Err(self.err(
                                &format!("wall[{k}].max"),
                                format!("found {max:?}, expected each coordinate > min {min:?}"),
                            ));
                        }
                        material
                    }
                    WallSpec::Cuboid {
                        material,
                        half_extents,
                        ..
                    } => {
                        if !half_extents.iter().all(|h| h.is_finite() && *h > 0.0) {
                            return Err(self.err(
                                &format!("wall[{k}].half_extents"),
                                format!("found {half_extents:?}, expected each > 0 (m)"),
                            ));
                        }
                        material
                    }
                    WallSpec::Cylinder {
                        material,
                        radius,
                        half_height,
                        ..
                    } => {
                        if !(*radius > 0.0 && *half_height > 0.0) {
                            return Err(self.err(
                                &format!("wall[{k}].radius"),
                                "expected radius > 0 and half_height > 0 (m)",
                            ));
                        }
                        material
                    }
                    WallSpec::ConvexMesh { material, .. }
                    | WallSpec::TriangleMesh { material, .. } => material,
                };
            if table.index_of(material).is_none() {
                return Err(self.err(
                    &format!("wall[{k}].material"),
                    unknown_material(material, &table),
                ));
            }
        }
        Ok(())
    }

    /// Builds the material table, particles and walls.
    pub fn build_parts(&self) -> Result<(MaterialTable, Particles, Vec<Wall>), String> {
        let table = self.model.build(&self.model_origin)?;
        let mut particles = Particles::new();
        let mut rng = SplitMix64::new(self.spec.seed ^ 0x6469_6262_6c65);
        for (k, b) in self.spec.particles.iter().enumerate() {
            let m = table.index_of(&b.material).expect("validated");
            let density = table.material(m).density;
            let v0 = b.velocity.map(vec3).unwrap_or(Vec3::ZERO);
            let start = particles.len();
            match b.arrangement {
                Arrangement::JitteredLattice => {
                    let r = b.radius.expect("validated");
                    let lo = vec3(b.region_min.expect("validated"));
                    let (a, sites) = b.lattice().expect("validated");
                    // Validation bounds the sites, so they fit.
                    let [nx, ny, nz] = sites.map(|n| n as usize);
                    let limit = b.count.unwrap_or(usize::MAX);
                    'fill: for kz in 0..nz {
                        for ky in 0..ny {
                            for kx in 0..nx {
                                if particles.len() - start >= limit {
                                    break 'fill;
                                }
                                let mut c = lo
                                    + Vec3::splat(r)
                                    + Vec3::new(kx as f64, ky as f64, kz as f64) * a;
                                if b.jitter > 0.0 {
                                    c += Vec3::new(
                                        rng.range(-b.jitter, b.jitter),
                                        rng.range(-b.jitter, b.jitter),
                                        rng.range(-b.jitter, b.jitter),
                                    );
                                }
                                let radius = if b.radius_spread > 0.0 {
                                    r * rng.range(1.0 - b.radius_spread, 1.0 + b.radius_spread)
                                } else {
                                    r
                                };
                                particles.push(c, radius, m, density);
                            }
                        }
                    }
                }
                Arrangement::File => {
                    let file = self.base_dir.join(b.file.as_ref().expect("validated"));
                    for (c, r) in read_coordinates(&file)? {
                        particles.push(c, r, m, density);
                    }
                }
            }
            if particles.len() == start {
                return Err(self.err(
                    &format!("particles[{k}]"),
                    "the block holds no particle (region smaller than one diameter?)",
                ));
            }
            for v in &mut particles.velocity[start..] {
                *v = v0;
            }
        }
        let mut walls = Vec::new();
        for w in &self.spec.walls {
            build_wall(w, &table, &mut walls).map_err(|e| format!("{}: {e}", self.origin))?;
        }
        Ok((table, particles, walls))
    }

    /// Chooses and checks the time step for these particles.
    pub fn time_step(
        &self,
        table: &MaterialTable,
        particles: &Particles,
    ) -> Result<TimeStepReport, String> {
        let mut t_r = f64::INFINITY;
        let mut worst = None;
        for k in 0..particles.len() {
            let m = table.material(particles.material[k]);
            let tr = timestep::rayleigh_time(
                particles.radius[k],
                m.density,
                m.shear_modulus(),
                m.poisson_ratio,
            );
            if tr < t_r {
                t_r = tr;
                worst = Some(k);
            }
        }
        let Some(worst) = worst else {
            return Err(format!("{}: the scenario holds no particle", self.origin));
        };
        let t = &self.spec.time;
        let dt = match t.dt {
            Some(dt) => dt,
            None => t.rayleigh_fraction.unwrap_or(0.2) * t_r,
        };
        let fraction = dt / t_r;
        if fraction > MAX_RAYLEIGH_FRACTION && !t.allow_large_dt {
            return Err(self.err(
                if t.dt.is_some() { "time.dt" } else { "time.rayleigh_fraction" },
                format!(
                    "the step {dt:.3e} s is {:.0} % of the Rayleigh time {t_r:.3e} s; expected at most {:.0} % (set time.allow_large_dt = true to run anyway)",
                    100.0 * fraction,
                    100.0 * MAX_RAYLEIGH_FRACTION
                ),
            ));
        }
        let speed = t.max_impact_speed.unwrap_or_else(|| {
            let g = self
                .spec
                .solver
                .gravity
                .map(vec3)
                .unwrap_or(Vec3::new(0.0, 0.0, -9.81))
                .length();
            let (lo, hi) = crate::dem::neighbours::bounding_box(&particles.position);
            let vmax = particles
                .velocity
                .iter()
                .map(|v| v.length())
                .fold(0.0, f64::max);
            vmax + (2.0 * g * (hi - lo).max_element()).sqrt()
        });
        let m = table.material(particles.material[worst]);
        let pe = crate::dem::material::PairElastic::of(m, m);
        let r = particles.radius[worst];
        let tc = timestep::hertz_contact_time(
            0.5 * particles.mass[worst],
            0.5 * r,
            pe.effective_youngs,
            speed.max(1e-6),
        );
        let steps = tc / dt;
        let mut warnings = Vec::new();
        if steps < MIN_STEPS_PER_CONTACT {
            warnings.push(format!(
                "a contact at {speed:.2} m/s lasts {tc:.3e} s = {steps:.1} steps, fewer than {MIN_STEPS_PER_CONTACT}: impacts are under-resolved"
            ));
        }
        Ok(TimeStepReport {
            dt,
            rayleigh_time: t_r,
            rayleigh_fraction: fraction,
            impact_speed: speed,
            contact_time: tc,
            steps_per_contact: steps,
            warnings,
        })
    }

    /// Builds the world the scenario describes.
    pub fn build_world(&self) -> Result<(World, TimeStepReport), String> {
        let (table, particles, walls) = self.build_parts()?;
        let report = self.time_step(&table, &particles)?;
        let config = self.spec.solver.world_config(report.dt);
        let config = self.spec.guards.apply(config, &table, &particles, &walls);
        let world = World::new(particles, table, walls, config)
            .map_err(|e| format!("{}: {e}", self.origin))?;
        Ok((world, report))
    }
}

/// True when every coordinate of `hi` exceeds that of `lo` (false for NaN).
fn increasing(lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|a| hi[a] > lo[a])
}

fn unknown_material(name: &str, table: &MaterialTable) -> String {
    let known: Vec<&str> = table.materials().iter().map(|m| m.name.as_str()).collect();
    format!("unknown material \"{name}\", expected one of {known:?}")
}

fn pose_of(center: [f64; 3], rotation: [f64; 3]) -> Pose {
    Pose::from_parts(vec3(center), Rotation::from_scaled_axis(vec3(rotation)))
}

fn build_wall(w: &WallSpec, table: &MaterialTable, out: &mut Vec<Wall>) -> Result<(), String> {
    let mat = |name: &str| table.index_of(name).expect("validated");
    let moving = |wall: Wall, v: &Option<[f64; 3]>, w: &Option<[f64; 3]>| {
        wall.with_velocity(
            v.map(vec3).unwrap_or(Vec3::ZERO),
            w.map(vec3).unwrap_or(Vec3::ZERO),
        )
    };
    match w {
        WallSpec::Plane {
            name,
            material,
            point,
            normal,
            velocity,
        } => {
            out.push(moving(
                Wall::plane(name, mat(material), vec3(*point), vec3(*normal)),
                velocity,
                &None,
            ));
        }
        WallSpec::BoxContainer {
            name,
            material,
            min,
            max,
        } => {
            let (lo, hi) = (vec3(*min), vec3(*max));
            let m = mat(material);
            out.push(Wall::plane(&format!("{name}.xmin"), m, lo, Vec3::X));
            out.push(Wall::plane(&format!("{name}.xmax"), m, hi, -Vec3::X));
            out.push(Wall::plane(&format!("{name}.ymin"), m, lo, Vec3::Y));
            out.push(Wall::plane(&format!("{name}.ymax"), m, hi, -Vec3::Y));
            out.push(Wall::plane(&format!("{name}.zmin"), m, lo, Vec3::Z));
            out.push(Wall::plane(&format!("{name}.zmax"), m, hi, -Vec3::Z));
        }
        WallSpec::Cuboid {
            name,
            material,
            center,
            half_extents,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let shape = Arc::new(Cuboid::new(vec3(*half_extents)));
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    shape,
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::Cylinder {
            name,
            material,
            center,
            radius,
            half_height,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let shape = Arc::new(Cylinder::new(*half_height, *radius));
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    shape,
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::ConvexMesh {
            name,
            material,
            points,
            center,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let pts: Vec<Vec3> = points.iter().copied().map(vec3).collect();
            let shape = ConvexPolyhedron::from_convex_hull(&pts)
                .ok_or_else(|| format!("wall '{name}': key 'points': the points span no volume"))?;
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    Arc::new(shape),
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::TriangleMesh {
            name,
            material,
            vertices,
            triangles,
            solid,
            center,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let nv = vertices.len() as u32;
            if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i >= nv)) {
                return Err(format!(
                    "wall '{name}': key 'triangles': {t:?} names a vertex beyond the {nv} given"
                ));
            }
            let verts: Vec<Vec3> = vertices.iter().copied().map(vec3).collect();
            let flags = if *solid {
                TriMeshFlags::ORIENTED
            } else {
                TriMeshFlags::empty()
            };
            let shape = TriMesh::with_flags(verts, triangles.clone(), flags)
                .map_err(|e| format!("wall '{name}': invalid triangle mesh: {e:?}"))?;
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    Arc::new(shape),
                    *solid,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
    }
    Ok(())
}

/// Reads a particle-coordinate file: one `x y z r` per line (m), `#` comments and blank
/// lines allowed. Errors name the file and line.
pub fn read_coordinates(path: &Path) -> Result<Vec<(Vec3, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read coordinate file: {e}", path.display()))?;
    parse_coordinates(&text, &path.display().to_string())
}

/// Parses coordinate text (see [`read_coordinates`]).
pub fn parse_coordinates(text: &str, origin: &str) -> Result<Vec<(Vec3, f64)>, String> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let body = line.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body.split_whitespace().collect();
        if fields.len() != 4 {
            return Err(format!(
                "{origin}: line {}: found {} fields, expected 4 (x y z r)",
                k + 1,
                fields.len()
            ));
        }
        let mut v = [0.0; 4];
        for (a, f) in fields.iter().enumerate() {
            v[a] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{origin}: line {}: field {} is \"{f}\", expected a finite number",
                        k + 1,
                        a + 1
                    )
                })?;
        }
        if v[3] <= 0.0 {
            return Err(format!(
                "{origin}: line {}: radius {} must be > 0",
                k + 1,
                v[3]
            ));
        }
        out.push((Vec3::new(v[0], v[1], v[2]), v[3]));
    }
    if out.is_empty() {
        return Err(format!(
            "{origin}: no particle found, expected lines of 'x y z r'"
        ));
    }
    Ok(out)
}
