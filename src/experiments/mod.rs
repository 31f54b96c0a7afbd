//! Experiments: each scenario kind composes the solver, builders and instruments into one run
//! and reports observables. [`run`] dispatches on the kind and writes the outputs;
//! [`run_controlled`] does so with checkpoints and interrupts, and [`resume`] continues a run
//! from its newest checkpoint (see [`control`]).

pub mod control;
pub mod drop;
mod drop_progress;
pub mod drop_series;
pub mod incline;
pub mod settle;

pub use control::{RunControl, RunError};

use crate::scenario::{Kind, Scenario, TimeStepReport};
use serde::Serialize;
use std::path::Path;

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
    pub fn all(world: &crate::dem::world::World) -> Vec<WallReport> {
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
    pub kind: Kind,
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
    pub step_timings: Option<crate::dem::world::StepTimings>,
}

/// How a run went, for [`Summary::of_world`]: the steps counted, the simulated time they
/// covered and the wall-clock seconds spent.
pub(crate) struct RunFacts {
    pub steps: u64,
    pub simulated_time_s: f64,
    pub wall_seconds: f64,
    pub setup_wall_seconds: f64,
}

impl Summary {
    /// The summary of a run of `scenario` that ended in `world`.
    pub(crate) fn of_world(
        scenario: &Scenario,
        world: &crate::dem::world::World,
        time_step: TimeStepReport,
        facts: RunFacts,
        observables: serde_json::Map<String, serde_json::Value>,
    ) -> Self {
        let n = world.particles.len();
        Summary {
            scenario: scenario.spec.name.clone(),
            kind: scenario.spec.kind,
            seed: scenario.spec.seed,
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
        }
    }
}

/// Options of one run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Show a progress bar (only drawn on a terminal).
    pub progress: bool,
}

/// Runs `scenario`, writing outputs into `out_dir`.
pub fn run(scenario: &Scenario, out_dir: &Path, options: &RunOptions) -> Result<Summary, String> {
    run_controlled(scenario, out_dir, options, &RunControl::default()).map_err(String::from)
}

/// Continues the run in `out_dir` from its newest checkpoint, with the scenario it started
/// from (or `scenario_file`, when the file moved), to the same outputs as an uninterrupted
/// run. `control.resume` is filled in here.
pub fn resume(
    out_dir: &Path,
    scenario_file: Option<&Path>,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    let (scenario, checkpoint) = control::load_for_resume(out_dir, scenario_file)?;
    let mut control = control.clone();
    if control.checkpoint_every.is_none() {
        control.checkpoint_every = checkpoint.every.as_deref().and_then(|e| e.parse().ok());
    }
    control.resume = Some(std::sync::Arc::new(checkpoint));
    run_controlled(&scenario, out_dir, options, &control)
}

/// Runs `scenario` into `out_dir` as `control` says (checkpoints, interrupts, resuming).
pub fn run_controlled(
    scenario: &Scenario,
    out_dir: &Path,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| format!("{}: cannot create output directory: {e}", out_dir.display()))?;
    // Two runs writing into one directory would interleave their files.
    let _writer = crate::io::lock::FileLock::try_acquire(&out_dir.join(".run"))?.ok_or_else(|| {
        format!(
            "{}: another dibble run is writing into this directory; wait for it or choose another --out",
            out_dir.display()
        )
    })?;
    let controlled = control.checkpoint_every.is_some() || control.resume.is_some();
    if controlled && matches!(scenario.spec.kind, Kind::Incline | Kind::DropSeries) {
        return Err(format!(
            "{}: kind = \"{}\" does not take checkpoints yet (settle, drop and bounce do)",
            scenario.origin,
            scenario.spec.kind.name()
        )
        .into());
    }
    let summary = match scenario.spec.kind {
        Kind::Settle => settle::run(scenario, out_dir, options, control)?,
        Kind::Drop => drop::run(scenario, out_dir, options, control, drop::Mode::Drop)?,
        Kind::Bounce => drop::run(scenario, out_dir, options, control, drop::Mode::Bounce)?,
        Kind::Incline => incline::run(scenario, out_dir, options)?,
        Kind::DropSeries => drop_series::run(scenario, out_dir, options)?,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&out_dir.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}
