//! The command line under signals: SIGINT or SIGTERM during `dibble run` writes a final
//! checkpoint, exits with code 130 and says how to resume; `dibble resume OUT` then ends with
//! the same outputs, byte for byte, as an uninterrupted run.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn dibble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dibble"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-sig-{}-{name}", std::process::id()));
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

/// Lines of the series written so far (0 before the file exists).
fn series_lines(out: &Path) -> usize {
    std::fs::read_to_string(out.join("series.csv")).map_or(0, |t| t.lines().count())
}

/// Starts `args`, waits until the run has written `rows` series rows, sends `signal`, and
/// returns (exit code, stderr).
fn interrupt(args: &[&str], out: &Path, rows: usize, signal: &str) -> (i32, String) {
    let child = dibble()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while series_lines(out) < rows {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the run made no progress"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let sent = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = child.wait_with_output().unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

fn files(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut found = Vec::new();
    for dir in [out.to_path_buf(), out.join("frames")] {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_file() && name != "summary.json" {
                found.push((name, std::fs::read(e.path()).unwrap()));
            }
        }
    }
    found.sort();
    found
}

#[test]
fn interrupted_runs_resume_to_the_same_outputs() {
    let dir = temp_dir("pour");
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, SCENARIO).unwrap();
    let case_arg = case.display().to_string();

    let whole = dir.join("whole");
    let status = dibble()
        .args(["run", &case_arg, "--out", &whole.display().to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let total_rows = series_lines(&whole);

    let out = dir.join("cut");
    let out_arg = out.display().to_string();
    let (code, stderr) = interrupt(
        &["run", &case_arg, "--out", &out_arg, "--threads", "1"],
        &out,
        total_rows / 4,
        "-INT",
    );
    assert_eq!(code, 130, "{stderr}");
    assert!(
        stderr.contains("interrupted after step")
            && stderr.contains(&format!("continue with: dibble resume {out_arg}")),
        "{stderr}"
    );
    // Resumed, interrupted again (SIGTERM this time), resumed to the end.
    let (code, stderr) = interrupt(&["resume", &out_arg], &out, total_rows / 2, "-TERM");
    assert_eq!(code, 130, "{stderr}");
    let status = dibble()
        .args(["resume", &out_arg])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let (a, b) = (files(&whole), files(&out));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs after two interruptions");
    }
    // A directory without checkpoints: a clear error, not a crash.
    let output = dibble()
        .args(["resume", &dir.join("nothing").display().to_string()])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("no usable checkpoint"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_interrupt_while_the_bed_is_built_stops_soon_and_caches_nothing() {
    let dir = temp_dir("build");
    let cache = dir.join("cache");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/pot-72cell.toml");
    let case = dir.join("drop.toml");
    std::fs::write(
        &case,
        format!(
            r#"
name = "drop-build"
kind = "drop"
model = "{}"
[time]
duration = 0.05
[drop]
height = 0.1
cache_dir = "{}"
[drop.soil]
length = 0.1
width = 0.1
depth = 0.06
[guards]
max_overlap_ratio = 0.8
"#,
            model.display(),
            cache.display()
        ),
    )
    .unwrap();
    let child = dibble()
        .args([
            "run",
            &case.display().to_string(),
            "--threads",
            "1",
            "--out",
        ])
        .arg(dir.join("out"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Building this bed takes far longer than this.
    std::thread::sleep(Duration::from_millis(1500));
    let sent_at = Instant::now();
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted before the first step"),
        "{stderr}"
    );
    assert!(
        sent_at.elapsed() < Duration::from_secs(30),
        "took {:?} to stop",
        sent_at.elapsed()
    );
    let cached = std::fs::read_dir(&cache)
        .map(|d| d.flatten().count())
        .unwrap_or(0);
    assert_eq!(cached, 0, "nothing half-built may be cached");
}
