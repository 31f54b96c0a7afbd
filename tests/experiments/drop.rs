//! The drop experiment end to end on a reduced bed: it runs, conserves the pot's mass, reads
//! an impact on the film, a higher drop hits harder, a sampled film reads no more than the
//! pot's momentum allows, and at a fifth of the Rayleigh time the adaptive step's split
//! impacts pass the overlap guard the plain step trips, dropping as a tenth does.

use dibble::experiments::{self, RunOptions};
use dibble::scenario::Scenario;
use std::path::Path;

fn scenario(height: f64, cache: &Path) -> Scenario {
    scenario_with(height, cache, "")
}

/// The reduced drop with `extra` appended to its `[drop]` table.
fn scenario_with(height: f64, cache: &Path, extra: &str) -> Scenario {
    parse(&scenario_text(height, cache, extra))
}

fn parse(text: &str) -> Scenario {
    Scenario::from_str(
        text,
        "drop-reduced.toml",
        Path::new(env!("CARGO_MANIFEST_DIR")),
        None,
    )
    .expect("valid scenario")
}

/// A coarse pot (2 mm spheres, about a third of the shipped 1.3 mm pot's): the trends and the
/// bookkeeping these tests check do not need the fine packing, and it runs five times faster.
const COARSE_POT: &str = "[drop.pot]\nradius = 0.002\n";

fn scenario_text(height: f64, cache: &Path, extra: &str) -> String {
    format!(
        r#"
name = "drop-reduced"
kind = "drop"
seed = 1
model = "models/pot-72cell.toml"
[time]
duration = 0.12
rayleigh_fraction = 0.2
[drop]
height = {height}
cache_dir = "{}"
{extra}
{COARSE_POT}[drop.soil]
length = 0.07
width = 0.07
depth = 0.024
[drop.film]
frame_rate_hz = 0.0
[guards]
max_overlap_ratio = 0.8
[output]
frame_interval = 0.0
series_interval = 0.002
"#,
        cache.display()
    )
}

#[test]
fn higher_drop_hits_harder_and_mass_is_conserved() {
    let dir = std::env::temp_dir().join(format!("dibble-drop-{}", std::process::id()));
    let cache = dir.join("cache");
    let mut peaks = Vec::new();
    let mut losses = Vec::new();
    for h in [0.05, 0.35] {
        let out = dir.join(format!("h{h}"));
        let s = experiments::run(&scenario(h, &cache), &out, &RunOptions::default()).unwrap();
        let o = &s.observables;
        let peak = o["impact_force_peak_n"].as_f64().unwrap();
        let sensor = o["impact_force_sensor_n"].as_f64().unwrap();
        let mass = o["pot_mass_kg"].as_f64().unwrap();
        let loss = o["matrix_loss_pct"].as_f64().unwrap();
        assert!(
            (mass / (357.0 * 42e-6) - 1.0).abs() < 1e-9,
            "pot mass {mass}"
        );
        assert!(
            peak > 0.0 && (sensor - peak).abs() < 1e-9 * peak.max(1.0),
            "every-step film reads the true force: {sensor} vs {peak}"
        );
        assert!((0.0..=100.0).contains(&loss));
        assert!(out.join("film_peak_map.svg").exists() && out.join("summary.json").exists());
        peaks.push(peak);
        losses.push(loss);
    }
    assert!(
        losses[1] >= losses[0],
        "matrix loss {losses:?} must not shrink with height"
    );
    assert!(
        peaks[1] > peaks[0],
        "impact force {:?} must grow with height",
        peaks
    );
}

#[test]
fn a_whole_seedling_lands_harder_than_its_pot_and_its_shoot_is_not_weighed_as_matrix() {
    let dir = std::env::temp_dir().join(format!("dibble-drop-seedling-{}", std::process::id()));
    let cache = dir.join("cache");
    let pot = 357.0 * 42e-6;
    let shoot = 0.005;
    // The shipped 1.3 mm pot: the coarse one carries the shoot on too few anchor spheres to
    // pass its mass on to the first peak (1.04× instead of 1.1–1.2×).
    let run = |name: &str, extra: &str| {
        let s = parse(&scenario_text(0.25, &cache, extra).replace(COARSE_POT, ""));
        experiments::run(&s, &dir.join(name), &RunOptions::default()).unwrap()
    };
    let alone = run("pot", "");
    let whole = run(
        "seedling",
        &format!("seedling = {{ shoot_mass = {shoot} }}"),
    );
    let get = |s: &dibble::run::Summary, key: &str| s.observables[key].as_f64().unwrap();
    // The tracked body is the whole seedling; the shoot is said apart.
    assert!((get(&alone, "pot_mass_kg") / pot - 1.0).abs() < 1e-9);
    assert!((get(&whole, "pot_mass_kg") / (pot + shoot) - 1.0).abs() < 1e-9);
    assert!((get(&whole, "shoot_mass_kg") / shoot - 1.0).abs() < 1e-12);
    assert!(alone.observables.get("shoot_mass_kg").is_none());
    // A third more mass at the same speed: a harder landing (Hertz: F ∝ m^(3/5) at one speed,
    // 1.19× for the whole body; the shoot sits inside the pot, so somewhat less is seen).
    let (f_pot, f_whole) = (
        get(&alone, "impact_force_peak_n"),
        get(&whole, "impact_force_peak_n"),
    );
    assert!(
        f_whole > 1.05 * f_pot && f_whole < 1.35 * f_pot,
        "whole seedling {f_whole} N against the pot's {f_pot} N"
    );
    // The balance weighs the substrate: the shoot, held by the anchor, never counts as held
    // matrix, so the loss stays between 0 and 100 % of the substrate.
    let loss = get(&whole, "matrix_loss_pct");
    assert!((0.0..100.0).contains(&loss), "matrix loss {loss} %");
}

#[test]
fn a_bonded_drop_is_bitwise_identical_on_one_and_two_threads() {
    let dir = std::env::temp_dir().join(format!("dibble-drop-threads-{}", std::process::id()));
    let cache = dir.join("cache");
    let run = |threads: usize| {
        let out = dir.join(format!("t{threads}"));
        let s = scenario(0.2, &cache);
        let summary = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| experiments::run(&s, &out, &RunOptions::default()).unwrap());
        (
            serde_json::to_string(&summary.observables).unwrap(),
            std::fs::read_to_string(out.join("series.csv")).unwrap(),
        )
    };
    // The first run builds and caches the bed and the pot, the second reads them back: the
    // snapshot has to be exact as well.
    let one = run(1);
    let two = run(2);
    assert_eq!(one.0, two.0, "observables differ between 1 and 2 threads");
    assert_eq!(one.1, two.1, "series differ between 1 and 2 threads");
}

#[test]
fn a_film_at_100_hz_reads_what_the_impulse_allows_not_the_peak() {
    let dir = std::env::temp_dir().join(format!("dibble-drop-ceiling-{}", std::process::id()));
    let cache = dir.join("cache");
    let text = scenario_text(0.25, &cache, "").replace(
        "frame_rate_hz = 0.0",
        "frame_rate_hz = 100.0\nsampling = \"scan\"",
    );
    let s = experiments::run(&parse(&text), &dir.join("run"), &RunOptions::default()).unwrap();
    let o = &s.observables;
    let number = |k: &str| {
        o[k].as_f64()
            .unwrap_or_else(|| panic!("{k}: {:?}", o.get(k)))
    };
    let (reading, ceiling, peak) = (
        number("impact_force_sensor_phase_mean_n"),
        number("film_reading_ceiling_n"),
        number("impact_force_peak_n"),
    );
    let (mass, speed, e) = (
        number("pot_mass_kg"),
        number("impact_speed_m_s"),
        number("restitution"),
    );
    println!(
        "250 mm, 100 Hz: reading {reading:.3} N, ceiling {ceiling:.3} N, true peak {peak:.3} N (e {e:.3})"
    );
    assert_eq!(number("film_frame_rate_hz"), 100.0);
    assert!(
        (ceiling - (100.0 * mass * speed * (1.0 + e) + 2.0 * mass * 9.81)).abs() < 1e-9,
        "ceiling {ceiling}"
    );
    // The reading stays at the ceiling and well below the true peak: the impulse per frame
    // sets it. The ceiling bounds the net force; the film senses compression only, and the
    // pot's adhesion to the soil (its γ) adds the compression that balances its pull,
    // hence 2 % of room (the reading comes within 0.1 % of the ceiling here).
    assert!(
        reading <= 1.02 * ceiling,
        "{reading} N above the ceiling {ceiling} N"
    );
    assert!(
        reading >= 0.9 * ceiling,
        "{reading} N far below the ceiling {ceiling} N"
    );
    assert!(
        reading < 0.8 * peak,
        "{reading} N against a peak of {peak} N"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn split_impacts_pass_the_overlap_guard_that_the_plain_step_trips_and_drop_as_the_fine_step() {
    // The shipped pot (1.3 mm spheres) at a fifth of its Rayleigh time on a small bed: a
    // pinched pot sphere overlaps its neighbour by more than half its radius at the impact. With the adaptive
    // step the impact's steps are split, and the drop is the one at a tenth.
    let dir = std::env::temp_dir().join(format!("dibble-drop-split-{}", std::process::id()));
    let cache = dir.join("cache");
    let text = |step: &str| {
        scenario_text(0.1, &cache, "")
            .replace(COARSE_POT, "")
            .replace("duration = 0.12", "duration = 0.03")
            .replace("max_overlap_ratio = 0.8", "max_overlap_ratio = 0.5")
            .replace(
                "length = 0.07\nwidth = 0.07\ndepth = 0.024",
                "length = 0.05\nwidth = 0.05\ndepth = 0.018",
            )
            .replace("rayleigh_fraction = 0.2", step)
    };
    let run = |step: &str, name: &str| {
        experiments::run(&parse(&text(step)), &dir.join(name), &RunOptions::default())
    };
    let plain = run("rayleigh_fraction = 0.2", "plain");
    let err = plain
        .expect_err("the plain step trips the guard")
        .to_string();
    assert!(
        err.contains("overlap") && err.contains("limit 50 %"),
        "{err}"
    );
    let split = run("rayleigh_fraction = 0.2\nsteps_per_contact = 8.0", "split").unwrap();
    let fine = run("rayleigh_fraction = 0.1", "fine").unwrap();
    let stats = split.substeps.expect("the split run reports its sub-steps");
    eprintln!("split drop: {stats:?}");
    assert!(
        stats.split_steps > 0 && stats.split_steps < stats.steps / 2,
        "{stats:?}"
    );
    for (key, tolerance) in [("impact_force_peak_n", 0.005), ("restitution", 0.01)] {
        let (a, b) = (
            split.observables[key].as_f64().unwrap(),
            fine.observables[key].as_f64().unwrap(),
        );
        eprintln!("{key}: split {a}, fine {b}");
        assert!(
            (a / b - 1.0).abs() < tolerance,
            "{key}: split {a}, fine {b}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
