//! The `local` batch backend: the runs of a batch on this machine's cores, `jobs` at a time,
//! each in a thread pool of its own.
//!
//! - The longest runs start first ([`super::workload`]), so that the batch does not end
//!   with one core busy on a long run while the others wait.
//! - The first run goes alone until it has set up, so that the soil bed and pot it builds
//!   are cached before the others start (unless every scenario of the batch has run in its
//!   directory before, and so built them); after that, of the runs that share a `group` (the
//!   replicate seeds, which decide the pot and bed built), one sets up before its siblings
//!   start, for the same reason. A run that never says its set-up is done
//!   ([`RunControl::on_set_up`]) holds the others until it ends.
//! - A run that fails for a reason another attempt would meet again (bad input, an
//!   unstable run) is reported on stderr at once and leaves its reason in
//!   `runs/<hash>.failed`; the batch goes on, and a later batch tries it again.
//! - A run in progress holds `runs/<hash>.lock` (process id and start time). Another batch
//!   on the same directory skips a run whose lock belongs to a live process and waits for
//!   its result; a lock left by a process that died is taken over.

use super::backend::{Backend, BackendSchema};
use super::results::ResultsWriter;
use super::runner::{
    run_and_record, BatchDir, BatchOptions, BatchReport, Executor, RunRecord, RunRequest,
};
use super::workload;
use crate::run::{RunControl, RunError, SetUpHook};
use crate::scenario::Scenario;
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// The name this backend registers under.
pub const NAME: &str = "local";

struct Local;

impl Backend for Local {
    fn run(
        &self,
        dir: &BatchDir,
        requests: &[RunRequest],
        table: &dyn ResultsWriter,
        options: &BatchOptions,
        executor: &Executor<'_>,
    ) -> Result<BatchReport, String> {
        run_here(dir, requests, table, options, executor)
    }
}

fn make() -> Box<dyn Backend> {
    Box::new(Local)
}

inventory::submit! {
    BackendSchema {
        name: NAME,
        summary: "this machine: `jobs` runs at a time, each on `threads_per_run` threads",
        make,
    }
}

/// A claim on a run: `runs/<hash>.lock`, removed when dropped.
pub(crate) struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

pub(crate) enum Claim {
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

/// What a lock file holds: this process's id and start time.
pub(crate) fn lock_text() -> String {
    let pid = std::process::id();
    format!(
        "{pid} {}\n",
        process_start(pid).unwrap_or_else(|| "?".into())
    )
}

/// True when the lock text names a live process (the same pid with the same start time).
pub(crate) fn lock_is_live(text: &str) -> bool {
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

/// Claims the run `hash` of `dir` for this process, unless a live process holds it.
pub(crate) fn claim(dir: &BatchDir, hash: &str) -> Result<Claim, String> {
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

    /// A run of `group` has built (and cached) what its siblings reuse.
    fn set_up(&mut self, group: &str) {
        self.first_done = true;
        self.groups_done.insert(group.to_string());
    }

    fn finish(&mut self, group: &str) {
        self.set_up(group);
        self.running -= 1;
        if let Some(n) = self.in_flight.get_mut(group) {
            *n -= 1;
        }
    }
}

/// Runs `requests` on this machine (see the module docs), regenerating `table` as
/// results.csv after every finished run.
fn run_here(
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
    let earlier = workload::earlier_records(dir);
    let scenarios: Vec<&Scenario> = to_run
        .iter()
        .map(|&u| &requests[unique[u]].resolved.scenario)
        .collect();
    let order = workload::longest_first(&scenarios, &earlier, options.threads_per_run);
    let built_before = scenarios
        .iter()
        .all(|s| earlier.iter().any(|r| r.scenario == s.spec.name));

    let bar =
        super::runner::runs_bar(options.progress && !to_run.is_empty(), to_run.len(), "runs")?;

    // Shared with the runs' set-up hooks, which outlive no run but must be 'static.
    let scheduler = Arc::new((
        Mutex::new(Queue {
            pending: order.iter().map(|&k| to_run[k]).collect(),
            in_flight: HashMap::new(),
            running: 0,
            groups_done: BTreeSet::new(),
            first_done: built_before,
            deferred: Vec::new(),
        }),
        Condvar::new(),
    ));
    let (queue, wake) = (&scheduler.0, &scheduler.1);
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
        let control = RunControl {
            on_set_up: Some(set_up_hook(&scheduler, &groups[u])),
            ..options.control.clone()
        };
        let result = pool.install(|| run_and_record(dir, request, &control, executor));
        if matches!(
            result,
            Err(RunError::Interrupted { .. } | RunError::StoppedInSetup(_))
        ) {
            *interrupted.lock().expect("flag") = true;
        }
        // Said at once (the report comes only at the batch's end); `run_and_record` kept
        // the reason beside the run.
        if let Err(e @ (RunError::Failed(_) | RunError::Unstable(_))) = &result {
            bar.suspend(|| {
                eprintln!(
                    "run {} failed (kept in {}): {e}",
                    request.label,
                    dir.failure_path(hash).display()
                )
            });
        }
        let record = result.map_err(|e| format!("run {}: {e}", request.label));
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

/// The hook by which a run of `group` lets its siblings (and, the first time, every other
/// run) start once it has set up.
fn set_up_hook(scheduler: &Arc<(Mutex<Queue>, Condvar)>, group: &str) -> SetUpHook {
    let scheduler = Arc::clone(scheduler);
    let group = group.to_string();
    SetUpHook(Arc::new(move || {
        let (queue, wake) = &*scheduler;
        queue.lock().expect("queue").set_up(&group);
        wake.notify_all();
    }))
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
