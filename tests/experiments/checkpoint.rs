//! Checkpoints and resume: a run stopped after any step and resumed ends bit for bit as the
//! same run uninterrupted (final particle state, series, frames, plots, observables); a
//! changed scenario or a damaged checkpoint is refused with a clear message.

use dibble::checkpoint::{self, CheckpointEvery};
use dibble::experiments::{self, RunControl, RunError, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const MODEL: &str = r#"
[[material]]
name = "soil"
density = 1452.0
shear_modulus = 1.0e6
poisson_ratio = 0.42

[[interaction]]
materials = ["soil", "soil"]
law = "hertz_mindlin_jkr"
surface_energy = 0.05
restitution = 0.45
static_friction = 0.4
rolling = "epsd"
rolling_friction = 0.3
"#;

/// About 100 cohesive spheres poured into a small box, reordered at every list build so that
/// reordering, rebuilds and contact history all cross checkpoints.
fn scenario_text(duration: f64) -> String {
    format!(
        r#"
name = "tiny"
kind = "settle"
seed = 3
model = "model.toml"

[time]
duration = {duration}
rayleigh_fraction = 0.2

[solver]
reorder_every = 1
skin = 0.0006

[[particles]]
material = "soil"
radius = 0.003
radius_spread = 0.2
region_min = [0.0, 0.0, 0.0]
region_max = [0.035, 0.035, 0.03]
spacing = 0.0068
jitter = 0.0004

[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.035, 0.035, 0.1]

[output]
frame_interval = 0.02
series_interval = 0.002
"#
    )
}

fn write_case(dir: &Path, duration: f64) -> PathBuf {
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    let p = dir.join("case.toml");
    std::fs::write(&p, scenario_text(duration)).unwrap();
    p
}

fn stop_after(step: u64) -> RunControl {
    RunControl {
        stop_after_step: Some(step),
        ..RunControl::default()
    }
}

/// Every output file of a run except summary.json, by name, with its bytes.
fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for dir in [out.to_path_buf(), out.join("frames")] {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_file() && name != "summary.json" {
                files.push((name, std::fs::read(e.path()).unwrap()));
            }
        }
    }
    files.sort();
    files
}

fn assert_same_run(a: &Summary, a_out: &Path, b: &Summary, b_out: &Path, label: &str) {
    assert_eq!(a.steps, b.steps, "{label}: steps");
    assert_eq!(
        a.neighbour_builds, b.neighbour_builds,
        "{label}: list builds"
    );
    assert_eq!(
        serde_json::to_string(&a.observables).unwrap(),
        serde_json::to_string(&b.observables).unwrap(),
        "{label}: observables"
    );
    assert_eq!(
        serde_json::to_string(&a.walls).unwrap(),
        serde_json::to_string(&b.walls).unwrap(),
        "{label}: wall loads"
    );
    let (fa, fb) = (outputs(a_out), outputs(b_out));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{label}: output files");
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        // The frames hold positions, velocities, spins and forces as raw f64 bytes, so equal
        // files are a bitwise comparison of the particle state.
        assert!(x == y, "{label}: {name} differs");
    }
}

#[test]
fn a_run_resumed_from_any_step_ends_bit_for_bit_as_uninterrupted() {
    let dir = temp_dir("identity");
    let case = write_case(&dir, 0.12);
    let s = Scenario::load(&case).unwrap();
    let options = RunOptions::default();
    let whole_out = dir.join("whole");
    let whole = experiments::run(&s, &whole_out, &options).unwrap();
    assert!(
        whole.neighbour_builds > 20,
        "the run rebuilds its lists often"
    );
    let steps = whole.steps;
    for stop in [0, 1, 49, 50, 777, steps - 1] {
        let out = dir.join(format!("stop-{stop}"));
        match experiments::run_controlled(&s, &out, &options, &stop_after(stop)) {
            Err(RunError::Interrupted {
                step, checkpoint, ..
            }) => {
                assert_eq!(step, stop);
                assert!(checkpoint.ends_with(checkpoint::file_name(stop)));
            }
            other => panic!("expected an interruption after step {stop}, got {other:?}"),
        }
        let resumed = experiments::resume(&out, None, &options, &RunControl::default()).unwrap();
        assert_same_run(&whole, &whole_out, &resumed, &out, &format!("stop {stop}"));
    }
    // Stopped twice, resumed twice.
    let out = dir.join("twice");
    let first = experiments::run_controlled(&s, &out, &options, &stop_after(300));
    assert!(matches!(
        first,
        Err(RunError::Interrupted { step: 300, .. })
    ));
    let second = experiments::resume(&out, None, &options, &stop_after(900));
    assert!(matches!(
        second,
        Err(RunError::Interrupted { step: 900, .. })
    ));
    let resumed = experiments::resume(&out, None, &options, &RunControl::default()).unwrap();
    assert_same_run(&whole, &whole_out, &resumed, &out, "stopped twice");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checkpoints_on_a_step_cadence_keep_the_newest_two() {
    let dir = temp_dir("cadence");
    let case = write_case(&dir, 0.05);
    let s = Scenario::load(&case).unwrap();
    let out = dir.join("out");
    let control = RunControl {
        checkpoint_every: Some(CheckpointEvery::Steps(100)),
        ..RunControl::default()
    };
    let summary = experiments::run_controlled(&s, &out, &RunOptions::default(), &control).unwrap();
    let kept: Vec<u64> = checkpoint::list(&out.join("checkpoint"))
        .into_iter()
        .map(|(step, _)| step)
        .collect();
    let last = (summary.steps - 1) / 100 * 100;
    assert_eq!(kept, vec![last, last - 100]);
    // Each is complete and records the cadence for a resume.
    let (_, newest, skipped) = checkpoint::Checkpoint::latest(&out.join("checkpoint")).unwrap();
    assert!(skipped.is_empty());
    assert_eq!(newest.step, last);
    assert_eq!(newest.every.as_deref(), Some("100"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_refuses_a_changed_scenario_and_falls_back_past_a_damaged_checkpoint() {
    let dir = temp_dir("refuse");
    let case = write_case(&dir, 0.05);
    let s = Scenario::load(&case).unwrap();
    let out = dir.join("out");
    let options = RunOptions::default();
    let control = RunControl {
        checkpoint_every: Some(CheckpointEvery::Steps(100)),
        stop_after_step: Some(250),
        ..RunControl::default()
    };
    assert!(matches!(
        experiments::run_controlled(&s, &out, &options, &control),
        Err(RunError::Interrupted { step: 250, .. })
    ));
    // The scenario file changed since: refused, naming the key.
    std::fs::write(&case, scenario_text(0.06)).unwrap();
    let e = experiments::resume(&out, None, &options, &RunControl::default()).unwrap_err();
    let message = e.to_string();
    assert!(
        message.contains("key 'scenario.time.duration': was 0.05, now 0.06")
            && message.contains("case.toml"),
        "{message}"
    );
    std::fs::write(&case, scenario_text(0.05)).unwrap();
    // The newest checkpoint damaged: the one before it is used.
    let ckpt = out.join("checkpoint").join(checkpoint::file_name(250));
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    std::fs::write(&ckpt, &bytes).unwrap();
    let (path, used, skipped) = checkpoint::Checkpoint::latest(&out.join("checkpoint")).unwrap();
    assert_eq!(used.step, 200, "{path:?}");
    assert!(skipped[0].contains("hash does not match"), "{skipped:?}");
    let resumed = experiments::resume(&out, None, &options, &RunControl::default()).unwrap();
    let whole_out = dir.join("whole");
    let whole = experiments::run(&s, &whole_out, &options).unwrap();
    assert_same_run(&whole, &whole_out, &resumed, &out, "after fallback");
    let _ = std::fs::remove_dir_all(&dir);
}
