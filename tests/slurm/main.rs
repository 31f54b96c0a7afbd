//! The Slurm backend on a real cluster: a small calibration (a Box–Behnken design of three
//! pot–soil factors, 14 short drops on the reduced bed with a coarse pot, then the
//! verification run) submitted as a job array gives results.csv and the analysis equal,
//! byte for byte, to the same calibration run locally; a task cancelled mid-run
//! (`scancel` of one array index) is detected and submitted again, and goes on from its
//! checkpoint; a second invocation re-runs nothing; `--no-wait` returns at once and
//! `dibble batch collect` finishes the command.
//!
//! It needs a cluster: it runs when `DIBBLE_SLURM=1`, as `.ci/run` sets it once
//! `.ci/slurm-up.sh` has brought up the one-node cluster of this machine; otherwise it says
//! it is skipped and passes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dibble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dibble"))
}

/// The shipped plan of this test (scenarios/calibration-slurm-small.toml), its scenario made
/// absolute and its bed and pot cached in `cache`, for a run from a temporary directory.
fn calibration(cache: &Path) -> String {
    let scenarios = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let plan = std::fs::read_to_string(scenarios.join("calibration-slurm-small.toml")).unwrap();
    let scenario = format!(
        "scenario = {:?}",
        scenarios.join("drop-350mm.toml").display().to_string()
    );
    let cache = format!(
        "[fixed]\n\"drop.cache_dir\" = {:?}\n",
        cache.display().to_string()
    );
    assert!(plan.contains("scenario = \"drop-350mm.toml\"") && plan.contains("[fixed]\n"));
    plan.replacen("scenario = \"drop-350mm.toml\"", &scenario, 1)
        .replacen("[fixed]\n", &cache, 1)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn check(output: &Output, what: &str) {
    assert!(
        output.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        output.status,
        text(&output.stdout),
        text(&output.stderr)
    );
}

fn calibrate(dir: &Path, out: &str, extra: &[&str]) -> (Output, f64) {
    let started = Instant::now();
    let output = dibble()
        .current_dir(dir)
        .args(["calibrate", "cal.toml", "--out", out])
        .args(extra)
        .output()
        .unwrap();
    (output, started.elapsed().as_secs_f64())
}

fn same_files(a: &Path, b: &Path) {
    for file in ["results.csv", "analysis.json", "design.csv"] {
        let (x, y) = (
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
        );
        assert!(
            x == y,
            "{file} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// The first array task of `job_name` squeue shows running, once one is.
fn running_task(job_name: &str, deadline: Instant) -> Option<String> {
    while Instant::now() < deadline {
        let out = Command::new("squeue")
            .args([
                "--noheader",
                "--array",
                &format!("--name={job_name}"),
                "--states=RUNNING",
                "--format=%i",
            ])
            .output()
            .ok()?;
        if let Some(task) = text(&out.stdout)
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty())
        {
            return Some(task.to_string());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    None
}

/// The job name the driver gives the submissions of `out`: read back from its script.
fn job_name(out: &Path, deadline: Instant) -> String {
    let script = out.join("slurm/tasks-0.sh");
    while Instant::now() < deadline {
        if let Ok(text) = std::fs::read_to_string(&script) {
            if let Some(name) = text
                .lines()
                .find_map(|l| l.strip_prefix("#SBATCH --job-name="))
            {
                return name.to_string();
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("{} was not written", script.display());
}

#[test]
fn calibration_on_slurm_equals_local_survives_a_cancelled_task_and_reruns_nothing() {
    if std::env::var("DIBBLE_SLURM").as_deref() != Ok("1") {
        eprintln!(
            "skipped: no Slurm cluster (DIBBLE_SLURM=1 runs it; .ci/run brings one up with .ci/slurm-up.sh)"
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("dibble-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("cal.toml"), calibration(&dir.join("cache"))).unwrap();

    // The same plan on this machine (the command line's engine over the plan's): it also
    // builds the cached bed and pot that the tasks then read.
    let (local, local_s) = calibrate(&dir, "local", &["--engine", "local"]);
    check(&local, "the local calibration");
    // Again, now that the bed and pot are cached, for the wall time to compare with Slurm's.
    let (local_again, local_cached_s) = calibrate(&dir, "local-cached", &["--engine", "local"]);
    check(&local_again, "the second local calibration");

    // Through Slurm (the plan's backend), one running task cancelled on the way.
    let started = Instant::now();
    let driver = dibble()
        .current_dir(&dir)
        .args(["calibrate", "cal.toml", "--out", "slurm"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let name = job_name(&dir.join("slurm"), deadline);
    let cancelled = running_task(&name, deadline).expect("a task of the array runs");
    let scancel = Command::new("scancel").arg(&cancelled).output().unwrap();
    check(&scancel, "scancel");
    let output = driver.wait_with_output().unwrap();
    let slurm_s = started.elapsed().as_secs_f64();
    check(&output, "the calibration on Slurm");
    let stderr = text(&output.stderr);
    assert!(
        stderr.contains(&format!(
            "task {cancelled} ended without a result (CANCELLED); submitting it again"
        )),
        "the cancelled task {cancelled} was not submitted again:\n{stderr}"
    );
    same_files(&dir.join("local"), &dir.join("slurm"));
    // Its stderr, Slurm's note of the cancellation among it, is kept beside the run.
    let kept: Vec<String> = std::fs::read_dir(dir.join("slurm/runs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".slurm.err"))
        .collect();
    assert_eq!(kept.len(), 1, "{kept:?}");
    let err = std::fs::read_to_string(dir.join("slurm/runs").join(&kept[0])).unwrap();
    assert!(err.contains("CANCELLED"), "{err}");

    // A second invocation finds every run and submits nothing.
    let (again, again_s) = calibrate(&dir, "slurm", &[]);
    check(&again, "the repeated calibration");
    assert!(
        text(&again.stdout).contains("15 runs (0 run now, 15 from the cache)"),
        "{}",
        text(&again.stdout)
    );
    assert!(
        !text(&again.stderr).contains("submitted job"),
        "{}",
        text(&again.stderr)
    );
    same_files(&dir.join("local"), &dir.join("slurm"));

    // --no-wait: queued, followed by `batch status`, finished by `batch collect`.
    let (queued, queued_s) = calibrate(&dir, "slurm-later", &["--no-wait"]);
    check(&queued, "the calibration with --no-wait");
    assert!(
        text(&queued.stdout).contains("runs queued on Slurm"),
        "{}",
        text(&queued.stdout)
    );
    let status = dibble()
        .args(["batch", "status"])
        .arg(dir.join("slurm-later"))
        .output()
        .unwrap();
    check(&status, "batch status");
    assert!(
        text(&status.stdout).contains("14 runs submitted in 2 jobs"),
        "{}",
        text(&status.stdout)
    );
    let collect = dibble()
        .args(["batch", "collect"])
        .arg(dir.join("slurm-later"))
        .output()
        .unwrap();
    check(&collect, "batch collect");
    assert!(
        text(&collect.stdout).contains("verification run"),
        "{}",
        text(&collect.stdout)
    );
    same_files(&dir.join("local"), &dir.join("slurm-later"));

    let sbatch = dibble::results::cluster::sbatch_seconds(&stderr);
    eprintln!(
        "figures: local {local_s:.1} s (with the bed and pot builds), {local_cached_s:.1} s cached; \
         Slurm {slurm_s:.1} s with one task cancelled and submitted again ({:+.2} s per task over local for 15 tasks); \
         sbatch calls {sbatch:?} s; second invocation {again_s:.2} s; --no-wait {queued_s:.2} s",
        (slurm_s - local_cached_s) / 15.0
    );
    let _ = std::fs::remove_dir_all(&dir);
}
