//! The engine a command's batches run on, as its command line says: `--engine NAME` (a
//! registered backend, [`super::backend`]) and the Slurm flags ([`super::slurm::SlurmArgs`]),
//! taking precedence over the plan's `[batch]` table.
//!
//! The binary sets them once, before the command runs ([`set_command_line`]): a command may
//! run several batches (a calibration's design, then its verification run; a diagnosis's
//! rounds), from flows that know nothing of engines, and every one of them runs on the
//! engine its command line named.

use clap::Args;
use std::sync::OnceLock;

/// The engine flags every batch command takes.
#[derive(Debug, Clone, Default, Args)]
pub struct EngineArgs {
    /// What runs the batch: `local` (this machine's cores) or `slurm` (one `sbatch --array`
    /// job per batch); default the plan's `[batch] backend`, else local.
    #[arg(long, value_name = "NAME", value_parser = parse_engine)]
    pub engine: Option<String>,
    /// Slurm settings (with `--engine slurm` or `[batch] backend = "slurm"`).
    #[command(flatten)]
    pub slurm: super::slurm::SlurmArgs,
}

fn parse_engine(name: &str) -> Result<String, String> {
    let known: Vec<&str> = super::backend::backends().iter().map(|b| b.name).collect();
    if known.contains(&name) {
        Ok(name.to_string())
    } else {
        Err(format!("expected one of: {}", known.join(", ")))
    }
}

static COMMAND_LINE: OnceLock<EngineArgs> = OnceLock::new();

/// Records the command line's engine flags for every batch of this process (the first call
/// wins).
pub fn set_command_line(args: EngineArgs) {
    let _ = COMMAND_LINE.set(args);
}

/// The command line's engine flags, if the binary set them.
pub fn command_line() -> Option<&'static EngineArgs> {
    COMMAND_LINE.get()
}

/// The backend a batch runs on: the command line's `--engine`, else `planned` (the plan's
/// `[batch] backend` or the default).
pub fn backend_name(planned: &str) -> String {
    command_line()
        .and_then(|c| c.engine.clone())
        .unwrap_or_else(|| planned.to_string())
}
