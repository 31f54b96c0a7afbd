//! The command line end to end: a small run writes every output, and bad scenarios fail with
//! messages that name the file, the key and what was expected.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dibble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dibble"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-cli-{}-{name}", std::process::id()));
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

fn scenario(time: &str, particles: &str, extra: &str) -> String {
    format!(
        r#"
name = "tiny"
kind = "settle"
seed = 2
model = "model.toml"

[time]
{time}

[[particles]]
material = "soil"
{particles}
region_min = [0.0, 0.0, 0.0]
region_max = [0.03, 0.03, 0.03]
spacing = 0.007
jitter = 0.0003

[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.03, 0.03, 0.1]

[output]
frame_interval = 0.05
series_interval = 0.01
{extra}
"#
    )
}

fn write_case(dir: &Path, scenario_text: &str, model_text: &str) -> PathBuf {
    std::fs::write(dir.join("model.toml"), model_text).unwrap();
    let p = dir.join("case.toml");
    std::fs::write(&p, scenario_text).unwrap();
    p
}

#[test]
fn run_writes_summary_series_plot_and_frames() {
    let dir = temp_dir("run");
    let case = write_case(
        &dir,
        &scenario(
            "duration = 0.1\nrayleigh_fraction = 0.2",
            "radius = 0.003",
            "",
        ),
        MODEL,
    );
    let out = dir.join("out");
    let status = dibble()
        .args(["run"])
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "2"])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["particles"], 64);
    assert_eq!(summary["threads"], 2);
    assert!(summary["steps"].as_u64().unwrap() > 1000);
    assert!(summary["particle_steps_per_second"].as_f64().unwrap() > 0.0);
    assert!(summary["observables"]["bed_height_m"].as_f64().unwrap() < 0.03);
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    assert!(series
        .lines()
        .next()
        .unwrap()
        .starts_with("time_s,ke_translational_j"));
    assert!(series.lines().count() >= 11);
    assert!(std::fs::read_to_string(out.join("kinetic_energy.svg"))
        .unwrap()
        .contains("<svg"));
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 3);
    let vtu = std::fs::read_to_string(out.join("frames/frame_000002.vtu")).unwrap();
    assert!(vtu.contains("NumberOfPoints=\"64\"") && vtu.contains("Name=\"velocity\""));
    // No temporary file is left behind.
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
}

fn check_fails(name: &str, scenario_text: &str, model_text: &str, expected: &[&str]) {
    let dir = temp_dir(name);
    let case = write_case(&dir, scenario_text, model_text);
    for sub in ["check", "run"] {
        let mut cmd = dibble();
        cmd.arg(sub).arg(&case);
        if sub == "run" {
            cmd.arg("--out").arg(dir.join("o"));
        }
        let out = cmd.output().unwrap();
        assert!(!out.status.success(), "{name}: `{sub}` must fail");
        let err = String::from_utf8_lossy(&out.stderr);
        for e in expected {
            assert!(err.contains(e), "{name}: `{sub}` error lacks {e:?}:\n{err}");
        }
    }
}

#[test]
fn unknown_scenario_key_is_an_error() {
    let text = scenario("duration = 0.1", "radius = 0.003\nradious = 0.002", "");
    check_fails(
        "unknown-key",
        &text,
        MODEL,
        &["case.toml", "radious", "expected"],
    );
}

#[test]
fn unknown_model_key_is_an_error() {
    let model = MODEL.replace(
        "static_friction = 0.4",
        "static_friction = 0.4\nstatic_fricton = 0.5",
    );
    let text = scenario("duration = 0.1", "radius = 0.003", "");
    check_fails(
        "unknown-model-key",
        &text,
        &model,
        &["model.toml", "static_fricton", "unknown key"],
    );
}

#[test]
fn slow_force_settings_without_slow_forces_are_errors() {
    for (key, what) in [
        ("fast_layers = 2", "fast region"),
        ("max_slow_ratio = 3", "limits"),
    ] {
        let text = scenario(&format!("duration = 0.1\n{key}"), "radius = 0.003", "");
        let field = format!("time.{}", key.split(' ').next().unwrap());
        check_fails(
            "slow-settings",
            &text,
            MODEL,
            &["case.toml", &field, "multiple_time_stepping", what],
        );
    }
}

#[test]
fn bad_adaptive_step_settings_are_errors() {
    for (keys, field, what) in [
        (
            "steps_per_contact = 0.0",
            "time.steps_per_contact",
            "expected a number of sub-steps > 0",
        ),
        (
            "max_substeps = 4",
            "time.max_substeps",
            "without time.steps_per_contact",
        ),
        (
            "steps_per_contact = 15.0\nmax_substeps = 0",
            "time.max_substeps",
            "expected at least 1",
        ),
        (
            "steps_per_contact = 15.0\nmultiple_time_stepping = true",
            "time.steps_per_contact",
            "choose one",
        ),
    ] {
        let text = scenario(&format!("duration = 0.1\n{keys}"), "radius = 0.003", "");
        check_fails(
            "adaptive-settings",
            &text,
            MODEL,
            &["case.toml", field, what],
        );
    }
}

#[test]
fn negative_radius_is_an_error() {
    let text = scenario("duration = 0.1", "radius = -0.003", "");
    check_fails(
        "negative-radius",
        &text,
        MODEL,
        &["case.toml", "particles[0].radius", "-0.003", "expected > 0"],
    );
}

#[test]
fn a_lattice_too_fine_for_memory_is_an_error() {
    // 0.03 m / 1e-9 m per axis: about 2.7e25 sites; refused before anything is allocated.
    let text = scenario("duration = 0.1", "radius = 0.003", "")
        .replace("spacing = 0.007", "spacing = 1e-9");
    check_fails(
        "fine-lattice",
        &text,
        MODEL,
        &[
            "case.toml",
            "particles[0].spacing",
            "would hold",
            "expected at most",
        ],
    );
}

#[test]
fn restitution_outside_zero_one_is_an_error() {
    for bad in ["0.0", "1.2", "-0.5"] {
        let model = MODEL.replace("restitution = 0.45", &format!("restitution = {bad}"));
        let text = scenario("duration = 0.1", "radius = 0.003", "");
        check_fails(
            "restitution",
            &text,
            &model,
            &["model.toml", "restitution", "expected a value in (0, 1]"],
        );
    }
}

#[test]
fn sleeping_settings_are_checked() {
    // A negative distance for the far bed names the file, the key and what was expected.
    let model = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/pot-72cell.toml"),
    )
    .unwrap();
    let drop = r#"
name = "far-bed"
kind = "drop"
seed = 1
model = "model.toml"
[time]
duration = 0.1
[drop]
height = 0.35
soil_sleeps_beyond = -0.01
"#;
    check_fails(
        "far-bed-distance",
        drop,
        &model,
        &[
            "case.toml",
            "drop.soil_sleeps_beyond",
            "-0.01",
            "a distance ≥ 0",
        ],
    );
    // Putting soil back to sleep needs a sleeping far bed to begin with.
    check_fails(
        "sleep-again-alone",
        &drop.replace(
            "soil_sleeps_beyond = -0.01",
            "soil_sleeps_again_below = 0.002",
        ),
        &model,
        &[
            "case.toml",
            "drop.soil_sleeps_again_below",
            "while drop.soil_sleeps_beyond is 0",
        ],
    );
    // A negative wake speed is refused; `inf` (never woken by a neighbour) is accepted.
    let text = scenario(
        "duration = 0.1",
        "radius = 0.003",
        "[solver]\nwake_speed = -1.0",
    );
    check_fails(
        "wake-speed",
        &text,
        MODEL,
        &["case.toml", "solver.wake_speed", "expected ≥ 0"],
    );
    let dir = temp_dir("wake-speed-inf");
    let text = scenario(
        "duration = 0.1",
        "radius = 0.003",
        "[solver]\nwake_speed = inf",
    );
    let case = write_case(&dir, &text, MODEL);
    let out = dibble().arg("check").arg(&case).output().unwrap();
    assert!(
        out.status.success(),
        "wake_speed = inf refused:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn check_prints_the_step_as_a_share_of_the_rayleigh_time() {
    let dir = temp_dir("rayleigh-share");
    for (fraction, share) in [("0.0026", "0.26 %"), ("0.125", "12.5 %"), ("0.2", "20 %")] {
        let text = scenario(
            &format!("duration = 0.01\nrayleigh_fraction = {fraction}"),
            "radius = 0.003",
            "",
        );
        let case = write_case(&dir, &text, MODEL);
        let out = dibble().arg("check").arg(&case).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            stdout.contains(&format!("s ({share} of Rayleigh)")),
            "{fraction}: {stdout}"
        );
    }
}

#[test]
fn too_large_time_step_is_refused_unless_allowed() {
    let text = scenario(
        "duration = 0.01\nrayleigh_fraction = 0.5",
        "radius = 0.003",
        "",
    );
    check_fails(
        "large-dt",
        &text,
        MODEL,
        &[
            "case.toml",
            "time.rayleigh_fraction",
            "50 %",
            "allow_large_dt",
        ],
    );
    let explicit = scenario("duration = 0.01\ndt = 2e-4", "radius = 0.003", "");
    check_fails(
        "large-dt-explicit",
        &explicit,
        MODEL,
        &["time.dt", "at most 40 %"],
    );
    // Allowed explicitly, the same step runs.
    let dir = temp_dir("large-dt-allowed");
    let case = write_case(
        &dir,
        &scenario(
            "duration = 0.01\nrayleigh_fraction = 0.5\nallow_large_dt = true",
            "radius = 0.003",
            "",
        ),
        MODEL,
    );
    let out = dibble().arg("check").arg(&case).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn unknown_law_and_material_are_named() {
    let model = MODEL.replace("rolling = \"epsd\"", "rolling = \"epds\"");
    let text = scenario("duration = 0.1", "radius = 0.003", "");
    check_fails("unknown-law", &text, &model, &["rolling", "epds", "epsd2"]);
    let text = scenario("duration = 0.1", "radius = 0.003", "")
        .replace("material = \"soil\"\nradius", "material = \"sand\"\nradius");
    check_fails(
        "unknown-material",
        &text,
        MODEL,
        &["particles[0].material", "sand", "soil"],
    );
}

#[test]
fn missing_file_is_named() {
    let out = dibble()
        .args(["check", "/nonexistent/dir/case.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/dir/case.toml"));
}

#[test]
fn coordinate_file_errors_name_the_line() {
    let err = dibble::io::coordinates::parse_coordinates("0 0 0 0.001\n0 0 x 0.001\n", "pot.xyz")
        .unwrap_err();
    assert!(
        err.contains("pot.xyz: line 2") && err.contains("\"x\""),
        "{err}"
    );
    let err = dibble::io::coordinates::parse_coordinates("0 0 0\n", "pot.xyz").unwrap_err();
    assert!(
        err.contains("line 1") && err.contains("expected 4"),
        "{err}"
    );
    let err = dibble::io::coordinates::parse_coordinates("0 0 0 -1\n", "pot.xyz").unwrap_err();
    assert!(err.contains("radius"), "{err}");
}

#[test]
fn a_second_run_into_a_busy_directory_is_refused() {
    let dir = temp_dir("busy");
    let case = write_case(
        &dir,
        &scenario(
            "duration = 0.01\nrayleigh_fraction = 0.2",
            "radius = 0.003",
            "",
        ),
        MODEL,
    );
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let held = dibble::io::lock::FileLock::try_acquire(&out.join(".run"))
        .unwrap()
        .expect("free at first");
    let refused = dibble()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(
        stderr.contains("another dibble run is writing into this directory"),
        "{stderr}"
    );
    assert!(!out.join("summary.json").exists());
    drop(held);
    let done = dibble()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
}
