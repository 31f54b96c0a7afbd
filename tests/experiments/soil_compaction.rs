//! Compaction of the soil bed to a target bulk density or to refusal, on a small bin (60 × 60 × 30 mm,
//! R = 3 mm: about 500 spheres, so each build takes seconds): a reachable target is met
//! within its tolerance while the same bin poured alone stays looser; pressed to refusal it
//! packs denser the more its friction is eased; a target the bin
//! cannot pack to, one looser than the pour, and bad settings are errors naming the key;
//! an interrupt during compaction ends the build with the builder's stop error.

use dibble::builders::soil::{self, CompactionSpec, SoilBedSpec, STOPPED};
use dibble::dem::material::MaterialTable;
use dibble::model::ModelSpec;
use dibble::scenario::Scenario;
use std::cell::Cell;
use std::path::Path;

/// Particle density of the shipped soil, kg/m³.
const DENSITY: f64 = 1452.0;

fn table() -> MaterialTable {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/soil-sandy-loam.toml");
    ModelSpec::load(&path).unwrap().build("soil model").unwrap()
}

fn small_bin(compaction: Option<CompactionSpec>) -> SoilBedSpec {
    SoilBedSpec {
        length: 0.06,
        width: 0.06,
        depth: 0.03,
        compaction,
        ..SoilBedSpec::default()
    }
}

fn build_err(spec: &SoilBedSpec) -> String {
    match soil::build(spec, &table(), &|| false) {
        Ok((_, r)) => panic!("expected an error, built {}", r.how),
        Err(e) => e,
    }
}

#[test]
fn compaction_meets_its_target_where_pouring_alone_stays_looser() {
    let table = table();
    let (loose, loose_report) = soil::build(&small_bin(None), &table, &|| false).unwrap();
    // Ten spheres across a 60 mm bin and five deep: the walls and the floor keep this bin
    // loose (about 0.43 poured; pressed with friction eased to nothing it packs to about
    // 0.51), so the target lies in between.
    let target = 0.49;
    let tolerance = 0.01;
    let spec = small_bin(Some(CompactionSpec::to(target * DENSITY)));
    let (dense, report) = soil::build(&spec, &table, &|| false).unwrap();
    let phi0 = loose_report.packing_fraction;
    let phi = report.packing_fraction;
    assert!(
        (phi - target).abs() <= tolerance,
        "compacted to {phi:.4}, target {target} ± {tolerance}: {}",
        report.how
    );
    assert!(
        phi0 < target - 3.0 * tolerance,
        "the poured bin is at {phi0:.4}, not clearly looser than the target {target}"
    );
    assert!(
        dense.len() > loose.len(),
        "{} vs {}",
        dense.len(),
        loose.len()
    );
    let k = report.compaction.as_ref().expect("a compaction report");
    assert!(k.rounds >= 1 && k.lid_time_s > 0.0, "{k:?}");
    assert_eq!(k.fraction, phi);
    assert!((k.bulk_density - phi * DENSITY).abs() < 1e-9);
    assert!((k.poured_fraction - phi0).abs() < 0.02, "{k:?} vs {phi0}");
    assert!(report.came_to_rest, "{}", report.how);
    for words in ["lid held at 1000 Pa", "kg/m³", "eased"] {
        assert!(
            report.how.contains(words),
            "{words:?} not in: {}",
            report.how
        );
    }
    assert!(loose_report.compaction.is_none());
    assert!(
        !loose_report.how.contains("lid held"),
        "{}",
        loose_report.how
    );
}

#[test]
fn pressed_to_refusal_a_bin_packs_as_its_friction_floor_allows_and_no_denser() {
    // Without a target the lid presses until the bed stops densifying: the same preparation
    // in any bin, whatever density that bin packs to. The eased friction decides how far.
    let table = table();
    let (_, poured) = soil::build(&small_bin(None), &table, &|| false).unwrap();
    let to_refusal = |floor: f64| {
        let c = CompactionSpec {
            target_bulk_density: None,
            friction_floor: floor,
            ..CompactionSpec::to(0.0)
        };
        soil::build(&small_bin(Some(c)), &table, &|| false)
            .unwrap()
            .1
    };
    let (frictionless, rough) = (to_refusal(0.0), to_refusal(0.5));
    let (phi0, phi_rough, phi_smooth) = (
        poured.packing_fraction,
        rough.packing_fraction,
        frictionless.packing_fraction,
    );
    println!("poured {phi0:.4}, to refusal at 0.5 of the friction {phi_rough:.4}, at none {phi_smooth:.4}");
    assert!(
        phi_smooth > phi_rough + 0.01 && phi_rough > phi0,
        "poured {phi0:.4}, friction eased to 0.5: {phi_rough:.4}, to 0: {phi_smooth:.4}"
    );
    // The bin's walls keep it below what the target test above found it could not reach.
    assert!(phi_smooth < 0.60, "{phi_smooth}");
    let k = frictionless.compaction.as_ref().unwrap();
    assert!(k.target_bulk_density.is_none() && k.target_fraction.is_none());
    assert_eq!(k.rounds, 1, "{k:?}");
    assert!(
        frictionless.how.contains("to refusal"),
        "{}",
        frictionless.how
    );
}

#[test]
fn a_target_the_bin_cannot_pack_to_is_an_error_saying_what_was_reached() {
    let e = build_err(&small_bin(Some(CompactionSpec::to(0.60 * DENSITY))));
    for words in [
        "compaction.target_bulk_density",
        "871.2 kg/m³",
        "not reached",
        "left the bed at solid fraction 0.",
        "stopped densifying",
    ] {
        assert!(e.contains(words), "{words:?} not in: {e}");
    }
}

#[test]
fn a_target_looser_than_the_pour_is_an_error() {
    let e = build_err(&small_bin(Some(CompactionSpec::to(0.35 * DENSITY))));
    for words in ["compaction.target_bulk_density", "denser already", "0.35"] {
        assert!(e.contains(words), "{words:?} not in: {e}");
    }
}

#[test]
fn bad_settings_are_errors_naming_the_key() {
    let with = |f: &dyn Fn(&mut CompactionSpec)| {
        let mut c = CompactionSpec::to(0.55 * DENSITY);
        f(&mut c);
        small_bin(Some(c))
    };
    let cases: [(SoilBedSpec, &str); 9] = [
        (
            with(&|c| c.target_bulk_density = Some(-800.0)),
            "'compaction.target_bulk_density': found -800",
        ),
        (
            with(&|c| c.target_bulk_density = Some(f64::NAN)),
            "'compaction.target_bulk_density': found NaN",
        ),
        // Solid fraction 0.65: past random close packing.
        (
            with(&|c| c.target_bulk_density = Some(943.8)),
            "random close packing",
        ),
        (with(&|c| c.tolerance = 0.0), "'compaction.tolerance'"),
        (
            with(&|c| c.lid_pressure = -1.0),
            "'compaction.lid_pressure'",
        ),
        (with(&|c| c.ramp_time = 0.0), "'compaction.ramp_time'"),
        (
            with(&|c| c.friction_floor = 1.0),
            "'compaction.friction_floor'",
        ),
        (
            with(&|c| c.friction_floor = -0.1),
            "'compaction.friction_floor'",
        ),
        (
            with(&|c| c.max_time = f64::INFINITY),
            "'compaction.max_time'",
        ),
    ];
    for (spec, words) in cases {
        // These are caught before anything is poured.
        let e = build_err(&spec);
        assert!(e.contains(words), "{words:?} not in: {e}");
    }
}

#[test]
fn scenario_files_take_a_compaction_and_check_it() {
    let text = |table: &str| {
        format!(
            "name = \"c\"\nkind = \"drop\"\nmodel = \"models/pot-72cell.toml\"\n[time]\nduration = 0.1\n[drop]\nheight = 0.1\n[drop.soil]\nlength = 0.07\nwidth = 0.07\ndepth = 0.024\n[drop.soil.compaction]\n{table}\n"
        )
    };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let s = Scenario::from_str(&text("target_bulk_density = 800.0"), "c.toml", dir, None).unwrap();
    let c = s
        .settings_as::<dibble::experiments::drop::DropSettings>()
        .unwrap()
        .drop
        .assembly
        .soil
        .compaction
        .clone()
        .unwrap();
    assert_eq!(c, CompactionSpec::to(800.0));
    let e = Scenario::from_str(
        &text("target_bulk_density = 800.0\nlid_pressure = -5.0"),
        "c.toml",
        dir,
        None,
    )
    .err()
    .unwrap();
    assert!(e.contains("'drop.soil.compaction.lid_pressure'"), "{e}");
    let e = Scenario::from_str(
        &text("target_bulk_density = 800.0\npressure = 5.0"),
        "c.toml",
        dir,
        None,
    )
    .err()
    .unwrap();
    assert!(e.contains("pressure"), "{e}");
    // Without a target: to refusal.
    let s = Scenario::from_str(&text("friction_floor = 0.02"), "c.toml", dir, None).unwrap();
    let c = s
        .settings_as::<dibble::experiments::drop::DropSettings>()
        .unwrap()
        .drop
        .assembly
        .soil
        .compaction
        .clone()
        .unwrap();
    assert_eq!(c.target_bulk_density, None);
    assert_eq!(c.friction_floor, 0.02);
    // The shipped compacted scenario loads.
    Scenario::load(&dir.join("scenarios/drop-350mm-compacted.toml")).unwrap();
}

#[test]
fn an_interrupt_during_compaction_ends_the_build_with_the_stop_error() {
    // The pour of this bin comes to rest after about 12 checks of `stop` (every 500 steps);
    // the compaction and its settling take more than 10.
    let calls = Cell::new(0);
    let stop = || {
        calls.set(calls.get() + 1);
        calls.get() > 16
    };
    let spec = small_bin(Some(CompactionSpec::to(0.49 * DENSITY)));
    let e = soil::build(&spec, &table(), &stop).err().unwrap();
    assert_eq!(e, STOPPED);
}
