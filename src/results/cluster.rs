//! The results document's Slurm section: the figures of the one-node test, measured anew at
//! each `dibble results` when a Slurm controller answers on this machine. The calibration
//! the plan names (`[cluster] calibration`, the plan of tests/slurm) is run as a user runs
//! it, `dibble calibrate PLAN --engine local` twice (the first may build the bed and pot) and
//! then `--engine slurm`, each into a fresh directory: the section gives their wall times,
//! the overhead per task of going through Slurm, what each `sbatch` call took, and whether
//! the local and Slurm runs wrote the same results byte for byte. Without a controller the
//! section says so, and how to bring one up.

use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The `[cluster]` table of the results plan.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterPlan {
    /// The calibration plan run locally and through Slurm, relative to the results plan.
    pub calibration: String,
}

/// The files a calibration writes that must not depend on where its runs ran.
const SAME_FILES: [&str; 3] = ["results.csv", "analysis.json", "design.csv"];

/// One `dibble calibrate` of the plan, timed.
struct Timed {
    seconds: f64,
    stderr: String,
}

fn calibrate(program: &Path, plan: &Path, out: &Path, engine: &str) -> Result<Timed, String> {
    // A fresh directory each time: the batch cache would otherwise re-run nothing.
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    let started = Instant::now();
    let output = Command::new(program)
        .arg("calibrate")
        .arg(plan)
        .arg("--out")
        .arg(out)
        .args(["--engine", engine])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", program.display()))?;
    let seconds = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    if !output.status.success() {
        let tail: Vec<&str> = stderr.lines().rev().take(8).collect();
        return Err(format!(
            "dibble calibrate {} --engine {engine} failed ({}): {}",
            plan.display(),
            output.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
        ));
    }
    Ok(Timed { seconds, stderr })
}

/// The node list of the controller that answers here (`sinfo`), or why none does.
fn controller() -> Result<String, String> {
    let output = Command::new("sinfo")
        .args(["-h", "-o", "%N %c %T"])
        .output()
        .map_err(|e| format!("`sinfo` cannot be run ({e})"))?;
    let text = String::from_utf8_lossy(&output.stdout).trim().to_string();
    if !output.status.success() || text.is_empty() {
        return Err(format!(
            "`sinfo` answers no node ({})",
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    let version = Command::new("sinfo")
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    Ok(format!(
        "{version}; node, CPUs, state: {}",
        text.replace('\n', "; ")
    ))
}

/// The seconds each `sbatch` call took, as the driver reports them on its stderr.
pub fn sbatch_seconds(stderr: &str) -> Vec<f64> {
    stderr
        .lines()
        .filter_map(|l| l.split("(sbatch took ").nth(1))
        .filter_map(|rest| rest.split(' ').next()?.parse().ok())
        .collect()
}

/// The tasks the driver submitted, as its lines say (`submitted job ID: N tasks`).
fn tasks_submitted(stderr: &str) -> usize {
    stderr
        .lines()
        .filter_map(|l| l.split("submitted job ").nth(1))
        .filter_map(|rest| {
            rest.split(": ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse::<usize>()
                .ok()
        })
        .sum()
}

/// The section, measured now (a few minutes), or saying why it could not be.
pub fn section(plan_dir: &Path, cluster: &ClusterPlan, out: &Path) -> String {
    let plan = plan_dir.join(&cluster.calibration);
    let mut text = String::from("## Slurm: the one-node test\n\n");
    let shown = format!("scenarios/{}", cluster.calibration);
    let node = match controller() {
        Ok(node) => node,
        Err(why) => {
            let _ = writeln!(
                text,
                "Not measured this time: no Slurm controller answers on this machine ({why}). \
                 `.ci/slurm-up.sh` brings up a one-node cluster of it; then `dibble results` \
                 measures this section (the calibration `{shown}` run locally and through Slurm).\n"
            );
            return text;
        }
    };
    match measure(&plan, &out.join("cluster")) {
        Ok(m) => {
            let _ = writeln!(
                text,
                "The calibration `{shown}` ({} distinct runs) run by `dibble calibrate` on this machine \
                 and then through the Slurm controller that answers here ({node}), each into a \
                 fresh directory, measured while this document was made.\n",
                m.tasks
            );
            text.push_str("| | wall time |\n|---|---|\n");
            let _ = writeln!(
                text,
                "| `--engine local`, first (building the bed and pot if not cached) | {:.1} s |",
                m.local_first
            );
            let _ = writeln!(text, "| `--engine local` | {:.1} s |", m.local);
            let _ = writeln!(text, "| `--engine slurm` | {:.1} s |\n", m.slurm);
            let mean = m.sbatch.iter().sum::<f64>() / m.sbatch.len().max(1) as f64;
            let _ = writeln!(
                text,
                "Going through Slurm cost {:+.2} s per task over the local run ({} tasks, the \
                 same two at a time). The driver made {} `sbatch` call(s), {:.3} s each on \
                 average (one array job per batch: the design, then the verification run). \
                 `results.csv`, `analysis.json` and `design.csv` of the two are {}.\n",
                (m.slurm - m.local) / m.tasks.max(1) as f64,
                m.tasks,
                m.sbatch.len(),
                mean,
                if m.differ.is_empty() {
                    "identical, byte for byte".to_string()
                } else {
                    format!("NOT identical ({} differ)", m.differ.join(", "))
                }
            );
        }
        Err(e) => {
            let _ = writeln!(text, "The measurement failed: {e}\n");
        }
    }
    text
}

struct Measured {
    local_first: f64,
    local: f64,
    slurm: f64,
    tasks: usize,
    sbatch: Vec<f64>,
    /// The files that differ between the local and the Slurm run.
    differ: Vec<String>,
}

fn measure(plan: &Path, dir: &Path) -> Result<Measured, String> {
    let mut program: PathBuf = std::env::current_exe()
        .map_err(|e| format!("cannot tell where the dibble binary is: {e}"))?;
    // Rebuilt while this ran, the binary Linux names is the replaced one's: run its successor.
    if let Some(live) = program.to_str().and_then(|p| p.strip_suffix(" (deleted)")) {
        program = PathBuf::from(live);
    }
    let first = calibrate(&program, plan, &dir.join("local-first"), "local")?;
    let local = calibrate(&program, plan, &dir.join("local"), "local")?;
    let slurm = calibrate(&program, plan, &dir.join("slurm"), "slurm")?;
    let differ = SAME_FILES
        .iter()
        .filter(|f| {
            std::fs::read(dir.join("local").join(f)).ok()
                != std::fs::read(dir.join("slurm").join(f)).ok()
        })
        .map(|f| f.to_string())
        .collect();
    Ok(Measured {
        local_first: first.seconds,
        local: local.seconds,
        slurm: slurm.seconds,
        tasks: tasks_submitted(&slurm.stderr),
        sbatch: sbatch_seconds(&slurm.stderr),
        differ,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn sbatch_times_are_read_from_the_driver_lines() {
        let stderr = "slurm: submitted job 12: 14 tasks, 1 CPU each, time limit 5:12 (estimated) (sbatch took 0.02 s)\n\
                      other line\n\
                      slurm: submitted job 13: 1 task, after job 12, 1 CPU each (sbatch took 0.015 s)\n";
        assert_eq!(super::sbatch_seconds(stderr), vec![0.02, 0.015]);
        assert_eq!(super::tasks_submitted(stderr), 15);
    }
}
