//! The batch runner: executes resolved scenarios in parallel and keeps every result.
//!
//! - Each run's result is one JSON file, `STUDY/runs/<hash>.json`, written atomically
//!   (temporary file + rename) the moment the run finishes; the run's own outputs (summary,
//!   series, film maps) go to `STUDY/runs/<hash>/`. `results.csv` is regenerated from the run
//!   files after every finished run, so an interrupted batch loses only the runs in flight.
//! - The hash is [`super::overrides::run_hash`] of the fully resolved scenario text, so a
//!   run already present (from an earlier, interrupted or repeated batch) is not run again,
//!   and two requests of the same point in one batch run once.
//! - What runs them is a backend registered by name ([`super::backend`]); the default,
//!   [`super::local`], runs `jobs` at a time on this machine, each in its own thread pool of
//!   `threads_per_run` threads (results do not depend on the thread count), with a lock per
//!   run so that two batches on one directory share the work.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::overrides::Override;
use super::overrides::ResolvedScenario;
use super::results::ResultsWriter;
use crate::experiments;
use crate::run::{RunControl, RunError, RunOptions};

/// Layout of a study directory.
#[derive(Debug, Clone)]
pub struct BatchDir {
    /// The study directory.
    pub root: PathBuf,
}

impl BatchDir {
    /// Creates `root` and `root/runs`.
    pub fn create(root: &Path) -> Result<Self, String> {
        let dir = Self {
            root: root.to_path_buf(),
        };
        std::fs::create_dir_all(dir.runs())
            .map_err(|e| format!("{}: cannot create directory: {e}", dir.runs().display()))?;
        Ok(dir)
    }

    /// `root/runs`.
    pub fn runs(&self) -> PathBuf {
        self.root.join("runs")
    }

    /// The result file of a run.
    pub fn record_path(&self, hash: &str) -> PathBuf {
        self.runs().join(format!("{hash}.json"))
    }

    /// The output directory of a run.
    pub fn output_dir(&self, hash: &str) -> PathBuf {
        self.runs().join(hash)
    }

    /// Why a run failed for a reason that another attempt would meet again (bad input, an
    /// unstable run): written when it fails, removed when it succeeds.
    pub fn failure_path(&self, hash: &str) -> PathBuf {
        self.runs().join(format!("{hash}.failed"))
    }

    pub(crate) fn lock_path(&self, hash: &str) -> PathBuf {
        self.runs().join(format!("{hash}.lock"))
    }

    /// The result of a finished run, if its file is present and whole.
    pub fn read_record(&self, hash: &str) -> Option<RunRecord> {
        let text = std::fs::read_to_string(self.record_path(hash)).ok()?;
        let record: RunRecord = serde_json::from_str(&text).ok()?;
        (record.hash == hash && record.format == RECORD_FORMAT).then_some(record)
    }
}

pub(crate) const RECORD_FORMAT: u32 = 1;

/// What one finished run left: `runs/<hash>.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    /// Record format.
    pub format: u32,
    /// Hash of the resolved scenario.
    pub hash: String,
    /// Scenario name.
    pub scenario: String,
    /// The study's label of the run that first asked for it.
    pub label: String,
    /// The overrides of that run (path → value).
    pub overrides: BTreeMap<String, serde_json::Value>,
    /// Observables of the run summary.
    pub observables: serde_json::Map<String, serde_json::Value>,
    /// Particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_time_s: f64,
    /// Wall-clock seconds of the run.
    pub wall_seconds: f64,
    /// The resolved scenario text that was run.
    pub resolved: String,
}

impl RunRecord {
    /// A numeric observable.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.observables.get(name).and_then(|v| v.as_f64())
    }

    /// Names of the numeric observables.
    pub fn numeric_names(&self) -> Vec<String> {
        self.observables
            .iter()
            .filter(|(_, v)| v.is_number())
            .map(|(k, _)| k.clone())
            .collect()
    }
}

/// What an executor returns for one run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Observables.
    pub observables: serde_json::Map<String, serde_json::Value>,
    /// Particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_time_s: f64,
}

/// Runs one resolved scenario into an output directory, as `control` says (an interrupt
/// ends it with a checkpoint).
pub type Executor<'a> =
    dyn Fn(&ResolvedScenario, &Path, &RunControl) -> Result<RunOutput, RunError> + Sync + 'a;

/// The DEM executor: [`experiments::run_controlled`] without a progress bar. A run whose
/// output directory holds a checkpoint (it was interrupted) goes on from it, to the same end
/// as an uninterrupted run.
pub fn dem_executor(
    resolved: &ResolvedScenario,
    out: &Path,
    control: &RunControl,
) -> Result<RunOutput, RunError> {
    let mut control = control.clone();
    control.resume = None;
    let checkpoints = out.join("checkpoint");
    if !crate::checkpoint::list(&checkpoints).is_empty() {
        let (_, checkpoint, skipped) = crate::checkpoint::Checkpoint::latest(&checkpoints)?;
        for s in skipped {
            eprintln!("warning: {s}; using an older checkpoint");
        }
        control.resume = Some(std::sync::Arc::new(checkpoint));
    }
    let options = RunOptions { progress: false };
    let summary = experiments::run_controlled(&resolved.scenario, out, &options, &control)?;
    Ok(RunOutput {
        observables: summary.observables,
        particles: summary.particles,
        steps: summary.steps,
        simulated_time_s: summary.simulated_time_s,
    })
}

/// Runs `request` into `dir` with `executor` (its outputs in `runs/<hash>/`) and writes its
/// record, `runs/<hash>.json`, atomically: what every backend does with a run it executes,
/// on this machine or in a cluster task, so that a run's record is the same wherever it ran.
/// A run that fails for a reason another attempt would meet again leaves it in
/// `runs/<hash>.failed`, which a later success removes. The caller holds the run's lock and
/// chooses the thread pool.
pub fn run_and_record(
    dir: &BatchDir,
    request: &RunRequest,
    control: &RunControl,
    executor: &Executor<'_>,
) -> Result<RunRecord, RunError> {
    let hash = &request.resolved.hash;
    let started = std::time::Instant::now();
    let output = executor(&request.resolved, &dir.output_dir(hash), control).inspect_err(|e| {
        if matches!(e, RunError::Failed(_) | RunError::Unstable(_)) {
            let _ = crate::io::write_atomic(&dir.failure_path(hash), e.to_string().as_bytes());
        }
    })?;
    let record = RunRecord {
        format: RECORD_FORMAT,
        hash: hash.clone(),
        scenario: request.resolved.scenario.spec.name.clone(),
        label: request.label.clone(),
        overrides: request.overrides.clone(),
        observables: output.observables,
        particles: output.particles,
        steps: output.steps,
        simulated_time_s: output.simulated_time_s,
        wall_seconds: started.elapsed().as_secs_f64(),
        resolved: request.resolved.text.clone(),
    };
    let json = serde_json::to_string_pretty(&record).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&dir.record_path(hash), json.as_bytes())?;
    let _ = std::fs::remove_file(dir.failure_path(hash));
    Ok(record)
}

/// One run asked of the batch.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Label for messages and the record.
    pub label: String,
    /// Runs of one group share built assemblies (see the module docs).
    pub group: String,
    /// Overrides (path → value), for the record.
    pub overrides: BTreeMap<String, serde_json::Value>,
    /// The scenario to run.
    pub resolved: ResolvedScenario,
}

impl RunRequest {
    /// A request of `resolved`, recording `overrides` (the values that made it) as
    /// path → JSON value.
    pub fn new(
        label: &str,
        group: &str,
        overrides: &[Override],
        resolved: ResolvedScenario,
    ) -> Self {
        Self {
            label: label.to_string(),
            group: group.to_string(),
            overrides: overrides
                .iter()
                .map(|o| {
                    (
                        o.path.to_string(),
                        serde_json::to_value(&o.value).unwrap_or(serde_json::Value::Null),
                    )
                })
                .collect(),
            resolved,
        }
    }
}

/// Settings of a batch.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// Runs at a time.
    pub jobs: usize,
    /// Threads of each run.
    pub threads_per_run: usize,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Handed to every run: an interrupt ends the runs in flight with a checkpoint and
    /// starts no more; a checkpoint cadence applies to each run.
    pub control: RunControl,
    /// The backend that runs them, by its registered name (default `local`).
    pub backend: String,
    /// The plan's `[batch.slurm]` table, for the `slurm` backend.
    pub slurm: super::slurm::SlurmSpec,
}

impl BatchOptions {
    /// `jobs` and `threads_per_run` as given, else the defaults: one thread per run and as
    /// many runs as there are cores, so jobs × threads ≤ cores.
    pub fn new(jobs: Option<usize>, threads_per_run: Option<usize>, progress: bool) -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads_per_run = threads_per_run.unwrap_or(1).max(1);
        let jobs = jobs.unwrap_or((cores / threads_per_run).max(1)).max(1);
        Self {
            jobs,
            threads_per_run,
            progress,
            control: RunControl::default(),
            backend: super::local::NAME.to_string(),
            slurm: Default::default(),
        }
    }

    /// These options run by the backend registered as `name` (checked when the batch runs).
    pub fn with_backend(mut self, name: Option<&str>) -> Self {
        if let Some(name) = name {
            self.backend = name.to_string();
        }
        self
    }

    /// These options with the plan's choice of backend and its settings (`[batch] backend`,
    /// `[batch.slurm]`).
    pub fn with_spec(mut self, spec: &super::settings::BatchSpec) -> Self {
        self = self.with_backend(spec.backend.as_deref());
        if let Some(slurm) = &spec.slurm {
            self.slurm = slurm.clone();
        }
        self
    }

    /// These options with `control` handed to every run.
    pub fn with_control(mut self, control: RunControl) -> Self {
        self.control = RunControl {
            resume: None,
            ..control
        };
        self
    }
}

/// What a batch did.
#[derive(Debug, Clone)]
pub struct BatchReport {
    /// Per request, its result or why it failed.
    pub results: Vec<Result<RunRecord, String>>,
    /// Runs executed by this batch.
    pub executed: usize,
    /// Requests answered from run files already present (or by another request of the same
    /// point in this batch).
    pub cache_hits: usize,
    /// Requests whose result another process computed while this batch waited.
    pub from_elsewhere: usize,
    /// Whether an interrupt ended the batch early: the runs it stopped kept checkpoints
    /// and go on from them when the batch is run again.
    pub interrupted: bool,
}

impl BatchReport {
    /// The records, or one error listing every failed run.
    pub fn records(&self) -> Result<Vec<RunRecord>, String> {
        let failures: Vec<&String> = self
            .results
            .iter()
            .filter_map(|r| r.as_ref().err())
            .collect();
        if !failures.is_empty() {
            return Err(format!(
                "{} of {} runs failed:\n  {}",
                failures.len(),
                self.results.len(),
                failures
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join("\n  ")
            ));
        }
        Ok(self
            .results
            .iter()
            .filter_map(|r| r.as_ref().ok().cloned())
            .collect())
    }
}

/// Runs `requests` with the backend the command line's `--engine` names, else the one
/// `options.backend` names (see [`super::backend`], [`super::engine`]), regenerating
/// `table` as results.csv after every finished run.
pub fn run_batch(
    dir: &BatchDir,
    requests: &[RunRequest],
    table: &dyn ResultsWriter,
    options: &BatchOptions,
    executor: &Executor<'_>,
) -> Result<BatchReport, String> {
    let name = super::engine::backend_name(&options.backend);
    super::backend::backend(&name)?.run(dir, requests, table, options, executor)
}

/// The progress bar of a batch: `len` runs, `what` after the count ("runs", "runs on
/// Slurm"); hidden unless `show`.
pub(crate) fn runs_bar(
    show: bool,
    len: usize,
    what: &str,
) -> Result<indicatif::ProgressBar, String> {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    if !show {
        return Ok(ProgressBar::hidden());
    }
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {what} (eta {{eta}}) {{msg}}"
        ))
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    Ok(bar)
}
