//! Parameter overrides on the resolved scenario, the errors of bad paths and calibration
//! files, and the run hash that keys the result cache.

use dibble::batch::overrides::{BaseScenario, Override, TargetPath};
use dibble::calibrate::plan::CalibrationPlan;
use dibble::experiments::drop::DropSettings;
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn drop_base() -> BaseScenario {
    BaseScenario::load(&scenarios().join("drop-350mm.toml")).expect("the drop scenario loads")
}

fn number(path: &str, value: f64) -> Override {
    Override::number(TargetPath::parse(path).unwrap(), value)
}

fn pot_soil(resolved: &dibble::batch::overrides::ResolvedScenario, key: &str) -> f64 {
    let table = resolved
        .scenario
        .model
        .interaction
        .iter()
        .find(|t| {
            let m: Vec<&str> = t["materials"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            m == ["pot", "soil"]
        })
        .expect("a pot–soil interaction");
    match &table[key] {
        toml::Value::Float(x) => *x,
        toml::Value::Integer(i) => *i as f64,
        other => panic!("{key} is {other:?}"),
    }
}

#[test]
fn overrides_reach_model_and_scenario_keys() {
    let base = drop_base();
    let resolved = base
        .resolve(&[
            // Written "soil/pot": the pair matches in either order.
            number("interaction.soil/pot.restitution", 0.4),
            number("interaction.pot/soil.static_friction", 0.8),
            number("interaction.pot/soil.rolling_friction", 0.41),
            number("interaction.pot/soil.surface_energy", 1.9),
            number("drop.height", 0.2),
            number("seed", 7.0),
            // Absent from the file (a default): created, as an integer.
            number("drop.pot.seed", 3.0),
            number("material.pot.youngs_modulus", 2.0e6),
            number("model.bond.#2.tensile_strength", 3000.0),
        ])
        .expect("every path resolves");
    assert_eq!(pot_soil(&resolved, "restitution"), 0.4);
    assert_eq!(pot_soil(&resolved, "static_friction"), 0.8);
    assert_eq!(pot_soil(&resolved, "rolling_friction"), 0.41);
    assert_eq!(pot_soil(&resolved, "surface_energy"), 1.9);
    let spec = &resolved.scenario.spec;
    assert_eq!(spec.seed, 7);
    let drop = &resolved
        .scenario
        .settings_as::<DropSettings>()
        .unwrap()
        .drop;
    assert_eq!(drop.height, 0.2);
    assert_eq!(drop.assembly.pot.seed, 3);
    // Untouched keys keep the file's values.
    assert_eq!(drop.film.frame_rate_hz, 100.0);
    let pot = resolved
        .scenario
        .model
        .material
        .iter()
        .find(|m| m.name == "pot")
        .unwrap();
    assert_eq!(pot.youngs_modulus, Some(2.0e6));
    assert_eq!(resolved.scenario.model.bond[1].tensile_strength, 3000.0);
    assert_eq!(resolved.scenario.model.bond[0].tensile_strength, 2.35e5);
    // The resolved text holds the model inline and reads back as the same scenario.
    assert!(resolved.text.contains("[model]") || resolved.text.contains("[[model."));
}

#[test]
fn one_role_of_a_preset_law_is_set_and_the_others_stay_the_preset_s() {
    let text = |path: &str, value: &str| Override {
        path: TargetPath::parse(path).unwrap(),
        value: toml::Value::String(value.into()),
    };
    let resolved = drop_base()
        .resolve(&[
            text("interaction.pot/soil.normal", "plastic"),
            number("interaction.pot/soil.yield_pressure", 3.0e5),
        ])
        .expect("a role of the preset's interaction can be set");
    let pot_soil_table = resolved
        .scenario
        .model
        .interaction
        .iter()
        .find(|t| {
            t["materials"].as_array().unwrap().len() == 2 && t.get("surface_energy").is_some()
        })
        .expect("the pot–soil interaction");
    assert!(
        pot_soil_table.get("law").is_none(),
        "the preset is written out"
    );
    for (role, choice) in [
        ("normal", "plastic"),
        ("adhesion", "jkr"),
        ("damping", "viscoelastic"),
        ("tangential", "mindlin"),
    ] {
        assert_eq!(pot_soil_table[role].as_str(), Some(choice), "{role}");
    }
    assert_eq!(pot_soil(&resolved, "yield_pressure"), 3.0e5);
    // The soil's own contact, which names no preset, is as the model gives it.
    let base = drop_base();
    let unchanged = base.resolve(&[]).unwrap();
    assert_eq!(
        resolved.scenario.model.interaction[0],
        unchanged.scenario.model.interaction[0]
    );
}

#[test]
fn bad_paths_are_named() {
    let base = drop_base();
    let message = |o: Override| base.resolve(&[o]).unwrap_err().to_string();

    let m = message(number("interaction.pot/glass.restitution", 0.3));
    assert!(
        m.contains("interaction.pot/glass.restitution") && m.contains("not found"),
        "{m}"
    );
    assert!(
        m.contains("soil/soil") && m.contains("pot/soil"),
        "lists the pairs: {m}"
    );

    let m = message(number("interaction.pot/soil.restitutio", 0.3));
    assert!(
        m.contains("interaction.pot/soil.restitutio") && m.contains("not found"),
        "{m}"
    );
    assert!(m.contains("restitutio"), "{m}");

    let m = message(number("drop.heigth", 0.3));
    assert!(m.contains("drop.heigth") && m.contains("heigth"), "{m}");

    let m = message(number("material.clay.density", 1000.0));
    assert!(m.contains("clay") && m.contains("pot"), "{m}");

    let m = message(number("drop.height.metres", 1.0));
    assert!(m.contains("not a table"), "{m}");

    let m = message(number("seed", 0.5));
    assert!(m.contains("whole number"), "{m}");

    let m = message(number("interaction.pot/soil.restitution", 1.5));
    assert!(
        m.contains("restitution") && m.contains("1.5"),
        "range error: {m}"
    );
}

fn calibration(dir: &Path, body: &str) -> Result<CalibrationPlan, String> {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("cal.toml");
    std::fs::write(&path, body).unwrap();
    CalibrationPlan::load(&path)
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dibble-overrides-{}-{name}", std::process::id()))
}

fn calibration_text(target: &str, extra: &str) -> String {
    format!(
        r#"
scenario = "{}"
{extra}
[[factor]]
name = "A"
target = "{target}"
low = 0.26
high = 0.48

[[factor]]
name = "B"
target = "interaction.pot/soil.static_friction"
low = 0.75
mid = 0.84
high = 0.92

[[factor]]
name = "D"
target = "interaction.pot/soil.surface_energy"
low = 1.0
high = 2.0

[[target]]
response = "impact_force_sensor_n"
value = 7.87
"#,
        scenarios().join("drop-350mm.toml").display()
    )
}

#[test]
fn calibration_errors_name_file_factor_and_path() {
    let dir = scratch("bad");
    let e = calibration(
        &dir,
        &calibration_text("interaction.pot/soil.restitutio", ""),
    )
    .unwrap_err();
    assert!(e.contains("cal.toml"), "{e}");
    assert!(e.contains("factor[0] (\"A\")"), "{e}");
    assert!(
        e.contains("interaction.pot/soil.restitutio") && e.contains("not found"),
        "{e}"
    );

    let e = calibration(
        &dir,
        &calibration_text("interaction.pot/soil.restitution", "colour = 1"),
    )
    .unwrap_err();
    assert!(
        e.contains("cal.toml") && e.contains("unknown field `colour`"),
        "{e}"
    );
    assert!(e.contains("expected one of"), "{e}");

    let e = calibration(
        &dir,
        &calibration_text(
            "interaction.pot/soil.restitution",
            "[design]\nkind = \"taguchi\"",
        ),
    )
    .unwrap_err();
    assert!(e.contains("cal.toml") && e.contains("taguchi"), "{e}");

    let e = calibration(
        &dir,
        &calibration_text(
            "interaction.pot/soil.restitution",
            "[fixed]\n\"drop.soil.lenght\" = 0.07",
        ),
    )
    .unwrap_err();
    assert!(e.contains("fixed") && e.contains("lenght"), "{e}");
}

#[test]
fn a_factor_sets_its_further_paths_to_the_same_value() {
    let dir = scratch("also");
    let yield_factor = r#"
[[factor]]
name = "Y"
target = "bond.pot/pot.tensile_yield"
also = ["bond.pot/pot.shear_yield"]
low = 2000.0
high = 6000.0
"#;
    let text = calibration_text("interaction.pot/soil.restitution", "") + yield_factor;
    let plan = calibration(&dir, &text).expect("a factor with a further path loads");
    let run = plan.plan("high", &[0.0, 0.0, 0.0, 1.0], 0).unwrap();
    let bond = run
        .resolved
        .scenario
        .model
        .bond
        .iter()
        .find(|b| b.materials == ["pot", "pot"])
        .expect("the pot's bond")
        .clone();
    assert_eq!(bond.tensile_yield, Some(6000.0));
    assert_eq!(bond.shear_yield, Some(6000.0));

    // A path set twice (by this factor or by another) is refused with its key.
    let twice = yield_factor.replace("shear_yield", "tensile_yield");
    let e = calibration(
        &dir,
        &(calibration_text("interaction.pot/soil.restitution", "") + &twice),
    )
    .unwrap_err();
    assert!(
        e.contains("factor[3].also[0]") && e.contains("twice"),
        "{e}"
    );
    let taken = yield_factor.replace(
        "bond.pot/pot.shear_yield",
        "interaction.pot/soil.surface_energy",
    );
    let e = calibration(
        &dir,
        &(calibration_text("interaction.pot/soil.restitution", "") + &taken),
    )
    .unwrap_err();
    assert!(
        e.contains("factor[3].also[0]") && e.contains("another factor"),
        "{e}"
    );
}

#[test]
fn hash_follows_the_resolved_scenario() {
    let base = drop_base();
    let a = base.resolve(&[number("drop.height", 0.2)]).unwrap();
    let b = base.resolve(&[number("drop.height", 0.2)]).unwrap();
    assert_eq!(a.hash, b.hash, "same input, same hash");
    assert_eq!(a.text, b.text);
    let c = base
        .resolve(&[number("drop.height", 0.2), number("drop.pot.seed", 1.0)])
        .unwrap();
    assert_ne!(a.hash, c.hash, "another seed, another hash");
    let d = base.resolve(&[number("drop.height", 0.2000001)]).unwrap();
    assert_ne!(a.hash, d.hash);
    // Coded → actual noise does not change the hash: 0.1 + 0.2 is written as 0.3.
    let e = base.resolve(&[number("drop.height", 0.1 + 0.2)]).unwrap();
    let f = base.resolve(&[number("drop.height", 0.3)]).unwrap();
    assert_eq!(e.hash, f.hash);
}

#[test]
fn centre_replicates_differ_physically() {
    let dir = scratch("replicates");
    let study = calibration(
        &dir,
        &calibration_text(
            "interaction.pot/soil.restitution",
            "[design]\ncentre_points = 4",
        ),
    )
    .unwrap();
    let design = study.design().unwrap();
    assert_eq!(design.len(), 16);
    let planned = study.plan_design(&design).unwrap();
    let centres: Vec<_> = planned
        .iter()
        .filter(|p| p.coded.iter().all(|x| *x == 0.0))
        .collect();
    assert_eq!(centres.len(), 4);
    for (r, p) in centres.iter().enumerate() {
        assert_eq!(p.replicate, r);
        let drop = &p
            .resolved
            .scenario
            .settings_as::<DropSettings>()
            .unwrap()
            .drop;
        assert_eq!(
            drop.assembly.pot.seed, r as u64,
            "pot packing seed = base + replicate"
        );
        assert_eq!(
            drop.film.seed,
            1 + r as u64,
            "film phase seed = base + replicate"
        );
    }
    let mut hashes: Vec<&str> = planned.iter().map(|p| p.resolved.hash.as_str()).collect();
    hashes.sort();
    hashes.dedup();
    assert_eq!(
        hashes.len(),
        planned.len(),
        "every run is a distinct simulation"
    );
    // Runs at the same factor levels as a study's own design point hash the same when asked
    // again (the verification at a design point is a cache hit).
    let again = study.plan("again", &centres[0].coded, 0).unwrap();
    assert_eq!(again.resolved.hash, centres[0].resolved.hash);
}

#[test]
fn shipped_calibrations_are_valid() {
    let bbd = CalibrationPlan::load(&scenarios().join("calibration-bbd.toml")).unwrap();
    assert_eq!(bbd.factors.len(), 4);
    let design = bbd.design().unwrap();
    assert_eq!(design.len(), 29, "Box–Behnken, 4 factors, 5 centres");
    let planned = bbd.plan_design(&design).unwrap();
    assert_eq!(planned.iter().filter(|p| p.replicate > 0).count(), 4);
    let levels: Vec<(f64, f64, f64)> = bbd
        .factors
        .iter()
        .map(|f| (f.factor.low, f.factor.centre(), f.factor.high))
        .collect();
    assert_eq!(
        levels,
        vec![
            (0.26, 0.37, 0.48),
            (0.75, 0.84, 0.92),
            (0.35, 0.39, 0.43),
            (1.0, 1.5, 2.0)
        ],
        "the study's levels (scenarios/zeng-2024/factor-levels.csv)"
    );
    let targets: Vec<(&str, f64)> = bbd
        .spec
        .targets
        .iter()
        .map(|t| (t.response.as_str(), t.value))
        .collect();
    assert_eq!(
        targets,
        vec![
            ("impact_force_sensor_phase_mean_n", 7.87),
            ("matrix_loss_pct", 5.02)
        ]
    );

    let small = CalibrationPlan::load(&scenarios().join("calibration-small.toml")).unwrap();
    assert_eq!(small.factors.len(), 3);
    assert_eq!(small.design().unwrap().len(), 15);
}
