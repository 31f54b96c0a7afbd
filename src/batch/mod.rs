//! The run machinery every command that asks for many runs shares (calibrations, studies,
//! sweeps such as the drop series, comparisons with measurements):
//! - [`overrides`]: a value written by dotted path into the resolved scenario (scenario and
//!   model in one TOML text), whose hash keys the cache;
//! - [`runner`]: the batch runner — resolved scenarios run in parallel, each result one
//!   atomic `runs/<hash>.json`, a repeated or interrupted batch re-running nothing it
//!   already has, and runs interrupted mid-way resumed from their checkpoints;
//! - [`backend`]: what executes the runs, registered by name; [`local`] (this machine's
//!   cores) is the default, [`slurm`] submits them to a cluster as job arrays; [`engine`]
//!   is the command line's choice of one;
//! - [`workload`]: how long a run will take, told before it runs (time limits, longest
//!   first);
//! - [`results`]: the results table (`results.csv`) regenerated from the run files;
//! - [`replicates`]: the seeds that make the replicates of a point differ physically;
//! - [`settings`]: the `[fixed]` and `[batch]` tables of a plan of runs;
//! - [`data`]: the checked reader of tables of runs and factor levels.

#![warn(missing_docs)]

pub mod backend;
pub mod data;
pub mod engine;
pub mod local;
pub mod overrides;
pub mod replicates;
pub mod results;
pub mod runner;
pub mod settings;
pub mod slurm;
pub mod workload;
