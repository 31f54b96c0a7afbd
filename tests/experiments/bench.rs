//! The bench kind: several tests with one model as one run. Each test's observables come out
//! under its name, equal to the test's own run with the bench's model; a setting of the
//! bench's model (what a calibration's factor writes) reaches every test; its replicate
//! varies every test's seeds; bad bench tables are refused with the key.

use dibble::batch::overrides::{BaseScenario, Override, TargetPath};
use dibble::experiments::{self, RunOptions};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn model_file() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/pot-72cell.toml")
        .display()
        .to_string()
}

/// A short drop of a coarse pot (2 mm spheres) on the smallest bed, as a scenario file in
/// `dir`.
fn write_drop(dir: &Path, cache: &Path) -> PathBuf {
    let text = format!(
        r#"name = "drop-tiny"
kind = "drop"
seed = 1
model = "{}"
[time]
duration = 0.03
rayleigh_fraction = 0.2
[drop]
height = 0.05
cache_dir = "{}"
[drop.pot]
radius = 0.002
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
series_interval = 0.005
"#,
        model_file(),
        cache.display()
    );
    let path = dir.join("drop-tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn bench_text(extra_bench: &str, tests: &str) -> String {
    format!(
        "name = \"bench-tiny\"\nkind = \"bench\"\nseed = 1\nmodel = \"{}\"\n[time]\nduration = 1.0\n[bench]\n{extra_bench}\n{tests}",
        model_file()
    )
}

const TWO_DROPS: &str = r#"
[[bench.test]]
name = "low"
scenario = "drop-tiny.toml"

[[bench.test]]
name = "high"
scenario = "drop-tiny.toml"
set = { "drop.height" = 0.15 }
"#;

#[test]
fn a_bench_reports_each_test_as_its_own_run_and_carries_its_model_to_all() {
    let dir = scratch("two");
    let cache = dir.join("cache");
    let drop = write_drop(&dir, &cache);
    let bench_path = dir.join("bench.toml");
    std::fs::write(&bench_path, bench_text("", TWO_DROPS)).unwrap();

    // A factor written into the bench's model, as a calibration does.
    let gamma = TargetPath::parse("interaction.pot/soil.surface_energy").unwrap();
    let base = BaseScenario::load(&bench_path).unwrap();
    let resolved = base
        .resolve(&[Override::number(gamma.clone(), 0.3)])
        .unwrap();
    let bench = experiments::run(
        &resolved.scenario,
        &dir.join("bench"),
        &RunOptions::default(),
    )
    .unwrap();
    let o = &bench.observables;
    assert_eq!(o["tests"], serde_json::json!(["low", "high"]));

    // Each test alone, with the same model setting.
    let alone = |height: f64, out: &str| {
        let base = BaseScenario::load(&drop).unwrap();
        let resolved = base
            .resolve(&[
                Override::number(gamma.clone(), 0.3),
                Override::number(TargetPath::parse("drop.height").unwrap(), height),
            ])
            .unwrap();
        experiments::run(&resolved.scenario, &dir.join(out), &RunOptions::default())
            .unwrap()
            .observables
    };
    for (name, height) in [("low", 0.05), ("high", 0.15)] {
        let own = alone(height, name);
        for key in [
            "impact_force_peak_n",
            "matrix_loss_pct",
            "bounce_height_mm",
            "drop_height_m",
        ] {
            assert_eq!(
                o[&format!("{name}.{key}")],
                own[key],
                "{name}.{key}: the bench's test differs from the test run alone"
            );
        }
    }
    let peak = |name: &str| o[&format!("{name}.impact_force_peak_n")].as_f64().unwrap();
    assert!(peak("high") > peak("low"), "a higher drop hits harder");

    // Without the setting the tests run with the model as written: another impact.
    let plain = experiments::run(
        &base.resolve(&[]).unwrap().scenario,
        &dir.join("plain"),
        &RunOptions::default(),
    )
    .unwrap();
    assert_ne!(
        plain.observables["low.impact_force_peak_n"], o["low.impact_force_peak_n"],
        "the bench's model setting must reach its tests"
    );

    // Another replicate packs another pot in every test.
    let other = base
        .resolve(&[
            Override::number(gamma, 0.3),
            Override {
                path: TargetPath::parse("bench.replicate").unwrap(),
                value: toml::Value::Integer(1),
            },
        ])
        .unwrap();
    let replicate = experiments::run(
        &other.scenario,
        &dir.join("replicate"),
        &RunOptions::default(),
    )
    .unwrap();
    for name in ["low", "high"] {
        let key = format!("{name}.impact_force_peak_n");
        assert_ne!(
            replicate.observables[&key], o[&key],
            "{key}: replicate 1 is replicate 0"
        );
    }
    assert!(dir.join("bench/bench_results.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_bench_tables_are_refused_with_their_key() {
    let dir = scratch("bad");
    write_drop(&dir, &dir.join("cache"));
    let load = |text: String| {
        let path = dir.join("b.toml");
        std::fs::write(&path, text).unwrap();
        match Scenario::load(&path) {
            Ok(s) => dibble::experiments::bench::resolve_tests(
                &s,
                &s.settings
                    .as_any()
                    .downcast_ref::<dibble::experiments::bench::BenchSettings>()
                    .unwrap()
                    .bench,
            )
            .map(|_| ()),
            Err(e) => Err(e),
        }
    };
    let cases = [
        (bench_text("", ""), "key 'bench.test': no tests"),
        (bench_text("runs = 2", TWO_DROPS), "unknown field `runs`"),
        (
            bench_text("", &TWO_DROPS.replace("\"high\"", "\"low\"")),
            "key 'bench.test[1].name': \"low\" is used twice",
        ),
        (
            bench_text("", &TWO_DROPS.replace("\"high\"", "\"hi gh\"")),
            "key 'bench.test[1].name': found \"hi gh\"",
        ),
        (
            bench_text("", &TWO_DROPS.replace("drop.height", "drop.heigth")),
            "bench.test[1] (\"high\"): key 'set'",
        ),
        (
            bench_text(
                "",
                &TWO_DROPS.replace(
                    "scenario = \"drop-tiny.toml\"\n\n[[",
                    "scenario = \"missing.toml\"\n\n[[",
                ),
            ),
            "bench.test[0] (\"low\"): key 'scenario'",
        ),
        (
            bench_text("", TWO_DROPS).replace("duration = 1.0", "duration = 0.01"),
            "longer than the bench's time.duration 0.01 s",
        ),
    ];
    for (text, expected) in cases {
        let e = load(text).unwrap_err();
        assert!(e.contains(expected), "expected «{expected}» in: {e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bench_s_hash_follows_its_tests_files() {
    let dir = scratch("hash");
    let drop = write_drop(&dir, &dir.join("cache"));
    let bench_path = dir.join("bench.toml");
    std::fs::write(&bench_path, bench_text("", TWO_DROPS)).unwrap();
    let resolve = || {
        BaseScenario::load(&bench_path)
            .unwrap()
            .resolve(&[])
            .unwrap()
    };
    let before = resolve();
    assert!(
        before.text.contains("# bench.test low: drop-tiny.toml ")
            && before.text.contains("# bench.test high: drop-tiny.toml "),
        "{}",
        before.text
    );
    assert_eq!(resolve().hash, before.hash, "the same files, the same hash");
    // A test's file changed: a cached result of the bench must not serve.
    let text = std::fs::read_to_string(&drop).unwrap();
    std::fs::write(
        &drop,
        text.replace("series_interval = 0.005", "series_interval = 0.004"),
    )
    .unwrap();
    assert_ne!(resolve().hash, before.hash);
    std::fs::remove_dir_all(&dir).ok();
}
