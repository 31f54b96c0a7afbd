//! `dibble study` at the command line: `--plan` lists the runs, a bad path fails before any
//! run with the file and the key, SIGINT ends a study with code 130 and the same command then
//! goes on to the whole results.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn dibble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dibble"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-study-cli-{}-{name}", std::process::id()));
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
restitution = 0.45
static_friction = 0.4
rolling = "epsd"
rolling_friction = 0.3
"#;

/// A pour of a few hundred spheres for 0.6 s: long enough to be interrupted mid-way.
const SCENARIO: &str = r#"
name = "pour"
kind = "settle"
seed = 5
model = "model.toml"
[time]
duration = 0.6
rayleigh_fraction = 0.2
[[particles]]
material = "soil"
radius = 0.003
region_min = [0.0, 0.0, 0.0]
region_max = [0.05, 0.05, 0.06]
spacing = 0.007
jitter = 0.0004
[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.05, 0.05, 0.2]
[output]
frame_interval = 0.1
series_interval = 0.002
"#;

/// The most rows any run of the study has written to its series so far.
fn series_rows(out: &Path) -> usize {
    std::fs::read_dir(out.join("runs"))
        .map(|d| {
            d.flatten()
                .map(|e| {
                    std::fs::read_to_string(e.path().join("series.csv"))
                        .map_or(0, |t| t.lines().count())
                })
                .max()
                .unwrap_or(0)
        })
        .unwrap_or(0)
}

#[test]
fn a_study_lists_its_runs_stops_on_sigint_and_goes_on() {
    let dir = temp_dir("pour");
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    std::fs::write(dir.join("pour.toml"), SCENARIO).unwrap();
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        "scenario = \"pour.toml\"\n[grid]\n\"interaction.soil/soil.restitution\" = [0.3, 0.6]\n",
    )
    .unwrap();
    let study_arg = study.display().to_string();
    let out = dir.join("out");
    let out_arg = out.display().to_string();

    let listing = dibble()
        .args(["study", &study_arg, "--out", &out_arg, "--plan"])
        .output()
        .unwrap();
    assert!(listing.status.success());
    let text = String::from_utf8_lossy(&listing.stdout);
    assert!(
        text.contains("valid") && text.contains("2 runs, 0 already in"),
        "{text}"
    );
    assert!(!out.join("runs").exists(), "--plan runs nothing");

    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "scenario = \"pour.toml\"\n[grid]\n\"interaction.soil/soil.restitutio\" = [0.3]\n",
    )
    .unwrap();
    let output = dibble()
        .args(["study", &bad.display().to_string(), "--out", &out_arg])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("interaction.soil/soil.restitutio"),
        "{stderr}"
    );

    let child = dibble()
        .args([
            "study",
            &study_arg,
            "--out",
            &out_arg,
            "--jobs",
            "1",
            "--threads",
            "1",
            "--no-progress",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while series_rows(&out) < 5 {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the study made no progress"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("run the same command again"),
        "{stderr}"
    );
    assert!(!out.join("summary.csv").exists());

    let output = dibble()
        .args(["study", &study_arg, "--out", &out_arg, "--no-progress"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(stdout.contains("2 runs (2 run now"), "{stdout}");
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(results.lines().count(), 1 + 2, "{results}");
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 2, "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
