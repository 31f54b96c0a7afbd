//! The `dibble study` command: its arguments and the entry point the binary calls, which
//! returns the text to print (or the error, an interrupt told apart so that the binary exits
//! with 130).

use clap::Args;
use std::path::PathBuf;

use super::flow::{plan_text, run_study, StudyOptions};
use crate::run::{RunControl, RunError};

/// Arguments of `study`: a grid or list of runs over scenario fields, from one file.
#[derive(Debug, Clone, Args)]
pub struct StudyArgs {
    /// Study file (TOML): base scenario, `[grid]` or `[[point]]` tables, replicates, responses, plots.
    pub study: PathBuf,
    /// Output directory of the study (default `out/<study name>`); runs already in it are not
    /// re-run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// DEM runs at a time (default: cores / threads per run).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Worker threads of each run (default 1).
    #[arg(long, visible_alias = "threads-per-run")]
    pub threads: Option<usize>,
    /// Draw no progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Check the file and list the runs (with their cache state) without running any.
    #[arg(long)]
    pub plan: bool,
}

/// Runs `study` with the DEM and returns the summary (or, with `--plan`, the run list);
/// `control` is handed to every run. Failed runs make it an error after the outputs of the
/// others are written; an interrupt is [`RunError::BatchInterrupted`].
pub fn run_study_command(
    args: &StudyArgs,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    for (flag, value) in [("--jobs", args.jobs), ("--threads", args.threads)] {
        if value == Some(0) {
            return Err(format!("{flag}: expected at least 1").into());
        }
    }
    if args.plan {
        return Ok(plan_text(&args.study, args.out.as_deref())?);
    }
    let outcome = run_study(
        &args.study,
        &StudyOptions {
            out: args.out.clone(),
            jobs: args.jobs,
            threads_per_run: args.threads,
            progress: progress && !args.no_progress,
            control: control.clone(),
        },
        &crate::batch::runner::dem_executor,
    )
    .map_err(|e| match e {
        RunError::Failed(m) if control.interrupted() => RunError::BatchInterrupted(m),
        other => other,
    })?;
    if !outcome.failures.is_empty() {
        print!("{}", outcome.summary);
        return Err(RunError::Failed(format!(
            "{} of {} runs of the study failed (listed above)",
            outcome.failures.len(),
            outcome.runs_requested
        )));
    }
    Ok(outcome.summary)
}
