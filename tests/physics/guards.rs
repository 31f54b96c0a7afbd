//! The guards on crafted unstable scenarios: each stops the run with the step, the particle,
//! the quantity and the likely cause, writes the diagnostic frame and exits with code 3. (The
//! cohesive, pre-compressed runs of tests/checkpoint.rs and the bonded drop of tests/drop.rs
//! run with every guard on: the guards must let sound runs through.)

use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dibble-guards-{}-{name}", std::process::id()));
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
restitution = 0.9
static_friction = 0.4
"#;

/// A sphere hitting the floor of a box at 20 m/s with a 2 ms step: it passes the floor in
/// one step, the plane pushes it out at a huge speed, and it leaves the domain.
const TUNNEL: &str = r#"
name = "tunnel"
kind = "settle"
model = "model.toml"
[time]
duration = 0.05
dt = 2e-3
allow_large_dt = true
[[particles]]
material = "soil"
radius = 0.003
region_min = [0.0, 0.0, 0.01]
region_max = [0.007, 0.007, 0.017]
velocity = [0.0, 0.0, -20.0]
[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [-0.02, -0.02, 0.0]
max = [0.03, 0.03, 0.05]
[output]
frame_interval = 0.0
"#;

/// One sphere set rolling at 1 m/s along a floor (an infinite plane): the default domain
/// (its position ± 20 radii at most, with no wall bounding it sideways) is 30 mm wide on
/// each side, so it rolls out of it in about 30 ms, passing no wall.
const ROLLING: &str = r#"
name = "rolling"
kind = "settle"
model = "model.toml"
[time]
duration = 0.1
[[particles]]
material = "soil"
radius = 0.003
region_min = [-0.0035, -0.0035, 0.0]
region_max = [0.0035, 0.0035, 0.0065]
velocity = [1.0, 0.0, 0.0]
[[wall]]
type = "plane"
name = "floor"
material = "soil"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[output]
frame_interval = 0.0
"#;

/// A bed of 60 spheres falling 0.1 mm onto each other and the floor with a step of 1.5 ×
/// the Rayleigh time: contacts last 1.5 steps and gain energy at each bounce.
const STIFF: &str = r#"
name = "stiff"
kind = "settle"
model = "model.toml"
[time]
duration = 0.3
rayleigh_fraction = 1.5
allow_large_dt = true
[[particles]]
material = "soil"
radius = 0.003
region_min = [0.0, 0.0, 0.0]
region_max = [0.03, 0.03, 0.02]
spacing = 0.0061
[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.03, 0.03, 0.1]
[output]
frame_interval = 0.0
"#;

/// Runs `dibble run` on `scenario` + `guards` (a `[guards]` table); returns exit code and
/// standard error.
fn run(dir: &Path, scenario: &str, guards: &str) -> (i32, String) {
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    let case = dir.join("case.toml");
    std::fs::write(&case, format!("{scenario}\n[guards]\n{guards}\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dibble"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_stopped(dir: &Path, code: i32, stderr: &str, expected: &[&str]) {
    assert_eq!(code, 3, "exit code of an unstable run; stderr: {stderr}");
    for part in expected {
        assert!(stderr.contains(part), "missing \"{part}\" in: {stderr}");
    }
    let frame = dir.join("out").join("unstable.vtu");
    assert!(
        stderr.contains(&format!("diagnostic frame: {}", frame.display())) && frame.exists(),
        "{stderr}"
    );
}

#[test]
fn a_particle_leaving_the_domain_stops_the_run() {
    let dir = temp_dir("domain");
    let (code, stderr) = run(&dir, TUNNEL, "every = 1\nenergy = false");
    assert_stopped(
        &dir,
        code,
        &stderr,
        &[
            "unstable at step 2, particle 0: left the guarded domain [-0.0500, -0.0500, -0.0300]–[0.0600, 0.0600, 0.0800] m",
            "speed ",
            // Thrown up through the floor at thousands of m/s, it went through the lid too.
            "on its way out it crossed wall \"bin.zmax\": it likely passed through the wall because the time step (2.000e-3 s) is too large",
            "widen the domain in [guards]: domain_margin",
        ],
    );
    // An explicit box is honoured.
    let (code, stderr) = run(
        &dir,
        TUNNEL,
        "every = 1\nenergy = false\ndomain_min = [-1.0, -1.0, -1.0]\ndomain_max = [1.0, 1.0, 20.0]",
    );
    assert_stopped(
        &dir,
        code,
        &stderr,
        &["left the guarded domain [-1.0000, -1.0000, -1.0000]–[1.0000, 1.0000, 20.0000] m"],
    );
}

#[test]
fn a_particle_rolling_out_of_the_domain_is_not_blamed_on_a_wall() {
    let dir = temp_dir("rolling");
    let (code, stderr) = run(&dir, ROLLING, "energy = false");
    assert_stopped(
        &dir,
        code,
        &stderr,
        &[
            "particle 0: left the guarded domain [-0.0305, -0.0305, -0.0300]–[0.0295, 0.0295, 0.0330] m: position (3.",
            "m past its x max, speed ",
            "widen the domain in [guards]: domain_margin (the default box, around the particles and walls at the start, grows by this fraction of its largest side on every side), domain_min and domain_max (a box of your own), or domain = false (no domain guard)",
        ],
    );
    for wrong in ["crossed wall", "passed through", "time step"] {
        let reason = stderr
            .lines()
            .find(|l| l.contains("left the guarded domain"))
            .unwrap();
        assert!(!reason.contains(wrong), "\"{wrong}\" in: {reason}");
    }
}

#[test]
fn energy_rising_without_work_stops_the_run() {
    let dir = temp_dir("energy");
    let (code, stderr) = run(&dir, STIFF, "every = 10");
    assert_stopped(
        &dir,
        code,
        &stderr,
        &[
            "unstable at step 20, particle 47: energy rose without work: kinetic + gravitational energy",
            "exceeds the start plus the work of moving walls (0.0000e0 J)",
            "fastest particle 47 at",
            "the time step (5.700e-4 s) is likely too large or the contact or bond stiffness too high",
        ],
    );
    // Without the energy guard the same run goes on until a particle flies off; it must
    // still end in a clean report, never a panic.
    let (code, stderr) = run(&dir, STIFF, "every = 10\nenergy = false");
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("unstable at step") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

#[test]
fn guard_settings_are_checked() {
    let dir = temp_dir("settings");
    for (guards, expected) in [
        ("energy_tolerance = 0.0", "key 'guards.energy_tolerance': found 0, expected a fraction > 0"),
        ("domain_min = [0.0, 0.0, 0.0]", "key 'guards.domain_max': found nothing"),
        ("domain_min = [0.0, 0.0, 0.0]\ndomain_max = [1.0, -1.0, 1.0]", "key 'guards.domain_max': found [1.0, -1.0, 1.0], expected finite coordinates, each > domain_min"),
        ("energy_allowance_j = -1.0", "key 'guards.energy_allowance_j': found -1"),
        ("colour = 3", "unknown field `colour`"),
    ] {
        let (code, stderr) = run(&dir, TUNNEL, guards);
        assert_eq!(code, 1, "{guards}: {stderr}");
        assert!(stderr.contains("case.toml") && stderr.contains(expected), "{guards}: {stderr}");
    }
}
