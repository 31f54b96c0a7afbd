//! The tables every plan of many runs shares (a calibration file, a study plan): `[fixed]`,
//! settings written into every run by path, and `[batch]`, how the runs are spread over the
//! cores (or a cluster, `[batch.slurm]`) and whether they keep ParaView frames.

use super::overrides::{BaseScenario, Override, TargetPath};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The `[batch]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchSpec {
    /// Runs at a time (default: cores / threads_per_run).
    pub jobs: Option<usize>,
    /// Worker threads of each run (default 1).
    pub threads_per_run: Option<usize>,
    /// The backend that executes the runs, by registered name (default `local`, this
    /// machine; `slurm`, a cluster; see [`super::backend`]). `engine` is the same key, as
    /// the command line's `--engine` names it.
    #[serde(alias = "engine")]
    pub backend: Option<String>,
    /// Settings of the `slurm` backend: partition, time limit, memory, account, extra
    /// sbatch lines, array cap and throttle, retries.
    pub slurm: Option<super::slurm::SlurmSpec>,
    /// Keep the ParaView frames of every run (default false: `output.frame_interval = 0`).
    #[serde(default)]
    pub frames: bool,
}

impl BatchSpec {
    /// Checks what can be checked before any run: the backend is a registered one and the
    /// Slurm settings are well formed. `at` names the plan file.
    pub fn check(&self, at: &str) -> Result<(), String> {
        if let Some(name) = &self.backend {
            super::backend::backend(name).map_err(|e| format!("{at}: {e}"))?;
        }
        if let Some(slurm) = &self.slurm {
            slurm.check().map_err(|e| format!("{at}: {e}"))?;
        }
        Ok(())
    }
}

/// Flattens a `[fixed]`-style table into path overrides: nested tables become dotted paths
/// (`[fixed.drop] height = 0.2` and `"drop.height" = 0.2` are the same setting).
pub fn flatten_table(
    table: &toml::Table,
    prefix: &str,
    out: &mut Vec<Override>,
) -> Result<(), String> {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(sub) => flatten_table(sub, &path, out)?,
            other => out.push(Override {
                path: TargetPath::parse(&path)?,
                value: other.clone(),
            }),
        }
    }
    Ok(())
}

/// The settings of every run of a batch: the `[fixed]` table, then — a batch of many runs
/// would otherwise write thousands of frames nobody opens — no ParaView frames unless
/// `frames` is set or `[fixed]` sets `output.frame_interval` itself.
pub fn fixed_settings(fixed: &toml::Table, frames: bool) -> Result<Vec<Override>, String> {
    let mut settings = Vec::new();
    flatten_table(fixed, "", &mut settings)?;
    if !frames
        && !settings
            .iter()
            .any(|o| o.path.as_str() == "output.frame_interval")
    {
        settings.push(Override {
            path: TargetPath::parse("output.frame_interval").expect("valid path"),
            value: toml::Value::Float(0.0),
        });
    }
    Ok(settings)
}

/// The base scenario of a plan of runs (a calibration file, a study plan): the file
/// `scenario` names, relative to `base_dir`, with the `[fixed]` settings written in (no
/// frames unless `[batch] frames`), after checking the `[batch]` table. `origin` names the
/// plan file in errors. Returns the scenario's path and the base.
pub fn plan_base(
    origin: &str,
    base_dir: &Path,
    scenario: &str,
    fixed: &toml::Table,
    batch: &BatchSpec,
) -> Result<(PathBuf, BaseScenario), String> {
    batch.check(origin)?;
    let err = |key: &str, msg: String| format!("{origin}: key '{key}': {msg}");
    let scenario_path = base_dir.join(scenario);
    let raw_base =
        BaseScenario::load(&scenario_path).map_err(|e| format!("{origin}: key 'scenario': {e}"))?;
    let fixed = fixed_settings(fixed, batch.frames).map_err(|e| err("fixed", e))?;
    let base = raw_base
        .with_overrides(&fixed)
        .map_err(|e| err("fixed", e.to_string()))?;
    Ok((scenario_path, base))
}
