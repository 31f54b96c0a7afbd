//! A drop (bonded pot and bed, JKR pot–soil contact, pressure film with exposure frames,
//! bounce tracker) stopped before and after the impact and resumed ends bit for bit as the
//! uninterrupted drop: observables, series, film outputs and plots.

use dibble::experiments::{self, RunControl, RunError, RunOptions};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn scenario(cache: &Path) -> Scenario {
    let text = format!(
        r#"
name = "drop-resume"
kind = "drop"
seed = 1
model = "models/pot-72cell.toml"
[time]
duration = 0.03
rayleigh_fraction = 0.2
[drop]
height = 0.1
cache_dir = "{}"
# A coarse pot (2 mm spheres): resuming bit for bit does not need the fine packing.
[drop.pot]
radius = 0.002
[drop.soil]
length = 0.05
width = 0.05
depth = 0.018
[drop.film]
frame_rate_hz = 700.0
sampling = "exposure"
seed = 3
[guards]
# As the shipped drop's: the yielding pot compacts at the impact.
max_overlap_ratio = 0.8
[output]
frame_interval = 0.0
series_interval = 0.0005
"#,
        cache.display()
    );
    Scenario::from_str(
        &text,
        "drop-resume.toml",
        Path::new(env!("CARGO_MANIFEST_DIR")),
        None,
    )
    .expect("valid scenario")
}

fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .filter(|(name, _)| name != "summary.json")
        .collect();
    files.sort();
    files
}

#[test]
fn a_drop_resumed_before_and_after_impact_ends_bit_for_bit() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("dibble-drop-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = scenario(&dir.join("cache"));
    let options = RunOptions::default();
    let whole_out = dir.join("whole");
    let whole = experiments::run(&s, &whole_out, &options).unwrap();
    let impact = whole.observables["film"]["true_peak_time_s"]
        .as_f64()
        .unwrap();
    assert!(whole.observables["impact_force_peak_n"].as_f64().unwrap() > 0.0);
    let impact_step = (impact / whole.dt) as u64;
    assert!(
        impact_step > 20 && impact_step + 20 < whole.steps,
        "impact at step {impact_step}"
    );
    for stop in [impact_step / 2, impact_step + 10] {
        let out = dir.join(format!("stop-{stop}"));
        let control = RunControl {
            stop_after_step: Some(stop),
            ..RunControl::default()
        };
        let cut = experiments::run_controlled(&s, &out, &options, &control);
        assert!(
            matches!(cut, Err(RunError::Interrupted { step, .. }) if step == stop),
            "{cut:?}"
        );
        let resumed = experiments::resume(&out, None, &options, &RunControl::default());
        // The scenario came from text, not a file: resume needs it given again.
        assert!(resumed.is_err());
        let (_, checkpoint, _) =
            dibble::checkpoint::Checkpoint::latest(&out.join("checkpoint")).unwrap();
        let control = RunControl {
            resume: Some(std::sync::Arc::new(checkpoint)),
            ..RunControl::default()
        };
        let resumed = experiments::run_controlled(&s, &out, &options, &control).unwrap();
        assert_eq!(resumed.steps, whole.steps);
        assert_eq!(
            serde_json::to_string(&resumed.observables).unwrap(),
            serde_json::to_string(&whole.observables).unwrap(),
            "observables after a stop at step {stop}"
        );
        let (a, b) = (outputs(&whole_out), outputs(&out));
        assert_eq!(a.len(), b.len());
        for ((name, x), (other, y)) in a.iter().zip(&b) {
            assert_eq!(name, other);
            assert!(x == y, "{name} differs after a stop at step {stop}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
