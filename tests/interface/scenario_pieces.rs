//! Scenario pieces any kind can use, end to end through the command line: particles started
//! each in its own state from a file (velocity and spin columns), the per-particle `track`
//! probe, and the registries of kinds and probe types naming what they know when a scenario
//! asks for something else.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dibble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dibble"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-pieces-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const MODEL: &str = r#"
[[material]]
name = "grain"
density = 2500.0
shear_modulus = 1.0e7
poisson_ratio = 0.3

[[interaction]]
materials = ["grain", "grain"]
restitution = 0.5
static_friction = 0.4
"#;

/// Three spheres far apart, without gravity, each with its own velocity and spin; the third
/// line gives a velocity only (its spin comes from the block's default).
const PARTICLES: &str = "\
# x y z r vx vy vz wx wy wz
0.00 0.00 0.00 0.002  0.10 0.00 -0.05  0.0 0.0 12.0
0.05 0.00 0.00 0.002 -0.02 0.03  0.00  5.0 -1.0 0.0
0.00 0.05 0.00 0.002  0.00 0.00  0.01
";

fn case(dir: &Path, extra: &str) -> PathBuf {
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    std::fs::write(dir.join("grains.txt"), PARTICLES).unwrap();
    let text = format!(
        r#"
name = "free flight"
kind = "settle"
model = "model.toml"

[time]
duration = 1.0e-3
dt = 1.0e-6

[solver]
gravity = [0.0, 0.0, 0.0]

[[particles]]
material = "grain"
arrangement = "file"
file = "grains.txt"
angular_velocity = [0.0, 7.0, 0.0]

[output]
frame_interval = 0.0
series_interval = 1.0e-4
{extra}
"#
    );
    let path = dir.join("case.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(dir: &Path, case: &Path) -> std::process::Output {
    dibble()
        .arg("run")
        .arg(case)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap()
}

#[test]
fn particles_start_in_the_state_their_file_gives_and_the_track_probe_follows_them() {
    let dir = temp_dir("track");
    let case = case(
        &dir,
        r#"
[[probe]]
type = "track"
name = "two"
ids = [0, 1]
every = 100

[[probe]]
type = "track"
name = "all"
material = "grain"
interval = 5.0e-4
"#,
    );
    let out = run(&dir, &case);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let start: Vec<Vec<f64>> = PARTICLES
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let read = |name: &str| -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(dir.join("out").join(format!("track_{name}.csv")))
            .unwrap_or_else(|e| panic!("track_{name}.csv: {e}"));
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(
            header.starts_with("time_s,step,id,x_m,y_m,z_m,vx_m_s"),
            "{header}"
        );
        lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let two = read("two");
    // Steps 100, 200, …, 1000, two particles each.
    assert_eq!(two.len(), 20, "rows of track_two.csv");
    for row in &two {
        let (time, step, id) = (row[0], row[1] as u64, row[2] as usize);
        assert_eq!(step % 100, 0);
        assert!((time - step as f64 * 1e-6).abs() < 1e-12);
        let s = &start[id];
        // Free flight: the centre moves at the file's velocity, the spin is the file's.
        for axis in 0..3 {
            let expected = s[axis] + s[4 + axis] * time;
            assert!(
                (row[3 + axis] - expected).abs() < 1e-12,
                "id {id} position {row:?}"
            );
            assert_eq!(row[6 + axis], s[4 + axis], "id {id} velocity");
            assert_eq!(row[9 + axis], s[7 + axis], "id {id} spin");
            assert_eq!(row[12 + axis], 0.0, "id {id} force");
        }
    }
    let all = read("all");
    // Every 500 steps, all three particles; the third spins at the block's default.
    assert_eq!(all.len(), 6, "rows of track_all.csv");
    let third: Vec<&Vec<f64>> = all.iter().filter(|r| r[2] == 2.0).collect();
    assert_eq!(third.len(), 2);
    for row in third {
        assert_eq!([row[9], row[10], row[11]], [0.0, 7.0, 0.0]);
        assert_eq!([row[6], row[7], row[8]], [0.0, 0.0, 0.01]);
    }
}

fn fails_with(name: &str, extra: &str, expected: &[&str]) {
    let dir = temp_dir(name);
    let case = case(&dir, extra);
    for sub in ["check", "run"] {
        let mut cmd = dibble();
        cmd.arg(sub).arg(&case);
        if sub == "run" {
            cmd.arg("--out").arg(dir.join("out"));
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
fn an_unknown_probe_type_is_named_with_the_types_there_are() {
    fails_with(
        "probe-type",
        "[[probe]]\ntype = \"trak\"\nname = \"x\"\nids = [0]\n",
        &["case.toml", "trak", "track"],
    );
}

#[test]
fn a_track_of_a_missing_particle_or_material_is_an_error() {
    // Which ids and materials exist is known once the particles are built: the run says.
    for (name, table, expected) in [
        ("probe-id", "ids = [7]", ["ids", "no particle has id 7"]),
        ("probe-material", "material = \"sand\"", ["sand", "grain"]),
    ] {
        let dir = temp_dir(name);
        let extra = format!("[[probe]]\ntype = \"track\"\nname = \"x\"\n{table}\n");
        let out = run(&dir, &case(&dir, &extra));
        assert!(!out.status.success(), "{name}: the run must fail");
        let err = String::from_utf8_lossy(&out.stderr);
        for e in expected.iter().chain(&["case.toml"]) {
            assert!(err.contains(e), "{name}: error lacks {e:?}:\n{err}");
        }
    }
}

#[test]
fn an_unknown_probe_key_is_an_error() {
    fails_with(
        "probe-key",
        "[[probe]]\ntype = \"track\"\nname = \"x\"\nids = [0]\nevry = 3\n",
        &["case.toml", "evry"],
    );
}

#[test]
fn an_unknown_kind_is_named_with_the_kinds_there_are() {
    let dir = temp_dir("kind");
    let case = case(&dir, "");
    let text = std::fs::read_to_string(&case)
        .unwrap()
        .replace("kind = \"settle\"", "kind = \"setle\"");
    std::fs::write(&case, text).unwrap();
    let out = dibble().arg("check").arg(&case).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for e in ["case.toml", "kind", "setle", "settle", "drop", "incline"] {
        assert!(err.contains(e), "error lacks {e:?}:\n{err}");
    }
}

#[test]
fn kinds_lists_every_registered_kind_probe_type_and_contact_sub_model() {
    let out = dibble().arg("kinds").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "settle",
        "drop",
        "bounce",
        "incline",
        "drop_series",
        "track",
        "hertz",
        "jkr",
        "viscoelastic",
        "mindlin",
        "epsd2",
        "hertz_mindlin_jkr",
    ] {
        assert!(text.contains(name), "`dibble kinds` lacks {name}:\n{text}");
    }
}
