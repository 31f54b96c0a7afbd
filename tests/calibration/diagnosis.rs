//! The compare → diagnose → add-effect loop on data with a hidden effect: synthetic
//! measurements of the coarse drop (scenarios/loop/) from truths that carry air drag, a
//! yielding soil surface or a moisture change are diagnosed against the baseline model, which
//! must fail, rank the hidden effect first, recover its strength and, with it re-calibrated,
//! come down to the noise; data from the baseline itself must report nothing missing, and data
//! from a heavier pot must say "re-calibrate". Every run goes through the batch runner, so the
//! cases share the baseline's runs.

use dibble::diagnosis::compare::{compare, Comparison};
use dibble::diagnosis::diagnose::{diagnose, DiagnoseOptions, Verdict};
use dibble::diagnosis::engine::{Engine, EngineOptions};
use dibble::diagnosis::ledger;
use dibble::diagnosis::measurements::Measurements;
use dibble::diagnosis::model_file::ComparisonModel;
use dibble::diagnosis::synth::synthesize;
use std::path::{Path, PathBuf};

fn loop_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/loop")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-loop-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn executor() -> &'static dibble::batch::runner::Executor<'static> {
    &dibble::batch::runner::dem_executor
}

/// Synthetic data (3 % noise, seed 1) from the truth model `file`.
fn data_from(truth_file: &str, runs: &Path) -> Measurements {
    let truth = ComparisonModel::load(&loop_dir().join(truth_file)).unwrap();
    let conditions =
        Measurements::read_conditions(&loop_dir().join("conditions-coarse.csv")).unwrap();
    let engine = Engine::new(&truth, runs, &EngineOptions::default(), executor()).unwrap();
    let mut data = synthesize(&engine, &truth.baseline(), &conditions, 0.03, 1).unwrap();
    data.file = format!("synthetic from {truth_file}");
    data
}

#[test]
fn hidden_effects_are_found_and_nulls_are_not() {
    let dir = scratch("diagnose");
    let runs = dir.join("runs");
    let ledger_file = dir.join("ledger.csv");
    let model = ComparisonModel::load(&loop_dir().join("model-coarse.toml")).unwrap();
    // One confirmation of two Levenberg–Marquardt steps keeps the suite quick.
    let options = DiagnoseOptions {
        confirm: 1,
        iterations: 2,
        ..DiagnoseOptions::default()
    };
    // (truth, hidden effect, its strength in the truth, tolerance on the recovered strength)
    let hidden = [
        ("truth-air-drag.toml", "air_drag", 8.0, 0.3),
        (
            "truth-plastic-soil.toml",
            "plastic_soil_surface",
            150.0,
            0.3,
        ),
        ("truth-moisture.toml", "moisture", 2.0, 0.3),
    ];
    for (truth, effect, strength, tolerance) in hidden {
        let data = data_from(truth, &runs);
        let engine = Engine::new(&model, &runs, &EngineOptions::default(), executor()).unwrap();
        // Air drag is found on the 50, 250 and 350 mm drops and must predict the 150 mm one.
        let (data, held_out) = if effect == "air_drag" {
            let (fitted, held, _) = data
                .split(&["drop@height_mm=150".to_string()], "--hold-out")
                .unwrap();
            (fitted, Some(held))
        } else {
            (data, None)
        };
        let options = DiagnoseOptions {
            held_out: held_out.clone(),
            ..options.clone()
        };
        let d = diagnose(&engine, &data, &options).unwrap();
        // The baseline fails these data.
        assert!(
            !d.baseline.failing().is_empty() && d.baseline.chi2_per_point() > 2.0,
            "{truth}: the baseline should fail, χ²/point {}",
            d.baseline.chi2_per_point()
        );
        // The hidden effect ranks first, is confirmed, and its strength is recovered.
        assert_eq!(
            d.candidates[0].effect.schema.name, effect,
            "{truth}: {}",
            d.verdict_text
        );
        assert_eq!(
            d.verdict,
            Verdict::AddEffect(effect.into()),
            "{truth}: {}",
            d.verdict_text
        );
        let confirmed = d.confirmations.iter().find(|c| c.confirmed).unwrap();
        let fitted = confirmed.with_effect.variant.effects.last().unwrap();
        assert_eq!(fitted.schema.name, effect);
        let found = fitted.strength();
        assert!(
            (found - strength).abs() <= tolerance * strength,
            "{truth}: strength {found} against the truth's {strength}"
        );
        // Added and re-calibrated, the error falls to the noise (χ² per point about 1).
        let after = confirmed.with_effect.comparison.chi2_per_point();
        assert!(
            after < 2.0,
            "{truth}: χ²/point {after} after adding {effect}"
        );
        // What was held out is predicted, and better with the effect than without.
        if held_out.is_some() {
            let with = confirmed.with_effect.held_out.as_ref().unwrap();
            let without = d.recalibrated.as_ref().unwrap().held_out.as_ref().unwrap();
            assert_eq!(with.residuals.len(), 2);
            assert!(
                with.chi2_per_point() < 2.0 && with.chi2() < without.chi2(),
                "{truth}: held-out χ² {} with {effect}, {} without",
                with.chi2(),
                without.chi2()
            );
        }
        // The ledger shows the fall.
        let first = ledger::entry(
            &model,
            &model.baseline(),
            &data.file,
            &d.baseline,
            "",
            "test",
        )
        .unwrap();
        ledger::append(&ledger_file, first).unwrap();
        let last = ledger::entry(
            &model,
            &confirmed.with_effect.variant,
            &data.file,
            &confirmed.with_effect.comparison,
            "",
            "test",
        )
        .unwrap();
        ledger::append(&ledger_file, last).unwrap();
        let rows = ledger::read(&ledger_file).unwrap();
        let n = rows.len();
        assert!(rows[n - 1].chi2_per_point < 0.2 * rows[n - 2].chi2_per_point);
        assert_ne!(rows[n - 1].content_hash, rows[n - 2].content_hash);
    }
    // Null 1: the baseline's own data: nothing is missing.
    let data = data_from("model-coarse.toml", &runs);
    let engine = Engine::new(&model, &runs, &EngineOptions::default(), executor()).unwrap();
    let d = diagnose(&engine, &data, &options).unwrap();
    assert_eq!(d.verdict, Verdict::NothingMissing, "{}", d.verdict_text);
    // Null 2: a heavier pot is a parameter the model has: re-calibrate, add nothing.
    let data = data_from("truth-heavier-pot.toml", &runs);
    let d = diagnose(&engine, &data, &options).unwrap();
    assert_eq!(d.verdict, Verdict::Recalibrate, "{}", d.verdict_text);
    let refit = d.recalibrated.as_ref().unwrap();
    let mass = refit.variant.values[1];
    assert!(
        (mass - 0.0165).abs() < 0.05 * 0.0165,
        "re-fitted pot mass {mass}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_sets_predictions_beside_measurements_and_draws_them() {
    let dir = scratch("compare");
    let model = ComparisonModel::load(&loop_dir().join("model-coarse.toml")).unwrap();
    let data = data_from("truth-air-drag.toml", &dir.join("runs"));
    let engine = Engine::new(
        &model,
        &dir.join("runs"),
        &EngineOptions::default(),
        executor(),
    )
    .unwrap();
    let out = compare(&engine, &model.baseline(), &data, &dir.join("compare")).unwrap();
    let c: &Comparison = &out.comparison;
    assert_eq!(c.residuals.len(), 8);
    let chi2: f64 = c.residuals.iter().map(|r| r.z * r.z).sum();
    assert!((chi2 - c.chi2()).abs() < 1e-9 * chi2.max(1.0));
    for r in &c.residuals {
        // σ combines the measured SD with the replicates' standard error.
        let se = r.predicted.standard_error();
        assert!((r.sigma.powi(2) - r.measured_sigma.powi(2) - se * se).abs() < 1e-12);
        assert_eq!(r.predicted.n, 4);
    }
    // Drag-free, the model's pot lands harder than the data's at 350 mm.
    let top = c
        .residuals
        .iter()
        .find(|r| {
            r.measured.observable == "impact_force" && r.measured.conditions["height_mm"] == "350"
        })
        .unwrap();
    assert!(top.residual > 0.0, "{top:?}");
    for file in [
        "comparison.csv",
        "report.md",
        "predicted-vs-measured.svg",
        "z-vs-height_mm.svg",
        "drop-impact_force-vs-height_mm.svg",
    ] {
        assert!(dir.join("compare").join(file).exists(), "{file}");
    }
    // A second compare runs nothing again.
    let engine = Engine::new(
        &model,
        &dir.join("runs"),
        &EngineOptions::default(),
        executor(),
    )
    .unwrap();
    let again = compare(&engine, &model.baseline(), &data, &dir.join("compare")).unwrap();
    assert_eq!(again.executed, 0);
    assert_eq!(again.comparison.chi2(), c.chi2());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn model_files_and_measurements_are_checked_with_file_and_key() {
    let dir = scratch("errors");
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let scenario = loop_dir().join("drop-coarse.toml").display().to_string();
    let experiment = format!(
        "[[experiment]]\nname = \"drop\"\nscenario = \"{scenario}\"\nconditions.height_mm = {{ path = \"drop.height\", scale = 0.001 }}\nobservables.impact_force = \"impact_force_sensor_n\"\n"
    );
    let cases = [
        (format!("name = \"m\"\ncolour = 1\n{experiment}"), "unknown field `colour`"),
        (
            format!("name = \"m\"\n{experiment}[[effect]]\nname = \"air_drg\"\n"),
            "[[effect]] #1: key 'name': found \"air_drg\"",
        ),
        (
            format!("name = \"m\"\n{experiment}[[effect]]\nname = \"air_drag\"\ndrag = 1.0\n"),
            "key 'drag': unknown; the effect \"air_drag\" takes",
        ),
        (
            format!("name = \"m\"\n{experiment}[[parameter]]\nname = \"e\"\npath = \"interaction.pot/soil.restitution\"\nlow = 0.5\nhigh = 0.9\n"),
            "[[parameter]] #1 ('e'): key 'value': found 0.31, expected a value in [0.5, 0.9]",
        ),
        (
            format!("name = \"m\"\nvalues = {{ e = 0.3 }}\n{experiment}"),
            "key 'values': only a model that `extends` another",
        ),
    ];
    for (k, (text, expected)) in cases.iter().enumerate() {
        let path = write(&format!("m{k}.toml"), text);
        let e = ComparisonModel::load(&path).unwrap_err();
        assert!(
            e.contains(&path.display().to_string()) && e.contains(expected),
            "{e}\nexpected {expected}"
        );
    }
    // Measurements naming what the model does not know.
    let model =
        ComparisonModel::load(&write("ok.toml", &format!("name = \"m\"\n{experiment}"))).unwrap();
    let data = Measurements::parse(
        "m.csv",
        b"experiment,observable,height_mm,value\ndrop,impact_force,350,7.9\ndrop,rebound,350,0.3\n",
    )
    .unwrap();
    let e = data
        .check_names(
            &model.experiment_names(),
            &|x| model.observable_names(x),
            &model.origin,
        )
        .unwrap_err();
    assert!(
        e.contains("m.csv: line 3: column 'observable': found \"rebound\""),
        "{e}"
    );
    let data = Measurements::parse(
        "m.csv",
        b"experiment,observable,speed_kmh,value\ndrop,impact_force,1.25,7.9\n",
    )
    .unwrap();
    let engine = Engine::new(
        &model,
        &dir.join("runs"),
        &EngineOptions::default(),
        executor(),
    )
    .unwrap();
    let e = compare(&engine, &model.baseline(), &data, &dir.join("c"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("condition 'speed_kmh'") && e.contains("maps no such condition"),
        "{e}"
    );
    // The command line says so and exits non-zero.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dibble"))
        .args([
            "compare",
            &dir.join("ok.toml").display().to_string(),
            "/no/such.csv",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such.csv: cannot read measurements"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dibble"))
        .arg("effects")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "air_drag",
        "plastic_soil_surface",
        "moisture",
        "pot_mass_bias",
        "film_frame_rate",
    ] {
        assert!(text.contains(name), "{name} missing from `dibble effects`");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn rows_of_one_measured_test_go_to_the_set_up_that_reads_them() {
    let dir = scratch("route");
    let scenario = loop_dir().join("drop-coarse.toml").display().to_string();
    let pot = format!(
        "[[experiment]]\nname = \"drop\"\nscenario = \"{scenario}\"\nconditions.height_mm = {{ path = \"drop.height\", scale = 0.001 }}\nobservables.impact_force = \"impact_force_sensor_n\"\n"
    );
    let whole = |observable: &str| {
        format!(
            "[[experiment]]\nname = \"drop-whole-seedling\"\nmeasures = \"drop\"\nscenario = \"{scenario}\"\nfixed = {{ \"drop.seedling.shoot_mass\" = 0.003 }}\nconditions.height_mm = {{ path = \"drop.height\", scale = 0.001 }}\nobservables.{observable} = \"impact_force_sensor_n\"\n"
        )
    };
    let path = dir.join("m.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"m\"\n{pot}{}",
            whole("impact_force_whole_seedling")
        ),
    )
    .unwrap();
    let model = ComparisonModel::load(&path).unwrap();
    let data = Measurements::parse(
        "m.csv",
        b"experiment,observable,height_mm,value\ndrop,impact_force,350,7.87\ndrop,impact_force_whole_seedling,350,8.99\n",
    )
    .unwrap();
    let routed = model.route(data);
    let names: Vec<&str> = routed.rows.iter().map(|r| r.experiment.as_str()).collect();
    assert_eq!(names, ["drop", "drop-whole-seedling"]);
    routed
        .check_names(
            &model.experiment_names(),
            &|x| model.observable_names(x),
            &model.origin,
        )
        .unwrap();
    // The two rows are two conditions, and the whole seedling's runs carry its shoot.
    let points = dibble::diagnosis::compare::points_of(&routed);
    assert_eq!(points.len(), 2);
    let run = |name: &str| {
        let e = model.experiments.iter().find(|e| e.name == name).unwrap();
        model
            .scenario(&model.baseline(), e, &points[0].conditions, 0)
            .unwrap()
            .text
    };
    assert!(run("drop-whole-seedling").contains("shoot_mass = 0.003"));
    assert!(!run("drop").contains("shoot_mass"));
    // One measured row can go to one experiment only.
    std::fs::write(
        &path,
        format!("name = \"m\"\n{pot}{}", whole("impact_force")),
    )
    .unwrap();
    let e = ComparisonModel::load(&path).unwrap_err();
    assert!(
        e.contains("[[experiment]] #2 ('drop-whole-seedling'): key 'observables.impact_force'")
            && e.contains("the experiment 'drop' already reads it"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shipped_comparison_models_load_with_their_effects() {
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for name in [
        "model-bench-reduced.toml",
        "model-transplant-reduced.toml",
        "model-transplant-reduced-calibrated-pot.toml",
        "model-transplant-reduced-compacting.toml",
        "model-transplant-reduced-yielding.toml",
    ] {
        let model =
            ComparisonModel::load(&scenarios.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!model.experiments.is_empty(), "{name}");
    }
    let compacting =
        ComparisonModel::load(&scenarios.join("model-transplant-reduced-compacting.toml")).unwrap();
    let effects: Vec<&str> = compacting.effects.iter().map(|e| e.schema.name).collect();
    assert_eq!(effects, ["compacting_soil"]);
    let yielding =
        ComparisonModel::load(&scenarios.join("model-transplant-reduced-yielding.toml")).unwrap();
    let effects: Vec<&str> = yielding.effects.iter().map(|e| e.schema.name).collect();
    assert_eq!(effects, ["compacting_soil", "yielding_soil"]);
    // The shipped bench model carries the calibrated pot's yield in its model file, not as an
    // effect switched on, and compares the incline too.
    let bench = ComparisonModel::load(&scenarios.join("model-bench-reduced.toml")).unwrap();
    assert!(bench.effects.is_empty());
    assert!(bench.experiments.iter().any(|e| e.name == "incline"));
}

#[test]
fn film_readings_above_what_their_impact_allows_are_named() {
    use dibble::diagnosis::consistency::film_ceilings;
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let model = ComparisonModel::load(&scenarios.join("model-bench-reduced.toml")).unwrap();
    let data = Measurements::read(&scenarios.join("measurements/zeng-2024.csv")).unwrap();
    let (data, _) = data
        .without(&["transplant".into(), "incline".into(), "firmness".into()])
        .unwrap();
    let data = model.route(data);
    // What the runs would report: the study's 15 g pot (18 g with the model's shoot) at the
    // measured height, its film at 100 frames per second.
    let record = |point: &dibble::diagnosis::engine::Point| {
        let height = point.conditions["height_mm"].parse::<f64>().unwrap() * 1e-3;
        let mass = if point.experiment == "drop-whole-seedling" {
            0.018
        } else {
            0.015
        };
        let observables = serde_json::json!({
            "pot_mass_kg": mass,
            "drop_height_m": height,
            "film_frame_rate_hz": 100.0,
        });
        Some(dibble::batch::runner::RunRecord {
            format: 1,
            hash: String::new(),
            scenario: point.experiment.clone(),
            label: String::new(),
            overrides: Default::default(),
            observables: observables.as_object().unwrap().clone(),
            particles: 0,
            steps: 0,
            simulated_time_s: 0.0,
            wall_seconds: 0.0,
            resolved: String::new(),
        })
    };
    let ceilings = film_ceilings(&model, &data, record);
    let find = |experiment: &str, height: &str| {
        ceilings
            .iter()
            .find(|c| c.row.experiment == experiment && c.row.conditions["height_mm"] == height)
            .unwrap_or_else(|| panic!("{experiment} at {height} mm"))
    };
    // Eight film readings: four heights, pot and whole seedling.
    assert_eq!(ceilings.len(), 8, "{ceilings:?}");
    // 350 mm, restitution measured 0.24–0.36: 15 g at 2.62 m/s can read at most
    // 100 × 0.015 × 2.621 × 1.36 + 2 × 0.147 = 5.64 N; the study read 7.87 N, which needs
    // 20.9 g, or 22 mN s of pull the film did not sense.
    let top = find("drop", "350");
    assert_eq!(top.restitution.map(|(e, _)| e), Some(0.36));
    assert!((top.ceiling_at_measured_n.unwrap() - 5.64).abs() < 0.01);
    assert!(top.exceeded());
    assert!(
        (top.mass_needed_kg() - 0.0209).abs() < 0.0002,
        "{}",
        top.mass_needed_kg()
    );
    assert!((top.unsensed_impulse_needed_ns() - 0.0223).abs() < 0.0002);
    // 50 mm, no restitution measured there: even an elastic rebound reads 3.26 N at most,
    // against 4.37 N.
    let low = find("drop", "50");
    assert!(low.restitution.is_none() && low.exceeded());
    assert!((low.elastic_ceiling_n - 3.26).abs() < 0.01);
    // 150 and 250 mm lie within what an elastic rebound can give: not named.
    assert!(!find("drop", "150").exceeded() && !find("drop", "250").exceeded());
    // The whole seedling at 350 mm (8.99 N) is above its ceiling at 18 g too (6.77 N).
    let whole = find("drop-whole-seedling", "350");
    assert!(whole.exceeded() && (whole.ceiling_at_measured_n.unwrap() - 6.77).abs() < 0.01);
    // A reading within its ceiling is not named, and the report says which are.
    let section = dibble::diagnosis::consistency::report_section(&ceilings);
    assert!(
        section.contains("4.37 N **above**") && section.contains("5.3 N |"),
        "{section}"
    );
}
