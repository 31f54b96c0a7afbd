//! The batch runner: executes resolved scenarios in parallel and keeps every result.
//!
//! - Each run's result is one JSON file, `STUDY/runs/<hash>.json`, written atomically
//!   (temporary file + rename) the moment the run finishes; the run's own outputs (summary,
//!   series, film maps) go to `STUDY/runs/<hash>/`. `results.csv` is regenerated from the run
//!   files after every finished run, so an interrupted batch loses only the runs in flight.
//! - The hash is [`super::overrides::run_hash`] of the fully resolved scenario text, so a
//!   run already present (from an earlier, interrupted or repeated batch) is not run again,
//!   and two requests of the same point in one batch run once.
//! - `jobs` runs go at a time, each in its own thread pool of `threads_per_run` threads
//!   (results do not depend on the thread count). The first run goes alone, so that the soil
//!   bed and pot it builds are cached before the others start; after that, of the runs that
//!   share a `group` (the replicate seeds, which decide the pot and bed built), one goes
//!   before its siblings for the same reason.
//! - A run in progress holds `runs/<hash>.lock` (process id and start time). Another batch
//!   on the same study skips a run whose lock belongs to a live process and waits for its
//!   result; a lock left by a process that died is taken over.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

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

    fn lock_path(&self, hash: &str) -> PathBuf {
        self.runs().join(format!("{hash}.lock"))
    }

    /// The result of a finished run, if its file is present and whole.
    pub fn read_record(&self, hash: &str) -> Option<RunRecord> {
        let text = std::fs::read_to_string(self.record_path(hash)).ok()?;
        let record: RunRecord = serde_json::from_str(&text).ok()?;
        (record.hash == hash && record.format == RECORD_FORMAT).then_some(record)
    }
}

const RECORD_FORMAT: u32 = 1;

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
        }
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

/// A claim on a run: `runs/<hash>.lock`, removed when dropped.
struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

enum Claim {
    Mine(RunLock),
    HeldElsewhere,
}

/// The start time of process `pid` (field 22 of /proc/PID/stat), where /proc exists and the
/// process has not ended (a zombie waiting to be reaped has ended).
fn process_start(pid: u32) -> Option<String> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces.
    let after = &stat[stat.rfind(')')? + 1..];
    let mut fields = after.split_whitespace();
    let state = fields.next()?;
    if state == "Z" || state == "X" {
        return None;
    }
    fields.nth(18).map(str::to_string)
}

fn lock_text() -> String {
    let pid = std::process::id();
    format!(
        "{pid} {}\n",
        process_start(pid).unwrap_or_else(|| "?".into())
    )
}

/// True when the lock text names a live process (the same pid with the same start time).
fn lock_is_live(text: &str) -> bool {
    let mut parts = text.split_whitespace();
    let (Some(pid), Some(start)) = (parts.next(), parts.next()) else {
        return false;
    };
    let Ok(pid) = pid.parse::<u32>() else {
        return false;
    };
    if !Path::new("/proc/self").exists() {
        // No way to tell: assume the holder is alive.
        return true;
    }
    process_start(pid).is_some_and(|s| s == start)
}

fn claim(dir: &BatchDir, hash: &str) -> Result<Claim, String> {
    let path = dir.lock_path(hash);
    for _ in 0..3 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                use std::io::Write;
                f.write_all(lock_text().as_bytes())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                return Ok(Claim::Mine(RunLock { path }));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                if text.is_empty() {
                    // Being written right now by its creator, or left empty by a crash:
                    // look again shortly.
                    std::thread::sleep(Duration::from_millis(50));
                    if std::fs::read_to_string(&path)
                        .unwrap_or_default()
                        .is_empty()
                    {
                        let _ = std::fs::remove_file(&path);
                    }
                    continue;
                }
                if lock_is_live(&text) {
                    return Ok(Claim::HeldElsewhere);
                }
                // Stale: its process is gone.
                let _ = std::fs::remove_file(&path);
            }
            Err(e) => return Err(format!("{}: cannot create lock: {e}", path.display())),
        }
    }
    Ok(Claim::HeldElsewhere)
}

/// Scheduling state shared by the workers.
struct Queue {
    pending: VecDeque<usize>,
    in_flight: HashMap<String, usize>,
    running: usize,
    groups_done: BTreeSet<String>,
    first_done: bool,
    deferred: Vec<usize>,
}

impl Queue {
    /// The next unique run a worker may start now, if any.
    fn take(&mut self, groups: &[String]) -> Option<usize> {
        if !self.first_done && self.running > 0 {
            return None;
        }
        let position = self.pending.iter().position(|&u| {
            let g = &groups[u];
            self.groups_done.contains(g) || self.in_flight.get(g).copied().unwrap_or(0) == 0
        })?;
        let u = self.pending.remove(position)?;
        *self.in_flight.entry(groups[u].clone()).or_insert(0) += 1;
        self.running += 1;
        Some(u)
    }

    fn finish(&mut self, group: &str) {
        self.first_done = true;
        self.running -= 1;
        if let Some(n) = self.in_flight.get_mut(group) {
            *n -= 1;
        }
        self.groups_done.insert(group.to_string());
    }
}

/// Runs `requests` (see the module docs), regenerating `table` as results.csv after every
/// finished run.
pub fn run_batch(
    dir: &BatchDir,
    requests: &[RunRequest],
    table: &dyn ResultsWriter,
    options: &BatchOptions,
    executor: &Executor<'_>,
) -> Result<BatchReport, String> {
    // One unique run per hash; requests of a hash already on disk are cache hits.
    let mut unique: Vec<usize> = Vec::new();
    let mut of_request: Vec<usize> = Vec::with_capacity(requests.len());
    let mut cache_hits = 0;
    let mut outcome: Vec<Option<Result<RunRecord, String>>> = Vec::new();
    let mut index_of_hash: HashMap<&str, usize> = HashMap::new();
    for (i, r) in requests.iter().enumerate() {
        let hash = r.resolved.hash.as_str();
        match index_of_hash.get(hash) {
            Some(&u) => {
                cache_hits += 1;
                of_request.push(u);
            }
            None => {
                let u = unique.len();
                index_of_hash.insert(hash, u);
                unique.push(i);
                of_request.push(u);
                let present = dir.read_record(hash);
                if present.is_some() {
                    cache_hits += 1;
                }
                outcome.push(present.map(Ok));
            }
        }
    }
    let to_run: Vec<usize> = (0..unique.len())
        .filter(|&u| outcome[u].is_none())
        .collect();
    let groups: Vec<String> = unique.iter().map(|&i| requests[i].group.clone()).collect();

    let bar = if options.progress && !to_run.is_empty() {
        let bar =
            ProgressBar::with_draw_target(Some(to_run.len() as u64), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} runs (eta {eta}) {msg}",
            )
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
        );
        bar
    } else {
        ProgressBar::hidden()
    };

    let queue = Mutex::new(Queue {
        pending: to_run.iter().copied().collect(),
        in_flight: HashMap::new(),
        running: 0,
        groups_done: BTreeSet::new(),
        first_done: false,
        deferred: Vec::new(),
    });
    let wake = Condvar::new();
    let results: Mutex<Vec<Option<Result<RunRecord, String>>>> = Mutex::new(outcome);
    let csv_lock = Mutex::new(());
    let executed = Mutex::new(0usize);
    let elsewhere = Mutex::new(0usize);
    let interrupted = Mutex::new(false);
    let stopping = || options.control.interrupted() || *interrupted.lock().expect("flag");
    let jobs = options.jobs.min(to_run.len()).max(1);

    let run_one = |u: usize, pool: &rayon::ThreadPool| -> Option<Result<RunRecord, String>> {
        let request = &requests[unique[u]];
        let hash = &request.resolved.hash;
        let lock = match claim(dir, hash) {
            Ok(Claim::Mine(lock)) => lock,
            Ok(Claim::HeldElsewhere) => return None,
            Err(e) => return Some(Err(format!("run {}: {e}", request.label))),
        };
        // Another process may have finished it between our look and our claim.
        if let Some(record) = dir.read_record(hash) {
            drop(lock);
            *elsewhere.lock().expect("counter") += 1;
            return Some(Ok(record));
        }
        let out = dir.output_dir(hash);
        let started = Instant::now();
        let result = pool.install(|| executor(&request.resolved, &out, &options.control));
        let wall_seconds = started.elapsed().as_secs_f64();
        if matches!(
            result,
            Err(RunError::Interrupted { .. } | RunError::StoppedInSetup(_))
        ) {
            *interrupted.lock().expect("flag") = true;
        }
        let record = result
            .map_err(|e| e.to_string())
            .map(|output| RunRecord {
                format: RECORD_FORMAT,
                hash: hash.clone(),
                scenario: request.resolved.scenario.spec.name.clone(),
                label: request.label.clone(),
                overrides: request.overrides.clone(),
                observables: output.observables,
                particles: output.particles,
                steps: output.steps,
                simulated_time_s: output.simulated_time_s,
                wall_seconds,
                resolved: request.resolved.text.clone(),
            })
            .and_then(|record| {
                let json = serde_json::to_string_pretty(&record).map_err(|e| e.to_string())?;
                crate::io::write_atomic(&dir.record_path(hash), json.as_bytes())?;
                Ok(record)
            })
            .map_err(|e| format!("run {}: {e}", request.label));
        drop(lock);
        *executed.lock().expect("counter") += 1;
        Some(result_with_csv(record, &csv_lock, table, dir))
    };

    std::thread::scope(|scope| -> Result<(), String> {
        let mut handles = Vec::new();
        for _ in 0..jobs {
            handles.push(scope.spawn(|| -> Result<(), String> {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(options.threads_per_run)
                    .build()
                    .map_err(|e| format!("cannot start a thread pool: {e}"))?;
                loop {
                    let next = {
                        let mut q = queue.lock().expect("queue");
                        loop {
                            // An interrupt starts no more runs.
                            if stopping() {
                                break None;
                            }
                            if let Some(u) = q.take(&groups) {
                                break Some(u);
                            }
                            if q.pending.is_empty() {
                                break None;
                            }
                            q = wake.wait(q).expect("queue");
                        }
                    };
                    let Some(u) = next else { break };
                    let result = run_one(u, &pool);
                    {
                        let mut q = queue.lock().expect("queue");
                        q.finish(&groups[u]);
                        if result.is_none() {
                            q.deferred.push(u);
                        }
                    }
                    wake.notify_all();
                    if let Some(result) = result {
                        let label = &requests[unique[u]].label;
                        match &result {
                            Ok(r) => {
                                bar.set_message(format!("run {label}: {:.0} s", r.wall_seconds))
                            }
                            Err(_) => bar.set_message(format!("run {label} failed")),
                        }
                        bar.inc(1);
                        results.lock().expect("results")[u] = Some(result);
                    }
                }
                Ok(())
            }));
        }
        for h in handles {
            h.join()
                .map_err(|_| "a batch worker panicked".to_string())??;
        }
        Ok(())
    })?;

    // Runs another live process holds: wait for their results, or take them over when
    // their holder dies.
    let deferred = std::mem::take(&mut queue.lock().expect("queue").deferred);
    if !deferred.is_empty() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(options.threads_per_run)
            .build()
            .map_err(|e| format!("cannot start a thread pool: {e}"))?;
        bar.set_message(format!(
            "waiting for {} runs of another process",
            deferred.len()
        ));
        for u in deferred {
            let hash = requests[unique[u]].resolved.hash.clone();
            let result = loop {
                if stopping() {
                    break Err(format!(
                        "run {}: not run (interrupted)",
                        requests[unique[u]].label
                    ));
                }
                if let Some(record) = dir.read_record(&hash) {
                    *elsewhere.lock().expect("counter") += 1;
                    break Ok(record);
                }
                if let Some(result) = run_one(u, &pool) {
                    break result;
                }
                std::thread::sleep(Duration::from_secs(1));
            };
            bar.inc(1);
            results.lock().expect("results")[u] = Some(result);
        }
    }
    bar.finish_and_clear();
    table.write_results(dir)?;

    let unique_results = results.into_inner().expect("results");
    let results = of_request
        .iter()
        .map(|&u| {
            unique_results[u]
                .clone()
                .unwrap_or_else(|| Err(format!("run {}: not run", requests[unique[u]].label)))
        })
        .collect();
    Ok(BatchReport {
        results,
        executed: executed.into_inner().expect("counter"),
        cache_hits,
        from_elsewhere: elsewhere.into_inner().expect("counter"),
        interrupted: interrupted.into_inner().expect("flag") || options.control.interrupted(),
    })
}

fn result_with_csv(
    record: Result<RunRecord, String>,
    csv_lock: &Mutex<()>,
    table: &dyn ResultsWriter,
    dir: &BatchDir,
) -> Result<RunRecord, String> {
    if record.is_ok() {
        let _guard = csv_lock.lock().expect("csv");
        table.write_results(dir)?;
    }
    record
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_lock_is_live_and_garbage_is_not() {
        assert!(lock_is_live(&lock_text()));
        assert!(!lock_is_live("not a lock"));
        assert!(!lock_is_live("4000000000 1"));
    }
}
