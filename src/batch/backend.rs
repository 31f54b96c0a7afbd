//! Batch backends: what actually executes the runs of a batch. The batch runner
//! ([`super::runner::run_batch`]) decides what must run (one run per resolved-scenario hash,
//! none already on disk) and hands the rest to the backend a plan names (`[batch] backend =
//! "..."`, default `local`). A backend is one file that registers itself by submitting a
//! [`BackendSchema`]; nothing else names it.

use super::results::ResultsWriter;
use super::runner::{BatchDir, BatchOptions, BatchReport, Executor, RunRequest};

/// Executes the runs of a batch and reports each one's record.
pub trait Backend {
    /// Runs `requests` into `dir` (a run's outputs in `runs/<hash>/`, its record in
    /// `runs/<hash>.json`), skipping those whose record is present, regenerating `table`
    /// after each finished run; `options.control` interrupts it.
    fn run(
        &self,
        dir: &BatchDir,
        requests: &[RunRequest],
        table: &dyn ResultsWriter,
        options: &BatchOptions,
        executor: &Executor<'_>,
    ) -> Result<BatchReport, String>;
}

/// The registration of a backend.
pub struct BackendSchema {
    /// The name a plan gives in `[batch] backend`.
    pub name: &'static str,
    /// One line on where and how it runs.
    pub summary: &'static str,
    /// Makes the backend.
    pub make: fn() -> Box<dyn Backend>,
}

inventory::collect!(BackendSchema);

/// Every registered backend, by name.
pub fn backends() -> Vec<&'static BackendSchema> {
    let mut all: Vec<&BackendSchema> = inventory::iter::<BackendSchema>.into_iter().collect();
    all.sort_by_key(|b| b.name);
    all
}

/// The backend registered as `name`.
pub fn backend(name: &str) -> Result<Box<dyn Backend>, String> {
    backends()
        .into_iter()
        .find(|b| b.name == name)
        .map(|b| (b.make)())
        .ok_or_else(|| {
            format!(
                "key 'batch.backend': unknown backend \"{name}\", expected one of: {}",
                backends()
                    .iter()
                    .map(|b| b.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
}
