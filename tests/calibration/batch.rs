//! The batch runner and both calibration flows, driven by a synthetic executor whose
//! "observables" are known functions of the overridden parameters: resuming, the cache,
//! locks, failures, and the recovery of known parameters by the response surfaces and by
//! Nelder–Mead.

use dibble::batch::overrides::{BaseScenario, Override, ResolvedScenario, TargetPath};
use dibble::batch::results::{ResultRow, ResultsTable};
use dibble::batch::runner::{run_batch, BatchDir, BatchOptions, RunOutput, RunRequest};
use dibble::calibrate::flow::{run_calibration, CalibrateOptions};
use dibble::run::{RunControl, RunError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn scenarios() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-batch-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Soil–soil parameters of a resolved settle scenario.
fn soil(resolved: &ResolvedScenario, key: &str) -> f64 {
    let t = &resolved.scenario.model.interaction[0];
    match &t[key] {
        toml::Value::Float(x) => *x,
        toml::Value::Integer(i) => *i as f64,
        other => panic!("{key}: {other:?}"),
    }
}

/// A synthetic experiment: y1 and y2 are smooth functions of e, μ and μ_r, with a small
/// seed-dependent scatter standing in for packing noise.
fn synthetic(
    resolved: &ResolvedScenario,
    _out: &Path,
    _control: &RunControl,
) -> Result<RunOutput, RunError> {
    let e = soil(resolved, "restitution");
    let mu = soil(resolved, "static_friction");
    let mr = soil(resolved, "rolling_friction");
    let noise = 1e-3 * (resolved.scenario.spec.seed % 7) as f64;
    let mut observables = serde_json::Map::new();
    let y1 = 10.0 * e + 4.0 * mu - 3.0 * mr + 2.0 * (e - 0.45).powi(2) + noise;
    let y2 = 5.0 * e * mu + 6.0 * mr + noise;
    if !(y1.is_finite() && y2.is_finite()) {
        return Err("not finite".into());
    }
    observables.insert("y1".into(), serde_json::json!(y1));
    observables.insert("y2".into(), serde_json::json!(y2));
    observables.insert("label".into(), serde_json::json!("not a number"));
    Ok(RunOutput {
        observables,
        particles: 1,
        steps: 1,
        simulated_time_s: 0.0,
    })
}

fn settle_base() -> BaseScenario {
    BaseScenario::load(&scenarios().join("settle-soil-bed.toml")).unwrap()
}

fn request(base: &BaseScenario, label: &str, e: f64) -> RunRequest {
    let o = Override::number(
        TargetPath::parse("interaction.soil/soil.restitution").unwrap(),
        e,
    );
    let resolved = base.resolve(&[o]).unwrap();
    RunRequest {
        label: label.into(),
        group: "g".into(),
        overrides: BTreeMap::new(),
        resolved,
    }
}

fn table_of(requests: &[RunRequest]) -> ResultsTable {
    ResultsTable {
        factors: vec!["e".into()],
        responses: vec!["y1".into()],
        rows: requests
            .iter()
            .map(|r| ResultRow {
                label: r.label.clone(),
                replicate: 0,
                coded: vec![0.0],
                actual: vec![soil(&r.resolved, "restitution")],
                hash: r.resolved.hash.clone(),
            })
            .collect(),
    }
}

#[test]
fn batch_runs_once_resumes_and_retries_failures() {
    let root = scratch("resume");
    let dir = BatchDir::create(&root).unwrap();
    let base = settle_base();
    let requests: Vec<RunRequest> = [0.2, 0.3, 0.4, 0.3, 0.5]
        .iter()
        .enumerate()
        .map(|(i, e)| request(&base, &(i + 1).to_string(), *e))
        .collect();
    let table = table_of(&requests);
    let calls = AtomicUsize::new(0);
    let failing =
        |r: &ResolvedScenario, out: &Path, control: &RunControl| -> Result<RunOutput, RunError> {
            calls.fetch_add(1, Ordering::SeqCst);
            if soil(r, "restitution") == 0.5 {
                return Err("diverged".into());
            }
            synthetic(r, out, control)
        };
    let options = BatchOptions::new(Some(2), Some(1), false);
    let first = run_batch(&dir, &requests, &table, &options, &failing).unwrap();
    assert_eq!(first.executed, 4, "the repeated point runs once");
    assert_eq!(first.cache_hits, 1);
    assert_eq!(calls.load(Ordering::SeqCst), 4);
    assert!(first.results[4].as_ref().unwrap_err().contains("diverged"));
    let failure = dir.failure_path(&requests[4].resolved.hash);
    assert!(
        std::fs::read_to_string(&failure)
            .unwrap()
            .contains("diverged"),
        "the reason is kept beside the run"
    );
    let e = first.records().unwrap_err();
    assert!(
        e.contains("1 of 5 runs failed") && e.contains("run 5"),
        "{e}"
    );
    for r in &requests[..4] {
        assert!(root
            .join("runs")
            .join(format!("{}.json", r.resolved.hash))
            .exists());
    }
    let csv = std::fs::read_to_string(root.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines.len(),
        1 + 4,
        "header and the four rows whose runs exist:\n{csv}"
    );
    assert!(
        lines[0].starts_with("run,replicate,hash,e_coded,e,y1,y2"),
        "{}",
        lines[0]
    );
    assert!(
        !lines[0].contains("label"),
        "non-numeric observables stay out"
    );

    // A restart runs only what is missing: the failed run.
    let second = run_batch(&dir, &requests, &table, &options, &synthetic).unwrap();
    assert_eq!(second.executed, 1);
    assert!(
        !failure.exists(),
        "a run that succeeds leaves no failure behind"
    );
    assert_eq!(second.cache_hits, 4);
    let records = second.records().unwrap();
    assert_eq!(records.len(), 5);
    assert_eq!(records[1].hash, records[3].hash);
    assert!(records[0].resolved.contains("restitution = 0.2"));

    let third = run_batch(&dir, &requests, &table, &options, &synthetic).unwrap();
    assert_eq!((third.executed, third.cache_hits), (0, 5));
}

/// The start time of `pid` as the batch runner's locks record it.
/// The most runs in flight at once in a two-job batch of two runs of one group: each run
/// says its set-up is done when `says_set_up`, then waits up to 2 s for company.
fn most_at_once(name: &str, says_set_up: bool) -> usize {
    let dir = BatchDir::create(&scratch(name)).unwrap();
    let base = settle_base();
    let requests: Vec<RunRequest> = [0.2, 0.3]
        .iter()
        .enumerate()
        .map(|(i, e)| request(&base, &(i + 1).to_string(), *e))
        .collect();
    let in_flight = AtomicUsize::new(0);
    let most = AtomicUsize::new(0);
    let run = |r: &ResolvedScenario, out: &Path, control: &RunControl| {
        if says_set_up {
            control.set_up_done();
        }
        let now = in_flight.fetch_add(1, Ordering::SeqCst) + 1;
        most.fetch_max(now, Ordering::SeqCst);
        let started = std::time::Instant::now();
        while in_flight.load(Ordering::SeqCst) < 2 && started.elapsed().as_secs_f64() < 2.0 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        most.fetch_max(in_flight.load(Ordering::SeqCst), Ordering::SeqCst);
        in_flight.fetch_sub(1, Ordering::SeqCst);
        synthetic(r, out, control)
    };
    let options = BatchOptions::new(Some(2), Some(1), false);
    let report = run_batch(&dir, &requests, &table_of(&requests), &options, &run).unwrap();
    assert_eq!(report.executed, 2);
    most.load(Ordering::SeqCst)
}

#[test]
fn the_first_run_holds_the_others_only_until_it_has_set_up() {
    // Both runs share a group (the same pot and bed): the second waits for what the first
    // builds, and no longer.
    assert_eq!(most_at_once("set-up-said", true), 2);
    assert_eq!(
        most_at_once("set-up-unsaid", false),
        1,
        "a run that never says so holds the others until it ends"
    );
}

fn start_time(pid: u32) -> String {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 1..];
    after.split_whitespace().nth(19).unwrap().to_string()
}

#[test]
fn locks_of_live_processes_are_waited_for_and_dead_ones_taken_over() {
    if !Path::new("/proc/self/stat").exists() {
        eprintln!("no /proc: lock ownership cannot be checked here");
        return;
    }
    let root = scratch("locks");
    let dir = BatchDir::create(&root).unwrap();
    let base = settle_base();
    let requests = vec![request(&base, "1", 0.25), request(&base, "2", 0.35)];
    let table = table_of(&requests);
    // Run 1 is "held" by a process that lives for a second more; run 2 by one that is gone.
    let mut holder = std::process::Command::new("sleep")
        .arg("1")
        .spawn()
        .unwrap();
    let live = format!("{} {}\n", holder.id(), start_time(holder.id()));
    std::fs::write(
        root.join(format!("runs/{}.lock", requests[0].resolved.hash)),
        live,
    )
    .unwrap();
    std::fs::write(
        root.join(format!("runs/{}.lock", requests[1].resolved.hash)),
        "4000000000 12345\n",
    )
    .unwrap();
    let started = std::time::Instant::now();
    let report = run_batch(
        &dir,
        &requests,
        &table,
        &BatchOptions::new(Some(2), Some(1), false),
        &synthetic,
    )
    .unwrap();
    holder.wait().unwrap();
    assert!(
        started.elapsed().as_secs_f64() > 0.5,
        "the live holder's run was waited for"
    );
    assert_eq!(
        report.executed, 2,
        "both taken over once their holders were gone"
    );
    assert_eq!(report.records().unwrap().len(), 2);
    for r in &requests {
        assert!(!root.join(format!("runs/{}.lock", r.resolved.hash)).exists());
    }
}

fn write_calibration(dir: &Path, method: &str, targets: (f64, f64)) -> PathBuf {
    let text = format!(
        r#"
name = "synthetic"
scenario = "{}"
method = "{method}"
responses = ["y2"]

[design]
kind = "box_behnken"
centre_points = 3

[nelder_mead]
budget = 60
x_tolerance = 0.005
f_tolerance = 1e-9

[[factor]]
name = "A"
target = "interaction.soil/soil.restitution"
low = 0.3
high = 0.6

[[factor]]
name = "B"
target = "interaction.soil/soil.static_friction"
low = 0.3
mid = 0.45
high = 0.7

[[target]]
response = "y1"
value = {}
tolerance = 0.05

[[target]]
response = "y2"
value = {}
tolerance = 0.05

[[factor]]
name = "C"
target = "interaction.soil/soil.rolling_friction"
low = 0.2
high = 0.4
"#,
        scenarios().join("settle-soil-bed.toml").display(),
        targets.0,
        targets.1
    );
    let path = dir.join(format!("{method}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn truth() -> (f64, f64) {
    // The observables at e = 0.5, μ = 0.5, μ_r = 0.3 (seed 1, as the base scenario).
    let (e, mu, mr) = (0.5, 0.5, 0.3);
    let noise = 1e-3;
    (
        10.0 * e + 4.0 * mu - 3.0 * mr + 2.0 * (e - 0.45f64).powi(2) + noise,
        5.0 * e * mu + 6.0 * mr + noise,
    )
}

#[test]
fn rsm_flow_reaches_the_targets_and_reports() {
    let root = scratch("rsm");
    let path = write_calibration(&root, "rsm", truth());
    let out = root.join("study");
    let options = CalibrateOptions {
        out: Some(out.clone()),
        jobs: Some(2),
        ..CalibrateOptions::default()
    };
    let outcome = run_calibration(&path, &options, &synthetic).unwrap();
    assert_eq!(
        outcome.runs_requested, 16,
        "15 design runs and the verification"
    );
    assert_eq!(outcome.executed, 16);
    let v = outcome.verification.as_ref().unwrap();
    for row in &v.rows {
        assert!(
            row.relative_error.abs() < 0.01,
            "{}: {} against {}",
            row.response,
            row.simulated,
            row.target
        );
    }
    // Three factors, two targets: a whole curve fits, and the report says which factors the
    // targets leave free.
    assert_eq!(outcome.feasible.len(), 3);
    assert!(outcome.models.len() == 2 && outcome.models[0].full.anova.pure_error.is_some());
    let report = std::fs::read_to_string(&outcome.report).unwrap();
    for needle in [
        "ANOVA for y1",
        "Lack of Fit",
        "Feasible set",
        "Verification run",
        "plots/y1-A-B.svg",
        "plots/y2-predicted-vs-actual.svg",
        "## What the tests pin down",
        "Every target is moved by some factor and spanned by the runs; every factor moves a target.",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }
    for plot in [
        "y1-A-B.svg",
        "y1-A-C.svg",
        "y1-B-C.svg",
        "y2-predicted-vs-actual.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("plots").join(plot)).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 2000, "{plot}");
    }
    for file in ["results.csv", "design.csv", "analysis.json"] {
        assert!(out.join(file).exists(), "{file}");
    }
    let again = run_calibration(&path, &options, &synthetic).unwrap();
    assert_eq!((again.executed, again.cache_hits), (0, 16));
}

#[test]
fn nelder_mead_flow_recovers_known_parameters() {
    let root = scratch("nm");
    let (y1, y2) = truth();
    let path = write_calibration(&root, "nelder_mead", (y1, y2));
    let options = CalibrateOptions {
        out: Some(root.join("study")),
        jobs: Some(2),
        ..CalibrateOptions::default()
    };
    let outcome = run_calibration(&path, &options, &synthetic).unwrap();
    let search = outcome.search.as_ref().unwrap();
    assert!(search.evaluations.len() <= 60);
    assert_eq!(outcome.executed, search.evaluations.len());
    let v = outcome.verification.as_ref().unwrap();
    for row in &v.rows {
        assert!(row.relative_error.abs() < 2e-3, "{row:?}");
    }
    let report = std::fs::read_to_string(&outcome.report).unwrap();
    assert!(report.contains("Nelder–Mead") && report.contains("plots/objective.svg"));
    let again = run_calibration(&path, &options, &synthetic).unwrap();
    assert_eq!(
        again.executed, 0,
        "the same search again is answered from the cache"
    );
}

#[test]
fn the_report_names_a_target_no_factor_moves_and_one_no_run_reaches() {
    let root = scratch("identifiability");
    let path = write_calibration(&root, "rsm", truth());
    // A third target on an observable the factors do not move, far from every run.
    let text = std::fs::read_to_string(&path).unwrap()
        + "\n[[target]]\nresponse = \"y3\"\nvalue = 5.0\ntolerance = 0.1\n";
    std::fs::write(&path, text).unwrap();
    let with_y3 = |r: &ResolvedScenario, out: &Path, control: &RunControl| {
        let mut output = synthetic(r, out, control)?;
        let seed = r.scenario.spec.seed as f64;
        output
            .observables
            .insert("y3".into(), serde_json::json!(1.0 + 1e-3 * (seed % 3.0)));
        Ok(output)
    };
    let options = CalibrateOptions {
        out: Some(root.join("study")),
        jobs: Some(2),
        ..CalibrateOptions::default()
    };
    let outcome = run_calibration(&path, &options, &with_y3).unwrap();
    let report = std::fs::read_to_string(&outcome.report).unwrap();
    for needle in [
        "| y3 | — | — | — |",
        "- y3: no factor moves it (its reduced model is its mean): these factors cannot steer it.",
        "- y3: every run lies below its band",
    ] {
        assert!(
            report.contains(needle),
            "report lacks «{needle}»:\n{report}"
        );
    }
    assert!(
        !report.contains("- y1:") && !report.contains("- y2:"),
        "{report}"
    );
}

#[test]
fn a_held_out_value_is_fitted_and_predicted_but_not_aimed_at() {
    let root = scratch("held-out");
    let path = write_calibration(&root, "rsm", truth());
    // y2 no longer a target but held out; y1 alone is aimed at.
    let text = std::fs::read_to_string(&path).unwrap();
    let y2 = format!("[[target]]\nresponse = \"y2\"\nvalue = {}\n", truth().1);
    assert!(text.contains(&y2), "{text}");
    std::fs::write(
        &path,
        text.replace(&y2, &y2.replace("[[target]]", "[[held_out]]")),
    )
    .unwrap();
    let options = CalibrateOptions {
        out: Some(root.join("study")),
        jobs: Some(2),
        ..CalibrateOptions::default()
    };
    let outcome = run_calibration(&path, &options, &synthetic).unwrap();
    let v = outcome.verification.as_ref().unwrap();
    assert_eq!(v.rows.len(), 1, "one target: y1");
    assert_eq!(v.held_out.len(), 1, "one held-out value: y2");
    let held = &v.held_out[0];
    assert_eq!(held.response, "y2");
    // Its surface at the optimum and the verification run agree (the synthetic y2 is a
    // quadratic), whatever point the fit of y1 alone chose.
    let predicted = held.predicted.expect("the surface's prediction");
    assert!(
        (predicted - held.simulated).abs() < 1e-2 * held.simulated.abs(),
        "{held:?}"
    );
    let report = std::fs::read_to_string(&outcome.report).unwrap();
    assert!(
        report.contains("Held out (measured, kept out of the fit"),
        "{report}"
    );
    assert!(
        outcome.summary.contains("held out: y2 = "),
        "{}",
        outcome.summary
    );
    // A value both aimed at and held out is refused.
    let both =
        std::fs::read_to_string(&path).unwrap() + "\n[[target]]\nresponse = \"y2\"\nvalue = 1.0\n";
    std::fs::write(&path, both).unwrap();
    let e = run_calibration(&path, &options, &synthetic).unwrap_err();
    assert!(
        e.contains("key 'held_out[0].response'") && e.contains("is a target too"),
        "{e}"
    );
}
