//! The drop experiment end to end on a reduced bed: it runs, conserves the pot's mass, reads
//! an impact on the film, and a higher drop hits harder.

use dibble::experiments::{self, RunOptions};
use dibble::scenario::Scenario;
use std::path::Path;

fn scenario(height: f64, cache: &Path) -> Scenario {
    let text = format!(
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
[drop.soil]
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
    );
    Scenario::from_str(
        &text,
        "drop-reduced.toml",
        Path::new(env!("CARGO_MANIFEST_DIR")),
        None,
    )
    .expect("valid scenario")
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
