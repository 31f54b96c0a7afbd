//! The `slurm` batch backend: the runs of a batch submitted to a Slurm cluster as one
//! `sbatch --array` job (several when the batch is larger than the array cap; and, when no
//! run of its scenario is in the directory yet, a first job of one run per replicate group
//! that builds the cached soil bed and pot, as a local batch's first run does), each task
//! running one resolved scenario with `dibble batch task`, which writes the run's outputs
//! and its record into the shared batch directory exactly as a local run does (the same
//! [`super::runner::run_and_record`], hash, files and cache).
//!
//! - The driver writes each run's resolved scenario to `runs/<hash>.toml` and each
//!   submission's manifest (`slurm/tasks-<n>.json`, task index → run) and script
//!   (`slurm/tasks-<n>.sh`); `slurm/jobs.json` lists the jobs submitted, so that a later
//!   command (or `dibble batch status`/`collect`) knows which queued tasks are this
//!   directory's runs and submits only what is neither finished nor queued.
//! - It follows the tasks with `squeue` (never `sacct`, which works only where accounting
//!   storage is configured), polling with back-off. A task that left the queue without a
//!   record (it failed, timed out, was cancelled) is submitted again, up to a retry limit;
//!   its stderr (`slurm/logs/<job>_<index>.err`) is kept as `runs/<hash>.slurm.err` and
//!   quoted in the report. A run that failed for a reason that recurs (bad input, an
//!   unstable run) leaves `runs/<hash>.failed` and is not retried.
//! - Ctrl-C cancels its jobs (`scancel`): their runs stop with checkpoints and go on from
//!   them when the command runs again; finished results stay. `--no-wait` returns once the
//!   jobs are queued. One driver at a time follows a directory (`slurm/driver.lock`).

use super::backend::{Backend, BackendSchema};
use super::local::{claim, lock_is_live, lock_text, Claim};
use super::overrides::{run_hash, ResolvedScenario};
use super::results::ResultsWriter;
use super::runner::{
    run_and_record, BatchDir, BatchOptions, BatchReport, Executor, RunRecord, RunRequest,
};
use super::workload;
use crate::run::{RunControl, RunError};
use crate::scenario::Scenario;
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The name this backend registers under.
pub const NAME: &str = "slurm";

/// Largest array submitted as one job unless `max_array` says otherwise: Slurm's default
/// `MaxArraySize` (1001) allows indices 0–1000.
const DEFAULT_MAX_ARRAY: usize = 1000;
/// Times a run is submitted again after its task left the queue without a result.
const DEFAULT_RETRIES: usize = 2;
/// Polling of `squeue`: the first interval, and the longest one it backs off to.
const POLL_FIRST: Duration = Duration::from_millis(500);
const POLL_LONGEST: Duration = Duration::from_secs(30);
/// `squeue` failing this many times in a row (the controller unreachable) ends the wait.
const SQUEUE_FAILURES: usize = 8;
/// Lines of a task's stderr quoted in a report.
const STDERR_LINES: usize = 8;

/// Time limit = estimated run time × this, plus [`START_UP_SECONDS`].
const TIME_MARGIN: f64 = 3.0;
/// Process start, reading (or building) the cached soil bed and pot.
const START_UP_SECONDS: f64 = 300.0;

struct Slurm;

impl Backend for Slurm {
    fn run(
        &self,
        dir: &BatchDir,
        requests: &[RunRequest],
        table: &dyn ResultsWriter,
        options: &BatchOptions,
        _executor: &Executor<'_>,
    ) -> Result<BatchReport, String> {
        // A task is another process: it runs the DEM executor, the only one it can be told of.
        drive(dir, requests, table, options)
    }
}

fn make() -> Box<dyn Backend> {
    Box::new(Slurm)
}

inventory::submit! {
    BackendSchema {
        name: NAME,
        summary: "a Slurm cluster: one `sbatch --array` job per batch, one task per run, followed with squeue",
        make,
    }
}

// ---------------------------------------------------------------------------------------
// Settings: the plan's [batch.slurm] table and the command line's flags.

/// The `[batch.slurm]` table of a plan.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSpec {
    /// Partition (`--partition`); default the cluster's.
    pub partition: Option<String>,
    /// Time limit of each task, in Slurm's form (`MINUTES`, `HH:MM:SS`, `D-HH:MM:SS`);
    /// default estimated from the scenario.
    pub time: Option<String>,
    /// Memory of each task (`--mem`: a number of megabytes, or with a K, M, G or T suffix).
    pub mem: Option<String>,
    /// Account charged (`--account`).
    pub account: Option<String>,
    /// Further sbatch options, one per line (`"--qos=long"` or `"#SBATCH --qos=long"`).
    #[serde(default)]
    pub sbatch: Vec<String>,
    /// Largest array of one job; a larger batch is split (default 1000).
    pub max_array: Option<usize>,
    /// Tasks of one array running at once (`--array=0-N%THROTTLE`); default no limit.
    pub throttle: Option<usize>,
    /// Times a run whose task left the queue without a result is submitted again (default 2).
    pub retries: Option<usize>,
}

impl SlurmSpec {
    /// Checks every value's form; errors name the key (`batch.slurm.<key>`).
    pub fn check(&self) -> Result<(), String> {
        let key = |k: &str, e: String| format!("key 'batch.slurm.{k}': {e}");
        if let Some(p) = &self.partition {
            parse_word(p).map_err(|e| key("partition", e))?;
        }
        if let Some(a) = &self.account {
            parse_word(a).map_err(|e| key("account", e))?;
        }
        if let Some(t) = &self.time {
            parse_time_limit(t).map_err(|e| key("time", e))?;
        }
        if let Some(m) = &self.mem {
            parse_memory(m).map_err(|e| key("mem", e))?;
        }
        for (i, line) in self.sbatch.iter().enumerate() {
            sbatch_line(line).map_err(|e| key(&format!("sbatch[{i}]"), e))?;
        }
        for (k, v) in [("max_array", self.max_array), ("throttle", self.throttle)] {
            if v == Some(0) {
                return Err(key(k, "expected at least 1, found 0".into()));
            }
        }
        Ok(())
    }
}

/// The Slurm flags of every batch command; each one overrides the plan's `[batch.slurm]`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SlurmArgs {
    /// Slurm partition of the tasks.
    #[arg(long, value_name = "NAME", value_parser = parse_word)]
    pub slurm_partition: Option<String>,
    /// Time limit of each task (MINUTES, HH:MM:SS, D-HH:MM:SS); default estimated from the
    /// scenario.
    #[arg(long, value_name = "TIME", value_parser = checked_time)]
    pub slurm_time: Option<String>,
    /// Memory of each task (sbatch --mem: 4000, 4G).
    #[arg(long, value_name = "SIZE", value_parser = checked_memory)]
    pub slurm_mem: Option<String>,
    /// Slurm account charged.
    #[arg(long, value_name = "NAME", value_parser = parse_word)]
    pub slurm_account: Option<String>,
    /// A further sbatch option (--qos=long); repeat for more.
    #[arg(long, value_name = "OPTION", value_parser = sbatch_line, allow_hyphen_values = true)]
    pub slurm_sbatch: Vec<String>,
    /// Largest array of one job (default 1000).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub slurm_max_array: Option<u64>,
    /// Tasks of an array running at once (default no limit).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub slurm_throttle: Option<u64>,
    /// Times a run whose task failed or timed out is submitted again (default 2).
    #[arg(long, value_name = "N")]
    pub slurm_retries: Option<usize>,
    /// Return once the jobs are queued; `dibble batch status DIR` follows them and
    /// `dibble batch collect DIR` finishes the command.
    #[arg(long)]
    pub no_wait: bool,
}

/// The settings a submission uses: the command line's over the plan's.
#[derive(Debug, Clone)]
struct Settings {
    partition: Option<String>,
    time: Option<String>,
    mem: Option<String>,
    account: Option<String>,
    sbatch: Vec<String>,
    max_array: usize,
    throttle: Option<usize>,
    retries: usize,
    no_wait: bool,
    threads_per_task: usize,
}

impl Settings {
    fn of(options: &BatchOptions, args: Option<&SlurmArgs>) -> Result<Self, String> {
        options.slurm.check()?;
        let plan = &options.slurm;
        let default = SlurmArgs::default();
        let cli = args.unwrap_or(&default);
        let mut sbatch = plan
            .sbatch
            .iter()
            .map(|l| sbatch_line(l))
            .collect::<Result<Vec<_>, _>>()?;
        sbatch.extend(cli.slurm_sbatch.iter().cloned());
        Ok(Self {
            partition: cli.slurm_partition.clone().or(plan.partition.clone()),
            time: cli.slurm_time.clone().or(plan.time.clone()),
            mem: cli.slurm_mem.clone().or(plan.mem.clone()),
            account: cli.slurm_account.clone().or(plan.account.clone()),
            sbatch,
            max_array: cli
                .slurm_max_array
                .map(|n| n as usize)
                .or(plan.max_array)
                .unwrap_or(DEFAULT_MAX_ARRAY),
            throttle: cli.slurm_throttle.map(|n| n as usize).or(plan.throttle),
            retries: cli
                .slurm_retries
                .or(plan.retries)
                .unwrap_or(DEFAULT_RETRIES),
            no_wait: cli.no_wait,
            threads_per_task: options.threads_per_run.max(1),
        })
    }
}

/// A partition or account name: one word.
fn parse_word(text: &str) -> Result<String, String> {
    if text.is_empty() || text.chars().any(|c| c.is_whitespace() || c == '#') {
        return Err(format!(
            "found \"{text}\", expected one word (no spaces or '#')"
        ));
    }
    Ok(text.to_string())
}

const TIME_FORMS: &str =
    "a Slurm time limit: MINUTES, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS";

/// Seconds of a Slurm time limit (`MINUTES`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`,
/// `D-HH:MM:SS`; `UNLIMITED`/`INFINITE` is `u64::MAX`).
pub fn parse_time_limit(text: &str) -> Result<u64, String> {
    let bad = || format!("found \"{text}\", expected {TIME_FORMS}");
    let t = text.trim();
    if t.eq_ignore_ascii_case("unlimited") || t.eq_ignore_ascii_case("infinite") {
        return Ok(u64::MAX);
    }
    let number = |s: &str| -> Result<u64, String> {
        if s.is_empty() || !s.chars().all(|c| c.is_ascii_digit()) {
            return Err(bad());
        }
        s.parse::<u64>().map_err(|_| bad())
    };
    let (days, rest) = match t.split_once('-') {
        Some((d, rest)) => (Some(number(d)?), rest),
        None => (None, t),
    };
    let parts = rest
        .split(':')
        .map(number)
        .collect::<Result<Vec<u64>, _>>()?;
    let seconds = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86400 + h * 3600,
        (Some(d), [h, m]) => d * 86400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if seconds == 0 {
        return Err(format!(
            "found \"{text}\", expected a time limit above zero"
        ));
    }
    Ok(seconds)
}

fn checked_time(text: &str) -> Result<String, String> {
    parse_time_limit(text).map(|_| text.trim().to_string())
}

/// Megabytes of an sbatch `--mem` value (a number, optionally with K, M, G or T).
pub fn parse_memory(text: &str) -> Result<u64, String> {
    let bad = || {
        format!("found \"{text}\", expected a memory size: megabytes, or a number with K, M, G or T (4000, 4G)")
    };
    let t = text.trim();
    let (digits, scale) = match t.chars().last().map(|c| c.to_ascii_uppercase()) {
        Some('K') => (&t[..t.len() - 1], 1.0 / 1024.0),
        Some('M') => (&t[..t.len() - 1], 1.0),
        Some('G') => (&t[..t.len() - 1], 1024.0),
        Some('T') => (&t[..t.len() - 1], 1024.0 * 1024.0),
        _ => (t, 1.0),
    };
    if digits.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) {
        return Err(bad());
    }
    let n: u64 = digits.parse().map_err(|_| bad())?;
    if n == 0 {
        return Err(bad());
    }
    Ok(((n as f64) * scale).ceil() as u64)
}

fn checked_memory(text: &str) -> Result<String, String> {
    parse_memory(text).map(|_| text.trim().to_string())
}

/// Options the driver sets itself: another value for one of them would break the task's
/// link to its run.
const MANAGED_OPTIONS: [&str; 8] = [
    "--array",
    "--job-name",
    "--output",
    "--error",
    "--chdir",
    "--cpus-per-task",
    "--parsable",
    "--dependency",
];

/// An extra sbatch option as its `#SBATCH` line.
fn sbatch_line(text: &str) -> Result<String, String> {
    let option = text.trim();
    let option = option
        .strip_prefix("#SBATCH")
        .map(str::trim)
        .unwrap_or(option);
    if option.contains('\n') || option.contains('\r') {
        return Err(format!("found {text:?}, expected one line"));
    }
    if !option.starts_with('-') {
        return Err(format!(
            "found \"{text}\", expected an sbatch option such as --qos=long"
        ));
    }
    let name = option.split(['=', ' ']).next().unwrap_or(option);
    let managed = |m: &str| {
        name == m
            || (m == "--array" && name == "-a")
            || (m == "--job-name" && name == "-J")
            || (m == "--output" && name == "-o")
            || (m == "--error" && name == "-e")
            || (m == "--chdir" && name == "-D")
            || (m == "--cpus-per-task" && name == "-c")
    };
    if let Some(m) = MANAGED_OPTIONS.iter().find(|m| managed(m)) {
        return Err(format!(
            "found \"{text}\": {m} is set by dibble for each submission (expected another option)"
        ));
    }
    Ok(format!("#SBATCH {option}"))
}

// ---------------------------------------------------------------------------------------
// The directory's Slurm files.

/// Where a batch directory keeps its Slurm files, with absolute paths (the tasks run
/// elsewhere, from the driver's working directory).
struct Layout {
    dir: BatchDir,
    /// `DIR/slurm`.
    slurm: PathBuf,
    /// The job name of this directory's submissions, which `squeue --name` selects by.
    job_name: String,
}

impl Layout {
    fn of(dir: &BatchDir) -> Result<Self, String> {
        let root = dir
            .root
            .canonicalize()
            .map_err(|e| format!("{}: {e}", dir.root.display()))?;
        let slurm = root.join("slurm");
        let job_name = format!("dibble-{}", &run_hash(&root.display().to_string())[..12]);
        Ok(Self {
            dir: BatchDir { root },
            slurm,
            job_name,
        })
    }

    /// Creates `slurm/logs`, before the first submission.
    fn create(&self) -> Result<(), String> {
        std::fs::create_dir_all(self.slurm.join("logs"))
            .map_err(|e| format!("{}: cannot create directory: {e}", self.slurm.display()))
    }

    fn state_path(&self) -> PathBuf {
        self.slurm.join("jobs.json")
    }

    fn scenario_path(&self, hash: &str) -> PathBuf {
        self.dir.runs().join(format!("{hash}.toml"))
    }

    fn stderr_path(&self, hash: &str) -> PathBuf {
        self.dir.runs().join(format!("{hash}.slurm.err"))
    }

    fn failed_path(&self, hash: &str) -> PathBuf {
        self.dir.failure_path(hash)
    }

    fn task_log(&self, job: &str, index: usize) -> PathBuf {
        self.slurm.join("logs").join(format!("{job}_{index}.err"))
    }
}

/// One run of a submission, as its task reads it from the manifest.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ManifestEntry {
    hash: String,
    label: String,
    group: String,
    overrides: BTreeMap<String, serde_json::Value>,
    /// The scenario's origin and directory, as the driver resolved it: relative paths in it
    /// (model, cache, mechanism files) are read from there, from the driver's working
    /// directory, which the task starts in.
    origin: String,
    base_dir: PathBuf,
}

impl ManifestEntry {
    fn of(request: &RunRequest) -> Self {
        Self {
            hash: request.resolved.hash.clone(),
            label: request.label.clone(),
            group: request.group.clone(),
            overrides: request.overrides.clone(),
            origin: request.resolved.scenario.origin.clone(),
            base_dir: request.resolved.scenario.base_dir.clone(),
        }
    }
}

const STATE_FORMAT: u32 = 1;

/// `slurm/jobs.json`: the jobs submitted for this directory.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    format: u32,
    /// The command that submitted them, which `dibble batch collect` runs again.
    command: Option<SubmittingCommand>,
    jobs: Vec<SubmittedJob>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SubmittingCommand {
    cwd: PathBuf,
    args: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SubmittedJob {
    /// The Slurm job id of the array.
    id: String,
    /// Its manifest, `slurm/tasks-<n>.json`.
    manifest: String,
    /// The run of each task index.
    hashes: Vec<String>,
}

impl State {
    fn load(layout: &Layout) -> Result<Self, String> {
        let path = layout.state_path();
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let state: State =
                    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
                if state.format != STATE_FORMAT {
                    return Err(format!(
                        "{}: format {}, expected {STATE_FORMAT}",
                        path.display(),
                        state.format
                    ));
                }
                Ok(state)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self {
                format: STATE_FORMAT,
                command: None,
                jobs: Vec::new(),
            }),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }

    fn save(&self, layout: &Layout) -> Result<(), String> {
        let json = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        crate::io::write_atomic(&layout.state_path(), json.as_bytes())
    }

    /// Each run's latest task: hash → (job id, index).
    fn latest_tasks(&self) -> BTreeMap<String, TaskId> {
        let mut latest = BTreeMap::new();
        for job in &self.jobs {
            for (index, hash) in job.hashes.iter().enumerate() {
                latest.insert(
                    hash.clone(),
                    TaskId {
                        job: job.id.clone(),
                        index,
                    },
                );
            }
        }
        latest
    }
}

/// One array task.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct TaskId {
    job: String,
    index: usize,
}

impl std::fmt::Display for TaskId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}_{}", self.job, self.index)
    }
}

/// The claim of one driver on a directory: `slurm/driver.lock`, removed when dropped.
struct DriverLock {
    path: PathBuf,
}

impl DriverLock {
    fn take(layout: &Layout) -> Result<Self, String> {
        let path = layout.slurm.join("driver.lock");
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
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    if lock_is_live(&text) {
                        let pid = text.split_whitespace().next().unwrap_or("?");
                        return Err(format!(
                            "{}: another dibble (process {pid}) is following this directory's Slurm jobs; \
                             wait for it to end (`dibble batch status {}` shows where they are)",
                            layout.dir.root.display(),
                            layout.dir.root.display()
                        ));
                    }
                    // Its driver is gone (or is writing it this instant: look again).
                    if !text.is_empty() {
                        let _ = std::fs::remove_file(&path);
                    } else {
                        std::thread::sleep(Duration::from_millis(50));
                        if std::fs::read_to_string(&path)
                            .unwrap_or_default()
                            .is_empty()
                        {
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                Err(e) => return Err(format!("{}: cannot create lock: {e}", path.display())),
            }
        }
        Err(format!("{}: cannot take the driver's lock", path.display()))
    }
}

impl Drop for DriverLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

// ---------------------------------------------------------------------------------------
// Slurm's commands.

/// What `squeue` says of this directory's tasks: each listed task's state.
#[derive(Debug, Default, Clone)]
struct QueueView {
    states: HashMap<TaskId, String>,
}

/// States of a task that has left the queue for good (`squeue --states=all` lists them for
/// a while after the end, `MinJobAge`); any other listed state is a task still queued,
/// running or ending.
const FINAL_STATES: [&str; 11] = [
    "BOOT_FAIL",
    "CANCELLED",
    "COMPLETED",
    "DEADLINE",
    "FAILED",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "PREEMPTED",
    "REVOKED",
    "SPECIAL_EXIT",
    "TIMEOUT",
];

impl QueueView {
    /// Whether `task` is still queued, running or ending.
    fn is_active(&self, task: &TaskId) -> bool {
        self.states
            .get(task)
            .is_some_and(|s| !FINAL_STATES.contains(&s.as_str()))
    }

    /// The state it was last seen in, if squeue still lists it.
    fn state(&self, task: &TaskId) -> Option<&str> {
        self.states.get(task).map(String::as_str)
    }
}

/// Parses `squeue --noheader --array --format=%i|%T`: one `JOB_INDEX|STATE` line per task;
/// a line of tasks not yet split off an array (`JOB_[4-9%2]|PENDING`) stands for each.
fn parse_squeue(text: &str) -> Result<QueueView, String> {
    let mut view = QueueView::default();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let bad = || format!("squeue: cannot read the line \"{line}\" (expected JOB_INDEX|STATE)");
        let (id, state) = line.split_once('|').ok_or_else(bad)?;
        let state = state.trim().to_string();
        // Not an array task (another job of the same name): not ours.
        let Some((job, index)) = id.split_once('_') else {
            continue;
        };
        let job = job.to_string();
        if let Some(ranges) = index.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            let ranges = ranges.split('%').next().unwrap_or_default();
            for part in ranges.split(',') {
                let (from, to) = part.split_once('-').unwrap_or((part, part));
                let (to, step) = to.split_once(':').unwrap_or((to, "1"));
                let parse = |s: &str| s.trim().parse::<usize>().map_err(|_| bad());
                let (from, to, step) = (parse(from)?, parse(to)?, parse(step)?.max(1));
                for index in (from..=to).step_by(step) {
                    view.states.insert(
                        TaskId {
                            job: job.clone(),
                            index,
                        },
                        state.clone(),
                    );
                }
            }
        } else {
            let index = index.trim().parse::<usize>().map_err(|_| bad())?;
            view.states.insert(TaskId { job, index }, state);
        }
    }
    Ok(view)
}

fn run_command(program: &str, args: &[&str]) -> Result<String, String> {
    let output = Command::new(program)
        .args(args)
        .output()
        .map_err(|e| format!("{program}: cannot run it (is Slurm installed here?): {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "{program} {}: {} ({})",
            args.join(" "),
            String::from_utf8_lossy(&output.stderr).trim(),
            output.status
        ));
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// This directory's tasks in the queue (those ended recently too, with their final state).
fn squeue(job_name: &str) -> Result<QueueView, String> {
    let text = run_command(
        "squeue",
        &[
            "--noheader",
            "--array",
            "--states=all",
            &format!("--name={job_name}"),
            "--format=%i|%T",
        ],
    )?;
    parse_squeue(&text)
}

/// The job id `sbatch --parsable` prints (`ID` or `ID;CLUSTER`).
fn parse_job_id(text: &str) -> Result<String, String> {
    let id = text.trim().split(';').next().unwrap_or_default().trim();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(format!(
            "sbatch: expected a job id, found \"{}\"",
            text.trim()
        ));
    }
    Ok(id.to_string())
}

// ---------------------------------------------------------------------------------------
// The script and the time limit.

/// What one `sbatch` script says.
#[derive(Debug, Clone)]
struct Submission {
    job_name: String,
    tasks: usize,
    throttle: Option<usize>,
    cpus_per_task: usize,
    /// Time limit in Slurm's form; none: the partition's default.
    time: Option<String>,
    partition: Option<String>,
    mem: Option<String>,
    account: Option<String>,
    /// Further `#SBATCH` lines.
    extra: Vec<String>,
    /// Slurm's stdout and stderr of each task: `DIR/slurm/logs/%A_%a.{out,err}`.
    logs: PathBuf,
    /// The driver's working directory, where the tasks start.
    workdir: PathBuf,
    /// The dibble binary.
    program: PathBuf,
    batch_dir: PathBuf,
    manifest: PathBuf,
    /// Jobs that must have ended before this one starts.
    after: Vec<String>,
}

/// Quotes `s` for a POSIX shell.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The sbatch script of a submission: its `#SBATCH` lines, then `dibble batch task`.
fn sbatch_script(s: &Submission) -> String {
    let mut lines = vec![
        "#!/bin/sh".to_string(),
        format!("#SBATCH --job-name={}", s.job_name),
        format!(
            "#SBATCH --array=0-{}{}",
            s.tasks.saturating_sub(1),
            s.throttle.map(|t| format!("%{t}")).unwrap_or_default()
        ),
        "#SBATCH --ntasks=1".to_string(),
        format!("#SBATCH --cpus-per-task={}", s.cpus_per_task),
        format!("#SBATCH --output={}", s.logs.join("%A_%a.out").display()),
        format!("#SBATCH --error={}", s.logs.join("%A_%a.err").display()),
        format!("#SBATCH --chdir={}", s.workdir.display()),
    ];
    if let Some(t) = &s.time {
        lines.push(format!("#SBATCH --time={t}"));
    }
    if let Some(p) = &s.partition {
        lines.push(format!("#SBATCH --partition={p}"));
    }
    if let Some(m) = &s.mem {
        lines.push(format!("#SBATCH --mem={m}"));
    }
    if let Some(a) = &s.account {
        lines.push(format!("#SBATCH --account={a}"));
    }
    if !s.after.is_empty() {
        lines.push(format!(
            "#SBATCH --dependency=afterany:{}",
            s.after.join(":")
        ));
    }
    lines.extend(s.extra.iter().cloned());
    lines.push("# One run of the batch: the manifest's entry at this task's index.".to_string());
    lines.push(format!(
        "exec {} batch task {} {} --threads {}",
        shell_quote(&s.program.display().to_string()),
        shell_quote(&s.batch_dir.display().to_string()),
        shell_quote(&s.manifest.display().to_string()),
        s.cpus_per_task
    ));
    lines.join("\n") + "\n"
}

/// A time limit, s: `particle_steps` at `rate` particle-steps per second, times the margin,
/// plus the start-up, in whole minutes.
fn time_limit_seconds(particle_steps: f64, rate: f64) -> u64 {
    let seconds = particle_steps / rate.max(1.0) * TIME_MARGIN + START_UP_SECONDS;
    ((seconds / 60.0).ceil() as u64).max(1) * 60
}

/// `seconds` in Slurm's form, `D-HH:MM:SS`.
fn slurm_time(seconds: u64) -> String {
    let (d, rest) = (seconds / 86400, seconds % 86400);
    format!(
        "{d}-{:02}:{:02}:{:02}",
        rest / 3600,
        (rest % 3600) / 60,
        rest % 60
    )
}

// ---------------------------------------------------------------------------------------
// The driver.

static LEFT_IN_QUEUE: Mutex<Option<String>> = Mutex::new(None);

/// What a `--no-wait` batch left in the queue, if one did: the command ends there, its
/// error (the analysis cannot go on) being this message, not a failure.
pub fn left_in_queue() -> Option<String> {
    LEFT_IN_QUEUE.lock().ok().and_then(|m| m.clone())
}

/// A run being followed: its task and how many times it was submitted.
#[derive(Debug, Clone)]
struct Followed {
    task: TaskId,
    attempts: usize,
    /// Submitted by an earlier command (its result is "from elsewhere").
    earlier: bool,
}

struct Driver<'a> {
    layout: Layout,
    settings: Settings,
    state: State,
    entries: HashMap<String, ManifestEntry>,
    followed: BTreeMap<String, Followed>,
    done: HashMap<String, Result<RunRecord, String>>,
    bar: ProgressBar,
    progress: bool,
    executed: usize,
    from_elsewhere: usize,
    /// The resolved scenario of each run, for the time estimate.
    scenarios: HashMap<String, &'a Scenario>,
}

impl Driver<'_> {
    fn say(&self, line: &str) {
        if self.progress {
            self.bar.println(line);
        } else {
            eprintln!("{line}");
        }
    }

    /// The time limit of a submission of `hashes`: the one given, else the estimate of the
    /// longest run.
    fn time_limit(&self, hashes: &[String]) -> (Option<String>, String) {
        if let Some(t) = &self.settings.time {
            return (Some(t.clone()), format!("time limit {t} (given)"));
        }
        let earlier = workload::earlier_records(&self.layout.dir);
        let mut longest: Option<u64> = None;
        let mut estimates: HashMap<&str, Option<u64>> = HashMap::new();
        for hash in hashes {
            let Some(scenario) = self.scenarios.get(hash) else {
                return (None, "time limit: the partition's default".into());
            };
            let estimate = *estimates.entry(&scenario.spec.name).or_insert_with(|| {
                workload::workload(scenario, &earlier, self.settings.threads_per_task)
                    .map(|w| time_limit_seconds(w.particle_steps, w.rate))
            });
            match estimate {
                Some(s) => longest = Some(longest.map_or(s, |l| l.max(s))),
                None => {
                    return (
                        None,
                        format!(
                            "time limit: the partition's default (the size of \"{}\" cannot be told before it runs, and no earlier run of it is here; --slurm-time sets one)",
                            scenario.spec.name
                        ),
                    )
                }
            }
        }
        match longest {
            Some(s) => (
                Some(slurm_time(s)),
                format!("time limit {} (estimated)", slurm_time(s)),
            ),
            None => (None, "time limit: the partition's default".into()),
        }
    }

    /// Submits `hashes` (their scenarios already in `runs/<hash>.toml`) as array jobs of at
    /// most `max_array` tasks, each submission's attempt count one more than before; with
    /// `after`, they start once those jobs have ended. Returns the job ids.
    fn submit(&mut self, hashes: &[String], after: &[String]) -> Result<Vec<String>, String> {
        let mut ids = Vec::new();
        let program = std::env::current_exe()
            .map_err(|e| format!("cannot tell where the dibble binary is: {e}"))?;
        let workdir = std::env::current_dir()
            .map_err(|e| format!("cannot tell the working directory: {e}"))?;
        for chunk in hashes.chunks(self.settings.max_array.max(1)) {
            let sequence = self.state.jobs.len();
            let manifest = self.layout.slurm.join(format!("tasks-{sequence}.json"));
            let script_path = self.layout.slurm.join(format!("tasks-{sequence}.sh"));
            let entries: Vec<&ManifestEntry> = chunk.iter().map(|h| &self.entries[h]).collect();
            let json = serde_json::to_string_pretty(&entries).map_err(|e| e.to_string())?;
            crate::io::write_atomic(&manifest, json.as_bytes())?;
            let (time, time_note) = self.time_limit(chunk);
            let submission = Submission {
                job_name: self.layout.job_name.clone(),
                tasks: chunk.len(),
                throttle: self.settings.throttle,
                cpus_per_task: self.settings.threads_per_task,
                time,
                partition: self.settings.partition.clone(),
                mem: self.settings.mem.clone(),
                account: self.settings.account.clone(),
                extra: self.settings.sbatch.clone(),
                logs: self.layout.slurm.join("logs"),
                workdir: workdir.clone(),
                program: program.clone(),
                batch_dir: self.layout.dir.root.clone(),
                manifest: manifest.clone(),
                after: after.to_vec(),
            };
            crate::io::write_atomic(&script_path, sbatch_script(&submission).as_bytes())?;
            let started = Instant::now();
            let script = script_path.display().to_string();
            let id = run_command("sbatch", &["--parsable", &script])
                .and_then(|out| parse_job_id(&out))
                .map_err(|e| format!("{e} (script {script})"))?;
            let seconds = started.elapsed().as_secs_f64();
            self.state.jobs.push(SubmittedJob {
                id: id.clone(),
                manifest: format!("tasks-{sequence}.json"),
                hashes: chunk.to_vec(),
            });
            self.state.save(&self.layout)?;
            for (index, hash) in chunk.iter().enumerate() {
                let attempts = self.followed.get(hash).map_or(0, |f| f.attempts) + 1;
                self.followed.insert(
                    hash.clone(),
                    Followed {
                        task: TaskId {
                            job: id.clone(),
                            index,
                        },
                        attempts,
                        earlier: false,
                    },
                );
            }
            let plural = |n: usize| if n == 1 { "" } else { "s" };
            let throttle = self
                .settings
                .throttle
                .map(|t| format!(" ({t} at a time)"))
                .unwrap_or_default();
            let after_note = if after.is_empty() {
                String::new()
            } else {
                format!(
                    " to start after job{} {}",
                    plural(after.len()),
                    after.join(", ")
                )
            };
            let (tasks, cpus) = (chunk.len(), self.settings.threads_per_task);
            self.say(&format!(
                "slurm: submitted job {id}: {tasks} task{}{throttle}{after_note}, {cpus} CPU{} each, {time_note} (sbatch took {seconds:.2} s)",
                plural(tasks),
                plural(cpus),
            ));
            ids.push(id);
        }
        Ok(ids)
    }

    /// Looks at the queue once: finished runs are taken in, runs whose task left without
    /// a result are noted (stderr kept) and returned for a retry, or given up. Returns
    /// whether anything changed.
    fn look(&mut self, queue: &QueueView) -> Result<(bool, Vec<String>), String> {
        let mut changed = false;
        let mut retry = Vec::new();
        let hashes: Vec<String> = self.followed.keys().cloned().collect();
        for hash in hashes {
            let f = self.followed[&hash].clone();
            if let Some(record) = self.layout.dir.read_record(&hash) {
                self.followed.remove(&hash);
                if f.earlier {
                    self.from_elsewhere += 1;
                } else {
                    self.executed += 1;
                }
                let label = &self.entries[&hash].label;
                self.bar
                    .set_message(format!("run {label}: {:.0} s", record.wall_seconds));
                self.bar.inc(1);
                self.done.insert(hash, Ok(record));
                changed = true;
                continue;
            }
            if queue.is_active(&f.task) {
                continue;
            }
            // The task left the queue without a result.
            self.followed.remove(&hash);
            changed = true;
            let how = queue
                .state(&f.task)
                .map(|s| s.to_string())
                .unwrap_or_else(|| "left the queue".into());
            let stderr = self.keep_stderr(&hash, &f, &how);
            let label = self.entries[&hash].label.clone();
            let failed = std::fs::read_to_string(self.layout.failed_path(&hash)).ok();
            if let Some(reason) = failed {
                // It failed for a reason another attempt would meet again.
                self.bar.inc(1);
                self.done.insert(
                    hash.clone(),
                    Err(format!(
                        "run {label}: {} (task {}; stderr in {})",
                        reason.trim(),
                        f.task,
                        self.layout.stderr_path(&hash).display()
                    )),
                );
            } else if f.attempts <= self.settings.retries {
                self.say(&format!(
                    "slurm: run {label}: task {} ended without a result ({how}); submitting it again (attempt {} of {})",
                    f.task,
                    f.attempts + 1,
                    self.settings.retries + 1
                ));
                self.followed.insert(hash.clone(), f);
                retry.push(hash);
            } else {
                self.bar.inc(1);
                self.done.insert(
                    hash.clone(),
                    Err(format!(
                        "run {label}: task {} ended without a result ({how}) after {} attempt{}; its stderr ({}) ends:\n{stderr}",
                        f.task,
                        f.attempts,
                        if f.attempts == 1 { "" } else { "s" },
                        self.layout.stderr_path(&hash).display()
                    )),
                );
            }
        }
        Ok((changed, retry))
    }

    /// Appends the task's stderr to `runs/<hash>.slurm.err`; returns its last lines, quoted.
    fn keep_stderr(&self, hash: &str, f: &Followed, how: &str) -> String {
        let log = task_stderr(&self.layout, &f.task);
        let path = self.layout.stderr_path(hash);
        let mut text = std::fs::read_to_string(&path).unwrap_or_default();
        text.push_str(&format!(
            "== task {} (attempt {}): {how}\n{log}",
            f.task, f.attempts
        ));
        if !text.ends_with('\n') {
            text.push('\n');
        }
        let _ = crate::io::write_atomic(&path, text.as_bytes());
        quote_tail(&log, STDERR_LINES)
    }

    fn cancel(&self) -> Result<(), String> {
        let jobs: BTreeSet<&str> = self
            .followed
            .values()
            .map(|f| f.task.job.as_str())
            .collect();
        if jobs.is_empty() {
            return Ok(());
        }
        let jobs: Vec<&str> = jobs.into_iter().collect();
        run_command("scancel", &jobs)?;
        self.say(&format!(
            "slurm: cancelled job{} {}; the finished runs are kept, the cancelled ones go on from their checkpoints when the command runs again",
            if jobs.len() == 1 { "" } else { "s" },
            jobs.join(", ")
        ));
        Ok(())
    }
}

/// What a task wrote to stderr (Slurm's own messages among it: a cancellation, a time
/// limit), or why there is nothing.
fn task_stderr(layout: &Layout, task: &TaskId) -> String {
    match std::fs::read_to_string(layout.task_log(&task.job, task.index)) {
        Ok(text) if !text.trim().is_empty() => text,
        Ok(_) => "(its stderr is empty)\n".into(),
        Err(_) => "(no stderr: the task never started)\n".into(),
    }
}

/// `hashes` split into the first of each group (by `group_of`) and the others, in order.
fn first_of_each_group(
    hashes: &[String],
    group_of: &HashMap<String, String>,
) -> (Vec<String>, Vec<String>) {
    let mut groups = BTreeSet::new();
    let (first, rest): (Vec<&String>, Vec<&String>) = hashes
        .iter()
        .partition(|h| groups.insert(group_of.get(*h).cloned().unwrap_or_default()));
    (
        first.into_iter().cloned().collect(),
        rest.into_iter().cloned().collect(),
    )
}

/// The last `n` lines of `text`, indented for a report.
fn quote_tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let from = lines.len().saturating_sub(n);
    lines[from..]
        .iter()
        .map(|l| format!("    | {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The arguments of this process without `--no-wait`: what `dibble batch collect` runs.
fn this_command() -> Result<SubmittingCommand, String> {
    Ok(SubmittingCommand {
        cwd: std::env::current_dir()
            .map_err(|e| format!("cannot tell the working directory: {e}"))?,
        args: std::env::args()
            .skip(1)
            .filter(|a| a != "--no-wait")
            .collect(),
    })
}

/// Sleeps `interval`, waking early on an interrupt.
fn sleep_unless_interrupted(interval: Duration, control: &RunControl) {
    let until = Instant::now() + interval;
    while Instant::now() < until && !control.interrupted() {
        std::thread::sleep(Duration::from_millis(100).min(until - Instant::now()));
    }
}

fn drive(
    dir: &BatchDir,
    requests: &[RunRequest],
    table: &dyn ResultsWriter,
    options: &BatchOptions,
) -> Result<BatchReport, String> {
    let settings = Settings::of(options, super::engine::command_line().map(|c| &c.slurm))?;
    // One run per hash; those on disk are cache hits.
    let mut cache_hits = 0;
    let mut done: HashMap<String, Result<RunRecord, String>> = HashMap::new();
    let mut missing: Vec<&RunRequest> = Vec::new();
    let mut seen: BTreeSet<&str> = BTreeSet::new();
    for r in requests {
        let hash = r.resolved.hash.as_str();
        if !seen.insert(hash) {
            cache_hits += 1;
            continue;
        }
        match dir.read_record(hash) {
            Some(record) => {
                cache_hits += 1;
                done.insert(hash.to_string(), Ok(record));
            }
            None => missing.push(r),
        }
    }
    let finish = |done: &HashMap<String, Result<RunRecord, String>>,
                  executed,
                  from_elsewhere,
                  interrupted| {
        table.write_results(dir)?;
        Ok(BatchReport {
            results: requests
                .iter()
                .map(|r| {
                    done.get(&r.resolved.hash)
                        .cloned()
                        .unwrap_or_else(|| Err(format!("run {}: not run", r.label)))
                })
                .collect(),
            executed,
            cache_hits,
            from_elsewhere,
            interrupted,
        })
    };
    if missing.is_empty() {
        return finish(&done, 0, 0, false);
    }

    let layout = Layout::of(dir)?;
    layout.create()?;
    let _lock = DriverLock::take(&layout)?;
    let mut state = State::load(&layout)?;
    let queue = squeue(&layout.job_name)?;
    // Runs whose tasks an earlier command submitted and that are still queued or running
    // are followed, not submitted again.
    let mut followed = BTreeMap::new();
    for (hash, task) in state.latest_tasks() {
        if queue.is_active(&task) {
            followed.insert(
                hash,
                Followed {
                    task,
                    attempts: 1,
                    earlier: true,
                },
            );
        }
    }
    let entries: HashMap<String, ManifestEntry> = missing
        .iter()
        .map(|r| (r.resolved.hash.clone(), ManifestEntry::of(r)))
        .collect();
    let scenarios = missing
        .iter()
        .map(|r| (r.resolved.hash.clone(), &r.resolved.scenario))
        .collect();
    let group_of: HashMap<String, String> = missing
        .iter()
        .map(|r| (r.resolved.hash.clone(), r.group.clone()))
        .collect();
    let to_submit: Vec<String> = missing
        .iter()
        .map(|r| r.resolved.hash.clone())
        .filter(|h| !followed.contains_key(h))
        .collect();
    for r in &missing {
        let hash = &r.resolved.hash;
        if to_submit.contains(hash) {
            crate::io::write_atomic(&layout.scenario_path(hash), r.resolved.text.as_bytes())?;
            // A failure of an earlier command is tried again, as a local batch would.
            let _ = std::fs::remove_file(layout.failed_path(hash));
        }
    }
    // Runs another command's tasks are on whose manifests this command did not write.
    followed.retain(|h, _| entries.contains_key(h));
    state.command = Some(this_command()?);

    let bar = super::runner::runs_bar(options.progress, missing.len(), "runs on Slurm")?;
    let mut driver = Driver {
        layout,
        settings,
        state,
        entries,
        followed,
        done,
        bar,
        progress: options.progress,
        executed: 0,
        from_elsewhere: 0,
        scenarios,
    };
    if !driver.followed.is_empty() {
        driver.say(&format!(
            "slurm: {} runs already queued by an earlier command are followed, not submitted again",
            driver.followed.len()
        ));
    }
    // As a local batch holds the others until its first run has set up, for the soil bed
    // and pot it builds to be cached before they start (one run per replicate group, whose
    // seeds decide them), a batch with no earlier run of its scenario here goes in two
    // jobs: one run per group, then the rest once those ended (`afterany`: they start even
    // if one failed; a task cannot tell the scheduler that its set-up is done).
    let earlier_run = std::fs::read_dir(dir.runs())
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".json")
                .and_then(|h| dir.read_record(h))
                .is_some_and(|r| {
                    missing
                        .iter()
                        .any(|m| m.resolved.scenario.spec.name == r.scenario)
                })
        });
    let (first, rest) = if earlier_run {
        (to_submit, Vec::new())
    } else {
        first_of_each_group(&to_submit, &group_of)
    };
    let first_jobs = driver.submit(&first, &[])?;
    if !rest.is_empty() {
        driver.submit(&rest, &first_jobs)?;
    }
    if driver.settings.no_wait {
        let root = driver.layout.dir.root.display().to_string();
        let message = format!(
            "{} runs queued on Slurm ({} finished already); `dibble batch status {root}` shows where they are, `dibble batch collect {root}` waits for them and finishes this command",
            driver.followed.len(),
            cache_hits
        );
        driver.bar.finish_and_clear();
        table.write_results(dir)?;
        if let Ok(mut m) = LEFT_IN_QUEUE.lock() {
            *m = Some(message.clone());
        }
        return Err(message);
    }

    let mut interval = POLL_FIRST;
    let mut squeue_failures = 0;
    let mut interrupted = false;
    while !driver.followed.is_empty() {
        if options.control.interrupted() {
            driver.cancel()?;
            interrupted = true;
            break;
        }
        sleep_unless_interrupted(interval, &options.control);
        if options.control.interrupted() {
            continue;
        }
        let queue = match squeue(&driver.layout.job_name) {
            Ok(q) => {
                squeue_failures = 0;
                q
            }
            Err(e) => {
                squeue_failures += 1;
                if squeue_failures >= SQUEUE_FAILURES {
                    return Err(format!(
                        "{e}; the jobs stay queued: run the command again (or `dibble batch collect {}`) to follow them",
                        driver.layout.dir.root.display()
                    ));
                }
                interval = (interval * 2).min(POLL_LONGEST);
                continue;
            }
        };
        let (changed, retry) = driver.look(&queue)?;
        if !retry.is_empty() {
            driver.submit(&retry, &[])?;
        }
        if changed {
            table.write_results(dir)?;
            interval = POLL_FIRST;
        } else {
            interval = (interval.mul_f64(1.5)).min(POLL_LONGEST);
        }
        let running = driver
            .followed
            .values()
            .filter(|f| queue.state(&f.task) == Some("RUNNING"))
            .count();
        driver.bar.set_message(format!(
            "{running} running, {} queued",
            driver.followed.len() - running
        ));
    }
    driver.bar.finish_and_clear();
    let failures: Vec<&String> = driver
        .done
        .values()
        .filter_map(|r| r.as_ref().err())
        .collect();
    if !failures.is_empty() {
        driver.say(&format!(
            "slurm: {} run{} failed:\n  {}",
            failures.len(),
            if failures.len() == 1 { "" } else { "s" },
            failures
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n  ")
        ));
    }
    let (executed, from_elsewhere) = (driver.executed, driver.from_elsewhere);
    finish(&driver.done, executed, from_elsewhere, interrupted)
}

// ---------------------------------------------------------------------------------------
// The task, status and collect.

/// One task of an array: runs the manifest's entry at `index` (else `SLURM_ARRAY_TASK_ID`)
/// into `dir` on `threads` threads, exactly as the local backend runs it, and returns what
/// to print. A run another process holds is waited for; one that fails for a reason a
/// retry would meet again leaves `runs/<hash>.failed`.
pub fn run_task(
    dir: &Path,
    manifest: &Path,
    index: Option<usize>,
    threads: usize,
    control: &RunControl,
) -> Result<String, RunError> {
    let index = match index {
        Some(i) => i,
        None => {
            let text = std::env::var("SLURM_ARRAY_TASK_ID").map_err(|_| {
                "batch task: no --index and no SLURM_ARRAY_TASK_ID (it runs as a task of a Slurm array)"
                    .to_string()
            })?;
            text.trim().parse().map_err(|_| {
                format!("SLURM_ARRAY_TASK_ID: found \"{text}\", expected a task index")
            })?
        }
    };
    let text = std::fs::read_to_string(manifest)
        .map_err(|e| format!("{}: cannot read the manifest: {e}", manifest.display()))?;
    let entries: Vec<ManifestEntry> =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", manifest.display()))?;
    let entry = entries.get(index).ok_or_else(|| {
        format!(
            "{}: no task {index} (it has {} tasks)",
            manifest.display(),
            entries.len()
        )
    })?;
    let dir = BatchDir {
        root: dir.to_path_buf(),
    };
    let scenario_path = dir.runs().join(format!("{}.toml", entry.hash));
    let resolved_text = std::fs::read_to_string(&scenario_path).map_err(|e| {
        format!(
            "{}: cannot read the run's scenario: {e}",
            scenario_path.display()
        )
    })?;
    if run_hash(&resolved_text) != entry.hash {
        return Err(format!(
            "{}: its text is not the run {} the batch submitted (it changed since)",
            scenario_path.display(),
            entry.hash
        )
        .into());
    }
    let scenario = Scenario::from_str(&resolved_text, &entry.origin, &entry.base_dir, None)?;
    let request = RunRequest {
        label: entry.label.clone(),
        group: entry.group.clone(),
        overrides: entry.overrides.clone(),
        resolved: ResolvedScenario {
            text: resolved_text,
            hash: entry.hash.clone(),
            scenario,
        },
    };
    let hash = &entry.hash;
    let lock = loop {
        if dir.read_record(hash).is_some() {
            return Ok(format!("run {}: already finished", request.label));
        }
        match claim(&dir, hash)? {
            Claim::Mine(lock) => break lock,
            // Another process (a local batch on this node) is running it: its record will do.
            Claim::HeldElsewhere => std::thread::sleep(Duration::from_secs(2)),
        }
    };
    if dir.read_record(hash).is_some() {
        return Ok(format!("run {}: already finished", request.label));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| format!("cannot start a thread pool: {e}"))?;
    let result =
        pool.install(|| run_and_record(&dir, &request, control, &super::runner::dem_executor));
    drop(lock);
    // A failure that would recur is kept in `runs/<hash>.failed` by `run_and_record`.
    result.map(|record| {
        format!(
            "run {}: {} particles, {} steps in {:.1} s; record {}",
            request.label,
            record.particles,
            record.steps,
            record.wall_seconds,
            dir.record_path(hash).display()
        )
    })
}

/// What `dibble batch status DIR` prints: the directory's Slurm jobs and each run's state.
pub fn status(dir: &Path) -> Result<String, String> {
    let dir = BatchDir {
        root: dir.to_path_buf(),
    };
    if !dir.runs().is_dir() {
        return Err(format!(
            "{}: not a batch directory (no runs/)",
            dir.root.display()
        ));
    }
    let layout = Layout::of(&dir)?;
    let state = State::load(&layout)?;
    if state.jobs.is_empty() {
        return Ok(format!(
            "{}: no Slurm jobs were submitted for this directory\n",
            dir.root.display()
        ));
    }
    let queue = squeue(&layout.job_name)?;
    let latest = state.latest_tasks();
    let (mut finished, mut running, mut queued) = (0, 0, 0);
    let mut failed = Vec::new();
    for (hash, task) in &latest {
        if dir.read_record(hash).is_some() {
            finished += 1;
        } else if queue.is_active(task) {
            if queue.state(task) == Some("RUNNING") {
                running += 1;
            } else {
                queued += 1;
            }
        } else {
            let how = queue.state(task).unwrap_or("left the queue");
            let log = task_stderr(&layout, task);
            failed.push(format!(
                "  {hash} (task {task}, {how}):\n{}",
                quote_tail(&log, STDERR_LINES)
            ));
        }
    }
    let driver = std::fs::read_to_string(layout.slurm.join("driver.lock"))
        .ok()
        .filter(|t| lock_is_live(t))
        .map(|t| {
            format!(
                "a dibble (process {}) is following them",
                t.split_whitespace().next().unwrap_or("?")
            )
        })
        .unwrap_or_else(|| "no dibble is following them".into());
    let mut out = format!(
        "{}: {} runs submitted in {} job{} ({}); {driver}\n  finished {finished}, running {running}, queued {queued}, ended without a result {}\n",
        dir.root.display(),
        latest.len(),
        state.jobs.len(),
        if state.jobs.len() == 1 { "" } else { "s" },
        state.jobs.iter().map(|j| j.id.as_str()).collect::<Vec<_>>().join(", "),
        failed.len()
    );
    if !failed.is_empty() {
        out.push_str("ended without a result (submitted again by the command or by `dibble batch collect`):\n");
        out.push_str(&failed.join("\n"));
        out.push('\n');
    }
    Ok(out)
}

/// `dibble batch collect DIR`: runs again the command that submitted the directory's jobs
/// (without `--no-wait`), in its working directory, which follows the queued tasks (no run
/// submitted twice), submits again what failed, then tabulates and analyses as it would
/// have. Returns the command's exit status.
pub fn collect(dir: &Path) -> Result<std::process::ExitStatus, String> {
    let dir = BatchDir {
        root: dir.to_path_buf(),
    };
    let layout = Layout::of(&dir)?;
    let state = State::load(&layout)?;
    let command = state.command.ok_or_else(|| {
        format!(
            "{}: no command submitted Slurm jobs here ({} is missing or names none)",
            dir.root.display(),
            layout.state_path().display()
        )
    })?;
    let program = std::env::current_exe()
        .map_err(|e| format!("cannot tell where the dibble binary is: {e}"))?;
    eprintln!(
        "collect: running `dibble {}` in {}",
        command.args.join(" "),
        command.cwd.display()
    );
    Command::new(program)
        .args(&command.args)
        .current_dir(&command.cwd)
        .status()
        .map_err(|e| format!("cannot run dibble again: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn submission() -> Submission {
        Submission {
            job_name: "dibble-0123456789ab".into(),
            tasks: 15,
            throttle: Some(4),
            cpus_per_task: 2,
            time: Some("0-00:12:00".into()),
            partition: Some("short".into()),
            mem: Some("2G".into()),
            account: None,
            extra: vec![sbatch_line("--qos=quick").unwrap()],
            logs: "/data/study/slurm/logs".into(),
            workdir: "/home/me/project".into(),
            program: "/opt/dibble/bin/dibble".into(),
            batch_dir: "/data/study".into(),
            manifest: "/data/study/slurm/tasks-0.json".into(),
            after: Vec::new(),
        }
    }

    #[test]
    fn script_names_the_array_the_resources_and_the_task() {
        let script = sbatch_script(&submission());
        let lines: Vec<&str> = script.lines().collect();
        assert_eq!(lines[0], "#!/bin/sh");
        for expected in [
            "#SBATCH --job-name=dibble-0123456789ab",
            "#SBATCH --array=0-14%4",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --output=/data/study/slurm/logs/%A_%a.out",
            "#SBATCH --error=/data/study/slurm/logs/%A_%a.err",
            "#SBATCH --chdir=/home/me/project",
            "#SBATCH --time=0-00:12:00",
            "#SBATCH --partition=short",
            "#SBATCH --mem=2G",
            "#SBATCH --qos=quick",
            "exec '/opt/dibble/bin/dibble' batch task '/data/study' '/data/study/slurm/tasks-0.json' --threads 2",
        ] {
            assert!(lines.contains(&expected), "{expected} missing from\n{script}");
        }
        assert!(!script.contains("--account"));
        assert!(!script.contains("--dependency"));
        // Every option comes before the first command, as sbatch reads them.
        let first_command = lines.iter().position(|l| l.starts_with("exec")).unwrap();
        assert!(lines[first_command + 1..]
            .iter()
            .all(|l| !l.starts_with("#SBATCH")));
    }

    #[test]
    fn script_without_throttle_or_time_leaves_them_to_slurm() {
        let mut s = submission();
        s.throttle = None;
        s.time = None;
        s.tasks = 1;
        s.program = "/tmp/it's here/dibble".into();
        s.after = vec!["41".into(), "42".into()];
        let script = sbatch_script(&s);
        assert!(script.contains("#SBATCH --array=0-0\n"));
        assert!(script.contains("#SBATCH --dependency=afterany:41:42\n"));
        assert!(!script.contains("--time"));
        assert!(script.contains(r"exec '/tmp/it'\''s here/dibble'"));
    }

    #[test]
    fn squeue_lines_are_read_per_task() {
        let view = parse_squeue(
            "12_0|COMPLETED\n12_1|RUNNING\n12_2|CANCELLED\n12_[3-5,8%2]|PENDING\n13|RUNNING\n\n14_[0-6:3]|PENDING\n",
        )
        .unwrap();
        let t = |job: &str, index| TaskId {
            job: job.into(),
            index,
        };
        assert!(!view.is_active(&t("12", 0)));
        assert!(view.is_active(&t("12", 1)));
        assert_eq!(view.state(&t("12", 2)), Some("CANCELLED"));
        assert!(!view.is_active(&t("12", 2)));
        for i in [3, 4, 5, 8] {
            assert!(view.is_active(&t("12", i)), "12_{i}");
        }
        assert!(!view.is_active(&t("12", 6)));
        assert!(!view.is_active(&t("12", 9)));
        for i in [0, 3, 6] {
            assert!(view.is_active(&t("14", i)), "14_{i}");
        }
        assert!(!view.is_active(&t("14", 1)));
        // A task squeue no longer lists has left the queue.
        assert!(!view.is_active(&t("99", 0)));
        assert!(parse_squeue("garbage").is_err());
        assert!(parse_squeue("12_x|RUNNING").is_err());
    }

    #[test]
    fn first_wave_is_one_run_per_group() {
        let hashes: Vec<String> = ["a", "b", "c", "d", "e"].map(String::from).to_vec();
        let group_of: HashMap<String, String> =
            [("a", "0"), ("b", "0"), ("c", "1"), ("d", "1"), ("e", "2")]
                .map(|(h, g)| (h.to_string(), g.to_string()))
                .into_iter()
                .collect();
        let (first, rest) = first_of_each_group(&hashes, &group_of);
        assert_eq!(first, ["a", "c", "e"]);
        assert_eq!(rest, ["b", "d"]);
    }

    #[test]
    fn job_ids_of_sbatch_parsable() {
        assert_eq!(parse_job_id("4321\n").unwrap(), "4321");
        assert_eq!(parse_job_id("4321;cluster\n").unwrap(), "4321");
        assert!(parse_job_id("Submitted batch job 4321").is_err());
        assert!(parse_job_id("").is_err());
    }

    #[test]
    fn time_limits_in_slurm_forms() {
        assert_eq!(parse_time_limit("30").unwrap(), 1800);
        assert_eq!(parse_time_limit("30:15").unwrap(), 1815);
        assert_eq!(parse_time_limit("2:00:00").unwrap(), 7200);
        assert_eq!(parse_time_limit("1-12").unwrap(), 86400 + 12 * 3600);
        assert_eq!(parse_time_limit("1-00:30").unwrap(), 86400 + 1800);
        assert_eq!(parse_time_limit("2-01:02:03").unwrap(), 2 * 86400 + 3723);
        assert_eq!(parse_time_limit("UNLIMITED").unwrap(), u64::MAX);
        for bad in ["", "1h", "1:2:3:4", "-5", "1-", "0", "a:b"] {
            let e = parse_time_limit(bad).unwrap_err();
            assert!(e.contains("expected a"), "{bad}: {e}");
        }
        assert_eq!(slurm_time(3723), "0-01:02:03");
        assert_eq!(slurm_time(2 * 86400 + 60), "2-00:01:00");
    }

    #[test]
    fn time_estimate_is_the_run_time_with_margin_and_start_up_in_minutes() {
        // 1e9 particle-steps at 1e6 per second: 1000 s, ×3 + 300 s = 3300 s = 55 min.
        assert_eq!(time_limit_seconds(1e9, 1e6), 3300);
        // Rounded up to a whole minute.
        assert_eq!(time_limit_seconds(1e6, 1e6), 360);
        assert_eq!(time_limit_seconds(0.0, 1e6), 300);
    }

    #[test]
    fn memory_and_extra_lines_are_checked() {
        assert_eq!(parse_memory("4000").unwrap(), 4000);
        assert_eq!(parse_memory("4G").unwrap(), 4096);
        assert_eq!(parse_memory("512m").unwrap(), 512);
        for bad in ["", "4GB", "G", "-1", "0"] {
            assert!(parse_memory(bad).is_err(), "{bad}");
        }
        assert_eq!(sbatch_line("--qos=long").unwrap(), "#SBATCH --qos=long");
        assert_eq!(
            sbatch_line("#SBATCH --constraint=avx2").unwrap(),
            "#SBATCH --constraint=avx2"
        );
        assert!(sbatch_line("qos=long").is_err());
        assert!(sbatch_line("--qos=a\n--x").is_err());
        let e = sbatch_line("--array=0-3").unwrap_err();
        assert!(e.contains("set by dibble"), "{e}");
        assert!(sbatch_line("-J name").is_err());
        assert!(parse_word("two words").is_err());
    }

    #[test]
    fn plan_table_errors_name_the_key() {
        let spec: SlurmSpec = toml::from_str("time = \"1h\"").unwrap();
        let e = spec.check().unwrap_err();
        assert!(e.starts_with("key 'batch.slurm.time': found \"1h\""), "{e}");
        let spec: SlurmSpec = toml::from_str("sbatch = [\"--qos=a\", \"--error=x\"]").unwrap();
        let e = spec.check().unwrap_err();
        assert!(e.starts_with("key 'batch.slurm.sbatch[1]'"), "{e}");
        let e = toml::from_str::<SlurmSpec>("partion = \"x\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `partion`"), "{e}");
    }
}
