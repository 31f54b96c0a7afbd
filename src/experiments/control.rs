//! What steers a run from outside its experiment: checkpoints on a cadence, an interrupt
//! (SIGINT/SIGTERM) that ends the run with a final checkpoint, and resuming from one.
//!
//! The run loop ([`super::run_loop`]) drives each run through a [`Supervisor`]:
//! 1. [`Supervisor::open_series`] instead of creating series.csv (a resumed run reopens it cut
//!    back to the checkpoint);
//! 2. [`Supervisor::restore`] after setting up its world and observers as for a fresh run:
//!    when resuming, it overwrites both with the checkpoint and says which step to go on
//!    from;
//! 3. [`Supervisor::step`] to advance the world (an instability writes `unstable.vtu`);
//! 4. [`Supervisor::end_of_step`] once all outputs of a step are written, at a point where
//!    the loop would go on: it writes a checkpoint when one is due and stops the run when
//!    interrupted.
//!
//! The state outside the world (the loop's, the experiment's, the probes') is written and
//! read through [`ExperimentState`], so the supervisor knows nothing of films or bounce
//! trackers.

use crate::checkpoint::{scenario_difference, Checkpoint, CheckpointEvery};
use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder};
use crate::io::series::SeriesWriter;
use crate::io::vtk::write_vtu;
use crate::run::{RunControl, RunError};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// The part of an experiment's state that lives outside the world.
pub trait ExperimentState {
    /// Writes it.
    fn save(&self, out: &mut Encoder);
    /// Replaces it with what [`ExperimentState::save`] wrote.
    fn restore(&mut self, input: &mut Decoder) -> Result<(), String>;
}

/// Steers one experiment's loop (see the module notes).
pub struct Supervisor {
    control: RunControl,
    out: PathBuf,
    scenario_origin: String,
    scenario_label: String,
    scenario_json: String,
    started: Instant,
    last_checkpoint: Instant,
    wall_seconds_before: f64,
}

impl Supervisor {
    /// A supervisor for running `scenario` into `out`.
    pub fn new(scenario: &Scenario, out: &Path, control: &RunControl) -> Self {
        let scenario_origin = recorded_origin(scenario);
        let now = Instant::now();
        Self {
            wall_seconds_before: control.resume.as_ref().map_or(0.0, |c| c.wall_seconds),
            control: control.clone(),
            out: out.to_path_buf(),
            scenario_origin,
            scenario_label: scenario.origin.clone(),
            scenario_json: scenario.resolved_json(),
            started: now,
            last_checkpoint: now,
        }
    }

    /// The series file: created, or when resuming reopened and cut back to the checkpoint.
    pub fn open_series(&self, path: &Path, columns: &[String]) -> Result<SeriesWriter, String> {
        match &self.control.resume {
            Some(c) => SeriesWriter::reopen(path, columns, c.series_bytes),
            None => SeriesWriter::create(path, columns),
        }
    }

    /// When resuming, replaces `world` and `state` (set up as for a fresh run) with the
    /// checkpoint and returns the step it was taken after; `None` for a fresh run.
    pub fn restore(
        &self,
        world: &mut World,
        state: &mut dyn ExperimentState,
    ) -> Result<Option<u64>, String> {
        let Some(c) = &self.control.resume else {
            return Ok(None);
        };
        if let Some(d) = scenario_difference(&c.scenario_json, &self.scenario_json) {
            return Err(format!(
                "{}: the scenario differs from the one the checkpoint was taken with ({d})",
                self.scenario_label
            ));
        }
        let fail = |part: &str, e: String| format!("checkpoint after step {}: {part}: {e}", c.step);
        let mut input = Decoder::new(&c.world);
        world
            .restore_state(&mut input)
            .and_then(|_| input.finish())
            .map_err(|e| fail("world", e))?;
        let mut input = Decoder::new(&c.experiment);
        state
            .restore(&mut input)
            .and_then(|_| input.finish())
            .map_err(|e| fail("experiment", e))?;
        Ok(Some(c.step))
    }

    /// Advances `world` by one step; on an instability writes `unstable.vtu` beside the
    /// outputs and says so.
    pub fn step(&self, world: &mut World) -> Result<(), RunError> {
        world.step().map_err(|e| {
            let frame = self.out.join("unstable.vtu");
            let written = match write_vtu(&frame, &world.particles) {
                Ok(()) => format!("diagnostic frame: {}", frame.display()),
                Err(w) => format!("no diagnostic frame: {w}"),
            };
            RunError::Unstable(format!("{}: {e} ({written})", self.scenario_label))
        })
    }

    /// Called once every output of `step` is written, where the loop would go on: writes a
    /// checkpoint when one is due, and ends the run (with a checkpoint) when interrupted.
    pub fn end_of_step(
        &mut self,
        step: u64,
        world: &World,
        state: &dyn ExperimentState,
        series: &SeriesWriter,
    ) -> Result<(), RunError> {
        let interrupted = self
            .control
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
            || self.control.stop_after_step == Some(step);
        let due = match self.control.checkpoint_every {
            Some(CheckpointEvery::Steps(n)) => step > 0 && step.is_multiple_of(n),
            Some(CheckpointEvery::WallClock(d)) => self.last_checkpoint.elapsed() >= d,
            None => false,
        };
        if !(interrupted || due) {
            return Ok(());
        }
        let path = self.write_checkpoint(step, world, state, series)?;
        if interrupted {
            return Err(RunError::Interrupted {
                step,
                checkpoint: path,
                out_dir: self.out.clone(),
            });
        }
        Ok(())
    }

    fn write_checkpoint(
        &mut self,
        step: u64,
        world: &World,
        state: &dyn ExperimentState,
        series: &SeriesWriter,
    ) -> Result<PathBuf, String> {
        let mut world_bytes = Encoder::new();
        world.save_state(&mut world_bytes);
        let mut experiment = Encoder::new();
        state.save(&mut experiment);
        let checkpoint = Checkpoint {
            dibble_version: env!("CARGO_PKG_VERSION").to_string(),
            scenario_origin: self.scenario_origin.clone(),
            scenario_json: self.scenario_json.clone(),
            step,
            time: world.time,
            every: self.control.checkpoint_every.map(|e| e.to_string()),
            wall_seconds: self.wall_seconds(),
            series_bytes: series.bytes(),
            world: world_bytes.into_bytes(),
            experiment: experiment.into_bytes(),
        };
        let path = checkpoint.write(&self.out.join("checkpoint"))?;
        self.last_checkpoint = Instant::now();
        Ok(path)
    }

    /// Wall-clock seconds of stepping, over every part of a resumed run.
    pub fn wall_seconds(&self) -> f64 {
        self.wall_seconds_before + self.started.elapsed().as_secs_f64()
    }
}

/// Where `scenario` came from, as a checkpoint records it: a resumed run may start from
/// another directory, so the file's absolute path.
fn recorded_origin(scenario: &Scenario) -> String {
    let origin = Path::new(&scenario.origin);
    if origin.is_file() {
        std::fs::canonicalize(origin)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| scenario.origin.clone())
    } else {
        scenario.origin.clone()
    }
}

/// Runs a sweep's `requests` (the drops of a series, the tests of a bench) through the shared
/// batch runner into `out` (one single-threaded run per core, each kept as
/// `out/runs/<hash>.json`), and returns their records in request order; an interrupt
/// writes the sweep's checkpoint ([`sweep_interrupted`]) and is returned.
pub fn run_sweep(
    scenario: &Scenario,
    out: &Path,
    requests: &[crate::batch::runner::RunRequest],
    table: &crate::batch::results::ResultsTable,
    options: &crate::run::RunOptions,
    control: &RunControl,
) -> Result<Vec<crate::batch::runner::RunRecord>, RunError> {
    use crate::batch::runner::{dem_executor, run_batch, BatchDir, BatchOptions};
    let started = Instant::now();
    let dir = BatchDir::create(out)?;
    let batch = BatchOptions::new(None, None, options.progress).with_control(control.clone());
    let report = run_batch(&dir, requests, table, &batch, &dem_executor)?;
    if report.interrupted {
        let done = report.results.iter().filter(|r| r.is_ok()).count() as u64;
        return Err(sweep_interrupted(
            scenario,
            out,
            control,
            done,
            started.elapsed().as_secs_f64(),
        ));
    }
    Ok(report.records()?)
}

/// Writes the checkpoint of a sweep of runs (a drop series) interrupted after `done` of
/// them finished, into `out/checkpoint/`: it holds no world and no state, since every run of
/// the sweep keeps its own result and checkpoint, only what `dibble resume` needs to run the
/// sweep again; returns the interruption to report.
pub fn sweep_interrupted(
    scenario: &Scenario,
    out: &Path,
    control: &RunControl,
    done: u64,
    wall_seconds: f64,
) -> RunError {
    let checkpoint = Checkpoint {
        dibble_version: env!("CARGO_PKG_VERSION").to_string(),
        scenario_origin: recorded_origin(scenario),
        scenario_json: scenario.resolved_json(),
        step: done,
        time: 0.0,
        every: control.checkpoint_every.map(|e| e.to_string()),
        wall_seconds,
        series_bytes: 0,
        world: Vec::new(),
        experiment: Vec::new(),
    };
    match checkpoint.write(&out.join("checkpoint")) {
        Ok(path) => RunError::Interrupted {
            step: done,
            checkpoint: path,
            out_dir: out.to_path_buf(),
        },
        Err(e) => RunError::Failed(e),
    }
}

/// Loads the newest usable checkpoint of the run in `out_dir` and the scenario it names
/// (`scenario_file` instead, when given), refusing a scenario that changed since.
pub fn load_for_resume(
    out_dir: &Path,
    scenario_file: Option<&Path>,
) -> Result<(Scenario, Checkpoint), String> {
    let dir = out_dir.join("checkpoint");
    let (path, checkpoint, skipped) = Checkpoint::latest(&dir)?;
    for s in skipped {
        eprintln!("warning: {s}; using an older checkpoint");
    }
    if checkpoint.dibble_version != env!("CARGO_PKG_VERSION") {
        eprintln!(
            "warning: {} was written by dibble {}, this is {}",
            path.display(),
            checkpoint.dibble_version,
            env!("CARGO_PKG_VERSION")
        );
    }
    let scenario = match scenario_file {
        Some(file) => Scenario::load(file)?,
        None if checkpoint.scenario_origin.starts_with("<built-in") => {
            Scenario::builtin_default()
        }
        None => Scenario::load(Path::new(&checkpoint.scenario_origin)).map_err(|e| {
            format!("{e}\n(the run started from this scenario; give its new place with --scenario FILE)")
        })?,
    };
    if let Some(d) = scenario_difference(&checkpoint.scenario_json, &scenario.resolved_json()) {
        return Err(format!(
            "{}: {} differs from the scenario the run started with: {d}; resume needs the same scenario and model (start a new run for a changed one)",
            path.display(),
            scenario.origin
        ));
    }
    Ok((scenario, checkpoint))
}
