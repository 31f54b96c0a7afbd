//! The vocabulary of one run, shared by the scenario kinds that run and the commands that
//! ask for runs: the options and outside control of a run ([`RunOptions`], [`RunControl`]),
//! why it ended without a result ([`RunError`]), and what it reports ([`Summary`]).

use crate::checkpoint::{Checkpoint, CheckpointEvery};
use crate::dem::timestep::TimeStepReport;
use crate::dem::world::{StepTimings, World};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Options of one run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Show a progress bar (only drawn on a terminal).
    pub progress: bool,
}

/// How a run is steered from outside (all off by default).
#[derive(Clone, Debug, Default)]
pub struct RunControl {
    /// Write a checkpoint this often.
    pub checkpoint_every: Option<CheckpointEvery>,
    /// Set (by a signal handler) to stop after the current step with a checkpoint.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Stop with a checkpoint after this step, as an interrupt would (a time-sliced run).
    pub stop_after_step: Option<u64>,
    /// Continue from this checkpoint instead of starting afresh.
    pub resume: Option<Arc<Checkpoint>>,
    /// Called once the run has set up (built, and cached, its particles) and is about to
    /// step: a batch then starts the runs that reuse what it built.
    pub on_set_up: Option<SetUpHook>,
}

/// What [`RunControl::on_set_up`] calls.
#[derive(Clone)]
pub struct SetUpHook(pub Arc<dyn Fn() + Send + Sync>);

impl std::fmt::Debug for SetUpHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SetUpHook")
    }
}

impl RunControl {
    /// Whether an interrupt has been asked for.
    pub fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|flag| flag.load(Ordering::SeqCst))
    }

    /// Tells [`RunControl::on_set_up`], if set, that the set-up is done.
    pub fn set_up_done(&self) {
        if let Some(SetUpHook(hook)) = &self.on_set_up {
            hook();
        }
    }
}

/// Why a run ended without a summary.
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    /// Bad input, or an output could not be written.
    Failed(String),
    /// The solver's guards stopped the run (the message says where and why).
    Unstable(String),
    /// An interrupt ended the run while it was still building or settling its particles,
    /// before the first step: there is nothing to resume, and nothing half-built was cached.
    StoppedInSetup(String),
    /// An interrupt ended a batch of runs (a calibration): the finished runs are kept, the
    /// interrupted ones have checkpoints, and the same command goes on from there.
    BatchInterrupted(String),
    /// An interrupt (or a requested stop) ended the run after writing a checkpoint.
    Interrupted {
        /// The step after which it stopped.
        step: u64,
        /// The checkpoint written.
        checkpoint: PathBuf,
        /// The run's output directory, to resume.
        out_dir: PathBuf,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Failed(m) | RunError::Unstable(m) => f.write_str(m),
            RunError::BatchInterrupted(m) => write!(
                f,
                "interrupted ({m}); the finished runs are kept and the interrupted ones go on from their checkpoints: run the same command again"
            ),
            RunError::StoppedInSetup(m) => write!(
                f,
                "interrupted before the first step ({m}); run it again to start afresh"
            ),
            RunError::Interrupted {
                step,
                checkpoint,
                out_dir,
            } => write!(
                f,
                "interrupted after step {step}; the state is saved in {}; continue with: dibble resume {}",
                checkpoint.display(),
                out_dir.display()
            ),
        }
    }
}

impl std::error::Error for RunError {}

impl From<String> for RunError {
    fn from(message: String) -> Self {
        RunError::Failed(message)
    }
}

impl From<&str> for RunError {
    fn from(message: &str) -> Self {
        RunError::Failed(message.to_string())
    }
}

impl From<RunError> for String {
    fn from(e: RunError) -> Self {
        e.to_string()
    }
}

/// Loads on one wall at the end of a run.
#[derive(Clone, Debug, Serialize)]
pub struct WallReport {
    /// Wall name.
    pub name: String,
    /// Force the particles exert on it, N.
    pub force_n: [f64; 3],
    /// Torque about its frame origin, N m.
    pub torque_nm: [f64; 3],
}

impl WallReport {
    /// The final loads on every wall of `world`.
    pub fn all(world: &World) -> Vec<WallReport> {
        world
            .walls
            .iter()
            .map(|w| WallReport {
                name: w.name.clone(),
                force_n: w.force.to_array(),
                torque_nm: w.torque.to_array(),
            })
            .collect()
    }
}

/// What every run writes to summary.json.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario kind.
    pub kind: String,
    /// Seed.
    pub seed: u64,
    /// Number of particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Time step, s.
    pub dt: f64,
    /// Simulated time, s.
    pub simulated_time_s: f64,
    /// Wall-clock time of the stepping, s.
    pub wall_seconds: f64,
    /// Particles × steps / wall seconds.
    pub particle_steps_per_second: f64,
    /// Worker threads.
    pub threads: usize,
    /// Neighbour-list builds.
    pub neighbour_builds: u64,
    /// Time-step facts and warnings.
    pub time_step: TimeStepReport,
    /// The experiment's observables.
    pub observables: serde_json::Map<String, serde_json::Value>,
    /// Final wall loads.
    pub walls: Vec<WallReport>,
    /// Wall-clock seconds spent preparing the run before its first counted step (e.g. the
    /// bonded bed's relaxation), not in `wall_seconds`.
    pub setup_wall_seconds: f64,
    /// Where the stepping time went (wall clock; not an observable: it varies run to run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_timings: Option<StepTimings>,
    /// How the adaptive step split the steps (absent without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substeps: Option<crate::dem::world::SubstepStats>,
}

/// Which run a summary is of: the scenario's name, kind and seed.
#[derive(Clone, Debug)]
pub struct RunLabel {
    /// Scenario name.
    pub scenario: String,
    /// Scenario kind.
    pub kind: String,
    /// Seed.
    pub seed: u64,
}

/// How a run went, for [`Summary::of_world`]: the steps counted, the simulated time they
/// covered and the wall-clock seconds spent.
#[derive(Clone, Copy, Debug)]
pub struct RunFacts {
    /// Steps counted.
    pub steps: u64,
    /// Simulated time they covered, s.
    pub simulated_time_s: f64,
    /// Wall-clock seconds of stepping.
    pub wall_seconds: f64,
    /// Wall-clock seconds of the set-up before the first counted step.
    pub setup_wall_seconds: f64,
}

impl Summary {
    /// The summary of the run `label` that ended in `world`.
    pub fn of_world(
        label: RunLabel,
        world: &World,
        time_step: TimeStepReport,
        facts: RunFacts,
        observables: serde_json::Map<String, serde_json::Value>,
    ) -> Self {
        let n = world.particles.len();
        Summary {
            scenario: label.scenario,
            kind: label.kind,
            seed: label.seed,
            particles: n,
            steps: facts.steps,
            dt: time_step.dt,
            simulated_time_s: facts.simulated_time_s,
            wall_seconds: facts.wall_seconds,
            particle_steps_per_second: n as f64 * facts.steps as f64 / facts.wall_seconds.max(1e-9),
            threads: rayon::current_num_threads(),
            neighbour_builds: world.neighbours.builds,
            time_step,
            observables,
            walls: WallReport::all(world),
            setup_wall_seconds: facts.setup_wall_seconds,
            step_timings: Some(world.timings),
            substeps: world.config.adaptive.map(|_| world.substep_stats),
        }
    }
}
