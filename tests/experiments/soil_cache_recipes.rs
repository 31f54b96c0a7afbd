//! The soil-bed recipes of the shipped scenarios are unchanged: each one's cached snapshot in
//! scenarios/cache/ is found under the hash of the recipe the code builds now, headed with
//! that recipe, and its report still reads, so no shipped bed is rebuilt (a pour is chaotic:
//! a rebuilt bed would pack differently and move the figures).

use dibble::builders::pot_on_soil::{soil_cache_path, soil_recipe, PotOnSoilSpec};
use dibble::builders::snapshot::recipe_hash;
use dibble::builders::soil::{SoilBedReport, SoilBedSpec};
use dibble::experiments::drop::DropSettings;
use dibble::experiments::drop_series::SeriesSettings;
use dibble::experiments::incline::InclineSettings;
use dibble::scenario::Scenario;
use std::path::PathBuf;

fn shipped(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    Scenario::load(&path).unwrap()
}

/// The pot-on-soil recipe of a drop, bounce, incline or drop-series scenario.
fn recipe(s: &Scenario) -> &PotOnSoilSpec {
    if let Ok(d) = s.settings_as::<DropSettings>() {
        &d.drop.assembly
    } else if let Ok(i) = s.settings_as::<InclineSettings>() {
        &i.drop.assembly
    } else {
        &s.settings_as::<SeriesSettings>()
            .expect("a pot-on-soil scenario")
            .drop
            .assembly
    }
}

#[test]
fn default_bed_recipe_hashes_as_before() {
    // The hash of the default bed's recipe with the shipped soil model, as the builder
    // computed it before compaction existed (the shipped full-size bed's file name).
    let s = shipped("drop-350mm.toml");
    assert_eq!(
        recipe_hash(&soil_recipe(&s, &SoilBedSpec::default())),
        "1f4b495c21de6542"
    );
}

#[test]
fn shipped_scenarios_find_their_cached_beds() {
    for name in [
        "drop-350mm.toml",
        "drop-350mm-until-rest.toml",
        "drop-series.toml",
        "bounce.toml",
        "incline.toml",
        "bounce-reduced.toml",
        "bounce-reduced-hysteretic.toml",
        "drop-350mm-compacted.toml",
    ] {
        let s = shipped(name);
        let drop = recipe(&s);
        let path = soil_cache_path(&s, drop);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{name}: {}: {e}", path.display()));
        let header = text.lines().nth(1).unwrap();
        assert_eq!(
            header,
            format!("# {}", soil_recipe(&s, &drop.soil)),
            "{name}"
        );
        let report = std::fs::read_to_string(path.with_extension("json")).unwrap();
        let report: SoilBedReport = serde_json::from_str(&report)
            .unwrap_or_else(|e| panic!("{name}: the cached report no longer reads: {e}"));
        assert!(report.particles > 0, "{name}");
    }
}

/// Index of the soil's interaction with itself in `model`.
fn soil_entry(model: &dibble::model::ModelSpec) -> usize {
    model
        .interaction
        .iter()
        .position(|t| {
            t.get("materials")
                .and_then(|v| v.as_array())
                .is_some_and(|a| a.iter().all(|m| m.as_str() == Some("soil")))
        })
        .expect("the model has a soil–soil interaction")
}

#[test]
fn a_yielding_soil_is_formed_elastic_and_shares_the_elastic_beds_snapshot() {
    use dibble::builders::soil::forming_model;
    let elastic = shipped("drop-350mm.toml");
    let soil = SoilBedSpec::default();
    let entry = |s: &Scenario| s.model.interaction[soil_entry(&s.model)].clone();
    // The same soil, yielding by either curve or by the hysteretic preset.
    for (keys, drop_keys) in [
        (
            &[("normal", "hysteretic"), ("plastic_restitution", "0.3")][..],
            &[][..],
        ),
        (
            &[("normal", "plastic"), ("yield_pressure", "3e5")][..],
            &[][..],
        ),
        (
            &[
                ("law", "hertz_mindlin_hysteretic"),
                ("plastic_restitution", "0.3"),
            ][..],
            &[][..],
        ),
        (&[][..], &["restitution"][..]),
    ] {
        let mut yielding = elastic.clone();
        let k = soil_entry(&yielding.model);
        let own = &mut yielding.model.interaction[k];
        for (k, v) in keys {
            let value = v
                .parse::<f64>()
                .map(toml::Value::Float)
                .unwrap_or_else(|_| toml::Value::String(v.to_string()));
            own.insert(k.to_string(), value);
        }
        for k in drop_keys {
            own.remove(*k);
        }
        let formed = forming_model(&yielding.model, "soil");
        let formed_scenario = Scenario {
            model: formed,
            ..yielding.clone()
        };
        if drop_keys.is_empty() {
            // A yielding soil: formed as the elastic one, under the elastic bed's snapshot.
            assert_eq!(entry(&formed_scenario), entry(&elastic), "{keys:?}");
            assert_eq!(
                soil_recipe(&yielding, &soil),
                soil_recipe(&elastic, &soil),
                "{keys:?}"
            );
        } else {
            // An elastic soil of other parameters: left as it is, its own snapshot.
            assert_eq!(entry(&formed_scenario), entry(&yielding));
            assert_ne!(soil_recipe(&yielding, &soil), soil_recipe(&elastic, &soil));
        }
    }
    // A yielding law the model is built with still builds once formed.
    let mut yielding = elastic.clone();
    let k = soil_entry(&yielding.model);
    let own = &mut yielding.model.interaction[k];
    own.insert(
        "law".into(),
        toml::Value::String("hertz_mindlin_hysteretic".into()),
    );
    own.insert("plastic_restitution".into(), toml::Value::Float(0.3));
    assert!(yielding.model.build("m").is_ok());
    assert!(forming_model(&yielding.model, "soil").build("m").is_ok());
}
