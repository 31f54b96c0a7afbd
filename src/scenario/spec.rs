//! The common schema of a scenario file: the keys every kind shares (name, kind, seed, model,
//! time, solver, particles, walls, outputs, guards, probes). A kind's own tables (`[drop]`,
//! `[incline]`, …) are parsed by the kind itself (see [`super::kinds`]).

use super::{GuardSpec, ParticleBlock, WallSpec};
use crate::dem::timestep::TimeStepReport;
use crate::dem::vec3;
use crate::dem::world::WorldConfig;
use serde::{Deserialize, Serialize};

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
    /// Multiple time stepping: the pairs and bonds among particles of a material whose own
    /// Rayleigh time is at least twice the step's are evaluated every few steps, at the same
    /// fraction of their own Rayleigh time (see [`crate::dem::slow`]).
    #[serde(default)]
    pub multiple_time_stepping: bool,
    /// Most steps per slow evaluation (default: as many as the Rayleigh times allow).
    pub max_slow_ratio: Option<u32>,
    /// Neighbour-list hops from a fast particle, or from one a moving wall touches, within
    /// which the particles of slow materials are stepped every step too (default
    /// [`crate::dem::timestep::DEFAULT_FAST_LAYERS`]; 0 with no moving wall: split by
    /// material alone).
    pub fast_layers: Option<u32>,
    /// Adaptive sub-stepping: while the quickest contact under way (its Hertz impact time at
    /// its approach speed, or half a period of its present stiffness) spans fewer steps than
    /// this, each step is split into equal sub-steps until it spans this many (see
    /// [`crate::dem::world::AdaptiveStep`]). Absent: every step whole.
    pub steps_per_contact: Option<f64>,
    /// Most sub-steps of one step (default [`DEFAULT_MAX_SUBSTEPS`]; needs
    /// `steps_per_contact`).
    pub max_substeps: Option<u32>,
}

/// Most sub-steps of one step of an adaptive step, unless `time.max_substeps` says.
pub const DEFAULT_MAX_SUBSTEPS: u32 = 8;

impl TimeSpec {
    /// The adaptive step these settings ask for, if any.
    pub fn adaptive(&self) -> Option<crate::dem::world::AdaptiveStep> {
        self.steps_per_contact
            .map(|steps| crate::dem::world::AdaptiveStep {
                steps_per_contact: steps,
                max_substeps: self.max_substeps.unwrap_or(DEFAULT_MAX_SUBSTEPS),
            })
    }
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
    /// The world settings these solver settings give, with the time step (and slow forces)
    /// of `step`.
    pub fn world_config(&self, step: &TimeStepReport) -> WorldConfig {
        let defaults = WorldConfig::default();
        WorldConfig {
            dt: step.dt,
            slow_forces: step.slow.as_ref().and_then(|s| s.forces()),
            adaptive: step.adaptive,
            gravity: self.gravity.map(vec3).unwrap_or(defaults.gravity),
            skin: self.skin.unwrap_or(0.0),
            reorder_every: self.reorder_every.unwrap_or(defaults.reorder_every),
            wake_speed: self.wake_speed.unwrap_or(defaults.wake_speed),
            ..defaults
        }
    }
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

/// The keys of a scenario file every kind shares, as written. Nested tables reject unknown
/// keys; a top-level key that is neither one of these ([`COMMON_KEYS`]) nor a table of the
/// scenario's kind is refused when the kind parses its tables.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct ScenarioSpec {
    /// Name in reports.
    pub name: String,
    /// Experiment kind, by its registered name (`dibble kinds` lists them).
    pub kind: String,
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
    /// Guards against a run going wrong.
    #[serde(default)]
    pub guards: GuardSpec,
    /// Probes attached to the run, whatever its kind (`[[probe]]` tables; see
    /// [`crate::probes`]).
    #[serde(default, rename = "probe", skip_serializing_if = "Vec::is_empty")]
    pub probes: Vec<toml::Table>,
}

/// The top-level keys of [`ScenarioSpec`], as written in a file.
pub const COMMON_KEYS: &[&str] = &[
    "name",
    "kind",
    "seed",
    "model",
    "time",
    "solver",
    "particles",
    "wall",
    "output",
    "guards",
    "probe",
];
