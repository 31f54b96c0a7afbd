//! Incline and drop-series runs, stopped part-way and resumed from their checkpoints, end
//! bit for bit as uninterrupted ones: the tilt test's observables and series, and every
//! drop of a series (its run file and outputs) with the series' table.

use dibble::experiments::{self, RunControl, RunError, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped pot model without adhesion (so that the small block slides), inline.
fn model() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/pot-72cell.toml");
    std::fs::read_to_string(path)
        .unwrap()
        .replace("surface_energy = 1.07", "surface_energy = 0.0")
        .replace("static_friction = 0.88", "static_friction = 0.3")
}

fn scenario(dir: &Path, text: &str) -> Scenario {
    std::fs::write(dir.join("model.toml"), model()).unwrap();
    let file = dir.join("case.toml");
    std::fs::write(
        &file,
        text.replace("CACHE", &dir.join("cache").display().to_string()),
    )
    .unwrap();
    Scenario::load(&file).expect("valid scenario")
}

/// Every file under `out` (relative path, bytes), summaries and locks left out.
fn files(out: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, into: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let path = e.path();
            let name = path.strip_prefix(root).unwrap().display().to_string();
            if path.is_dir() {
                if !name.ends_with("checkpoint") {
                    walk(root, &path, into);
                }
            } else {
                // Summaries carry wall-clock times; run records, locks and the run marker are
                // bookkeeping.
                let run_record = name.starts_with("runs/") && name.ends_with(".json");
                let skipped = name.ends_with("summary.json")
                    || name.contains(".run")
                    || name.ends_with(".lock")
                    || run_record;
                if skipped {
                    continue;
                }
                into.push((name, std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut all = Vec::new();
    walk(out, out, &mut all);
    all.sort();
    all
}

pub(crate) fn same_outputs(a: &Path, b: &Path, what: &str) {
    let (x, y) = (files(a), files(b));
    let names = |v: &[(String, Vec<u8>)]| v.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&x), names(&y), "{what}: the same files");
    for ((name, p), (_, q)) in x.iter().zip(&y) {
        assert!(p == q, "{what}: {name} differs");
    }
}

fn observables(s: &Summary) -> String {
    serde_json::to_string(&s.observables).unwrap()
}

pub(crate) fn resume_from_checkpoint(s: &Scenario, out: &Path) -> Summary {
    let (_, checkpoint, _) =
        dibble::checkpoint::Checkpoint::latest(&out.join("checkpoint")).unwrap();
    let control = RunControl {
        resume: Some(Arc::new(checkpoint)),
        ..RunControl::default()
    };
    experiments::run_controlled(s, out, &RunOptions::default(), &control).unwrap()
}

#[test]
fn an_incline_resumed_mid_tilt_ends_bit_for_bit() {
    let dir = temp_dir("incline-resume");
    let s = scenario(
        &dir,
        r#"
name = "incline-resume"
kind = "incline"
model = "model.toml"
[time]
duration = 1.0
rayleigh_fraction = 0.2
[drop]
height = 0.002
cache_dir = "CACHE"
[drop.soil]
length = 0.05
width = 0.05
depth = 0.015
[drop.pot]
height = 0.008
top_side = 0.0175
bottom_side = 0.014
mass = 0.00071
[incline]
start_angle_deg = 10.0
max_angle_deg = 75.0
rate_deg_s = 60.0
settle_time = 0.05
[output]
frame_interval = 0.0
series_interval = 0.002
"#,
    );
    let whole_out = dir.join("whole");
    let whole = experiments::run(&s, &whole_out, &RunOptions::default()).unwrap();
    assert_eq!(
        whole.observables["onset"], "slide",
        "{:?}",
        whole.observables
    );
    let tilt_steps = whole.steps - (0.05 / whole.dt).ceil() as u64;
    assert!(tilt_steps > 100, "{tilt_steps} tilt steps");
    for stop in [tilt_steps / 3, 2 * tilt_steps / 3] {
        let out = dir.join(format!("stop-{stop}"));
        let control = RunControl {
            stop_after_step: Some(stop),
            ..RunControl::default()
        };
        let cut = experiments::run_controlled(&s, &out, &RunOptions::default(), &control);
        assert!(
            matches!(cut, Err(RunError::Interrupted { step, .. }) if step == stop),
            "{cut:?}"
        );
        let resumed = resume_from_checkpoint(&s, &out);
        assert_eq!(resumed.steps, whole.steps);
        assert_eq!(observables(&resumed), observables(&whole), "stop at {stop}");
        same_outputs(&whole_out, &out, &format!("incline stopped at {stop}"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_drop_series_interrupted_and_resumed_ends_bit_for_bit() {
    let dir = temp_dir("series-resume");
    let s = scenario(
        &dir,
        r#"
name = "series-resume"
kind = "drop_series"
model = "model.toml"
[time]
duration = 0.02
rayleigh_fraction = 0.2
[drop]
height = 0.1
cache_dir = "CACHE"
# A coarse pot (2 mm spheres): resuming bit for bit does not need the fine packing.
[drop.pot]
radius = 0.002
[drop.soil]
length = 0.05
width = 0.05
depth = 0.018
[drop.film]
frame_rate_hz = 700.0
[series]
heights = [0.05, 0.1]
[guards]
# As the shipped drop's: the yielding pot compacts at the impact.
max_overlap_ratio = 0.8
[output]
frame_interval = 0.01
series_interval = 0.001
"#,
    );
    let whole_out = dir.join("whole");
    let whole = experiments::run(&s, &whole_out, &RunOptions::default()).unwrap();
    // Each drop's numbers are also flat observables, as a study reads them.
    let drops = whole.observables["drops"].as_array().unwrap();
    assert_eq!(drops.len(), 2);
    for d in drops {
        let mm = d["height_mm"].as_f64().unwrap();
        for key in ["film_reading_n", "impact_force_peak_n", "matrix_loss_pct"] {
            assert_eq!(
                whole.observables[&format!("h{mm}.{key}")],
                d[key],
                "h{mm}.{key}"
            );
        }
    }
    let out = dir.join("cut");
    let control = RunControl {
        stop_after_step: Some(150),
        ..RunControl::default()
    };
    let cut = experiments::run_controlled(&s, &out, &RunOptions::default(), &control);
    assert!(matches!(cut, Err(RunError::Interrupted { .. })), "{cut:?}");
    // Resumed as `dibble resume` does: from the series' own checkpoint.
    let resumed =
        experiments::resume(&out, None, &RunOptions::default(), &RunControl::default()).unwrap();
    assert_eq!(observables(&resumed), observables(&whole));
    same_outputs(&whole_out, &out, "drop series");
    let _ = std::fs::remove_dir_all(&dir);
}
