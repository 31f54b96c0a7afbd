//! Experiments: each scenario kind composes the solver, builders and probes into one run and
//! reports observables. Every stepping experiment is a set of hooks on the one loop of
//! [`run_loop`] (cadence, series, frames, progress, checkpoints, summary); a kind registers
//! itself, in its own file, by submitting a [`crate::scenario::KindSchema`] whose settings
//! run it. A new kind is one new file: nothing here or in [`crate::scenario`] names one.
//!
//! The kinds: [`settle`] (pour a bed and let it come to rest); [`drop`](mod@drop) (a bonded pot
//! dropped on a bonded soil bed, read by the pressure film, the balance and the bounce
//! tracker) and `bounce` (the same, stopped at the rebound's apex); [`incline`] (the bed
//! tilted until the pot slides); [`drop_series`] (drops from several heights as one cached,
//! parallel sweep, beside measured forces); [`firmness`] (the firmness tester: a cone pushed
//! into the bed, read in N/cm²); [`bench`](mod@bench) (several of these tests with one model as one
//! run, each test's observables prefixed by its name: what a joint calibration runs at each
//! design point); [`transplant`] (the planter's pass over the soil bin).
//!
//! [`run`] runs a scenario and writes summary.json; [`run_controlled`] does so with
//! checkpoints and interrupts, and [`resume`] continues a run from its newest checkpoint
//! (see [`control`]).

pub mod bench;
pub mod control;
pub mod drop;
pub mod drop_series;
pub mod firmness;
pub mod incline;
pub mod run_loop;
pub mod settle;
pub mod transplant;

pub use crate::run::{RunControl, RunError, RunOptions, Summary, WallReport};

use crate::scenario::Scenario;
use std::path::Path;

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
    run_controlled(&scenario, out_dir, &options.clone(), &control)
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
    let summary = scenario.settings.run(scenario, out_dir, options, control)?;
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&out_dir.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}
