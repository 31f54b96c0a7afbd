//! Letting the far bed sleep (`drop.soil_sleeps_beyond`) during a drop: with the sleepers
//! 45 mm from the pot (1.5 × the bed's depth) the impact force, the film's reading, the
//! rebound and the bounce height stay within 0.5 % of the fully live bed while a third of the
//! bed never wakes (measured: 0.004 % at most, 2 191 of 3 434 soil spheres woken); sleepers
//! 10 mm away stiffen the bed enough to show (the bounce height by 16 %).
//!
//! At 10 % of the Rayleigh time: at 20 % this drop is chaotic (a 1 µm higher release moves
//! the peak force by 1.7 % and the bounce height by 3 %), so no change could be held to
//! 0.5 % there; at 10 % the same 1 µm changes nothing in the fifth digit.
//!
//! The pot's bonds are made strong enough, and their yield with them, that it stays whole:
//! pieces broken off fly across the bed and rightly wake it, which would leave no far bed to
//! compare on a bed this small. The pot is packed of 2 mm spheres (619 of them, where the
//! shipped pot has 2 376 of 1.3 mm), which keeps the five drops short; what sleeping changes
//! is at the bed, not in the pot.

use dibble::experiments::{self, RunOptions};
use dibble::scenario::Scenario;
use serde_json::{Map, Value};
use std::path::Path;

/// A drop from 350 mm onto a 160 × 160 × 30 mm bed, stopped at the rebound's apex.
fn scenario(sleeps_beyond: f64, dir: &Path) -> Scenario {
    scenario_of("bounce", 0.3, sleeps_beyond, 0.0, dir)
}

/// As [`scenario`], of `kind` ("bounce" or "drop"), run for at most `duration`, with woken
/// soil slower than `sleeps_again_below` put back to sleep.
fn scenario_of(
    kind: &str,
    duration: f64,
    sleeps_beyond: f64,
    sleeps_again_below: f64,
    dir: &Path,
) -> Scenario {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/pot-72cell.toml");
    let model = std::fs::read_to_string(shipped)
        .unwrap()
        .replace("tensile_strength = 7500.0", "tensile_strength = 1e6")
        .replace("shear_strength = 7500.0", "shear_strength = 1e6")
        .replace("tensile_yield = 2840.0", "tensile_yield = 1e6")
        .replace("shear_yield = 2840.0", "shear_yield = 1e6");
    for key in [
        "tensile_strength",
        "shear_strength",
        "tensile_yield",
        "shear_yield",
    ] {
        assert!(model.contains(&format!("{key} = 1e6")), "{key} not set");
    }
    std::fs::create_dir_all(dir).unwrap();
    let model_path = dir.join("pot-whole.toml");
    std::fs::write(&model_path, model).unwrap();
    let text = format!(
        r#"
name = "far-bed"
kind = "{kind}"
seed = 1
model = "{}"
[time]
duration = {duration}
rayleigh_fraction = 0.1
[drop]
height = 0.35
soil_sleeps_beyond = {sleeps_beyond}
soil_sleeps_again_below = {sleeps_again_below}
cache_dir = "{}"
[drop.pot]
radius = 0.002
[drop.soil]
length = 0.16
width = 0.16
depth = 0.03
[drop.film]
frame_rate_hz = 0.0
[guards]
max_overlap_ratio = 0.8
[solver]
wake_speed = inf
[output]
frame_interval = 0.0
series_interval = 0.002
"#,
        model_path.display(),
        dir.join("cache").display()
    );
    Scenario::from_str(
        &text,
        "far-bed.toml",
        Path::new(env!("CARGO_MANIFEST_DIR")),
        None,
    )
    .expect("valid scenario")
}

const COMPARED: [&str; 4] = [
    "impact_force_peak_n",
    "impact_force_sensor_n",
    "restitution",
    "bounce_height_mm",
];

/// Largest relative change of the compared observables, and which.
fn largest_change(live: &Map<String, Value>, other: &Map<String, Value>) -> (f64, &'static str) {
    COMPARED
        .iter()
        .map(|&key| {
            let (a, b) = (live[key].as_f64().unwrap(), other[key].as_f64().unwrap());
            ((b / a - 1.0).abs(), key)
        })
        .fold((0.0, ""), |m, c| if c.0 > m.0 { c } else { m })
}

#[test]
fn a_sleeping_far_bed_changes_no_observable_beyond_half_a_percent() {
    let dir = std::env::temp_dir().join(format!("dibble-far-bed-{}", std::process::id()));
    let run = |beyond: f64| {
        let out = dir.join(format!("beyond-{beyond}"));
        experiments::run(&scenario(beyond, &dir), &out, &RunOptions::default())
            .unwrap()
            .observables
    };
    let live = run(0.0);
    let far = run(0.045);
    let near = run(0.01);
    let soil = live["soil_particles"].as_f64().unwrap();
    for o in [&live, &far, &near] {
        assert!(
            o["restitution"].as_f64().unwrap() > 0.1,
            "no rebound: {o:?}"
        );
        assert_eq!(
            o["bonds_broken"].as_u64().unwrap(),
            0,
            "the pot broke: {o:?}"
        );
    }
    assert_eq!(live["soil_particles_woken"].as_f64().unwrap(), soil);
    let woken = far["soil_particles_woken"].as_f64().unwrap();
    assert!(
        woken < 0.8 * soil,
        "{woken} of {soil} soil spheres woke: the far bed did not sleep"
    );
    let (change, key) = largest_change(&live, &far);
    let (near_change, near_key) = largest_change(&live, &near);
    eprintln!(
        "woken {woken} of {soil}; largest change 45 mm away {:.3} % ({key}), 10 mm away {:.3} % ({near_key})",
        100.0 * change,
        100.0 * near_change
    );
    assert!(
        change < 0.005,
        "sleepers 45 mm away moved {key} by {:.2} %",
        100.0 * change
    );
    // The comparison can see a fixed boundary: one a third as far away does show.
    assert!(
        near_change > 0.005,
        "sleepers 10 mm away changed nothing beyond 0.5 % (largest: {near_key}, {:.2} %)",
        100.0 * near_change
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pot centre's height at each apex (vz turning from up to down) after the first
/// contact, above its height at that contact, from a run's `series.csv`, m.
fn apexes(out: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    // Columns: time, centre z, centre vz, pot–soil force, ...
    let first = rows.iter().position(|r| r[3] > 0.0).expect("the pot lands");
    let z0 = rows[first][1];
    rows[first..]
        .windows(2)
        .filter(|w| w[0][2] > 0.0 && w[1][2] <= 0.0)
        .map(|w| w[0][1].max(w[1][1]) - z0)
        .collect()
}

/// Woken soil put back to sleep once still and far from the pot
/// (`drop.soil_sleeps_again_below`): the bed under the rebounding pot sleeps while the pot is
/// in the air and wakes as it comes down. Below 2 mm/s the second rebound, the first thing
/// this can change, stays within 0.5 % of the run with the woken bed kept awake (measured:
/// +0.16 %, 482 of the 3 434 soil spheres awake on average against 2 358; what follows the
/// second landing, the pot tumbling, is a draw). With the shipped pot's 1.3 mm spheres it
/// moved by +0.03 % (a release 1 µm higher moves it by 0.2 %), below 5 mm/s by +0.29 % and
/// below 1 cm/s by −0.58 %: the bed still rings that fast. The coarse, elastic pot rebounds
/// higher than the shipped one, so the run goes on to 0.6 s for its second rebound.
#[test]
fn soil_put_back_to_sleep_changes_no_observable_beyond_half_a_percent() {
    let dir = std::env::temp_dir().join(format!("dibble-sleep-again-{}", std::process::id()));
    let run = |again: f64| {
        let out = dir.join(format!("again-{again}"));
        let mut s = scenario_of("drop", 0.6, 0.045, again, &dir);
        s.spec.output.series_interval = 1e-5;
        let o = experiments::run(&s, &out, &RunOptions::default())
            .unwrap()
            .observables;
        (o, apexes(&out))
    };
    let (awake, awake_apexes) = run(0.0);
    let (again, again_apexes) = run(0.002);
    for o in [&awake, &again] {
        assert_eq!(
            o["bonds_broken"].as_u64().unwrap(),
            0,
            "the pot broke: {o:?}"
        );
    }
    let mean = |o: &Map<String, Value>| o["soil_awake_mean"].as_f64().unwrap();
    assert!(
        mean(&again) < 0.6 * mean(&awake),
        "awake on average: {} kept awake, {} put back to sleep",
        mean(&awake),
        mean(&again)
    );
    let (change, key) = largest_change(&awake, &again);
    assert!(
        change < 0.005,
        "putting the bed back to sleep moved {key} by {:.2} %",
        100.0 * change
    );
    assert!(
        awake_apexes.len() >= 2 && again_apexes.len() >= 2,
        "two rebounds: {awake_apexes:?} {again_apexes:?}"
    );
    let second = again_apexes[1] / awake_apexes[1] - 1.0;
    assert!(
        second.abs() < 0.005,
        "putting the bed back to sleep moved the second rebound by {:.2} % ({:?} against {:?})",
        100.0 * second,
        again_apexes,
        awake_apexes
    );
    eprintln!(
        "awake on average {:.0} and {:.0} of {}; second rebound {:.3} and {:.3} mm",
        mean(&awake),
        mean(&again),
        awake["soil_particles"],
        1e3 * awake_apexes[1],
        1e3 * again_apexes[1]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
