//! The firmness tester on a small bed (60 × 60 × 40 mm, R = 3 mm, a 60° cone of 12.83 mm):
//! it reads nothing before the tip meets the bed and a reading that grows with depth after;
//! a bed whose bonds are ten times stiffer and stronger reads firmer; a bed left asleep until
//! disturbed reads the same within 5 %; the run is the same bit for bit on one thread and on
//! two; bad settings are refused naming the file and the key.

use dibble::experiments::{self, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The transplant model (soil, pot, steel), its soil bonds' stiffnesses and strengths
/// scaled by `bond_scale`.
fn model(bond_scale: f64) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/transplant-72cell.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let scaled = |v: f64| format!("{:e}", v * bond_scale);
    text.replace(
        "normal_stiffness = 2.4e7",
        &format!("normal_stiffness = {}", scaled(2.4e7)),
    )
    .replace(
        "shear_stiffness = 1.7e7",
        &format!("shear_stiffness = {}", scaled(1.7e7)),
    )
    .replace(
        "tensile_strength = 2.35e5",
        &format!("tensile_strength = {}", scaled(2.35e5)),
    )
    .replace(
        "shear_strength = 1.86e5",
        &format!("shear_strength = {}", scaled(1.86e5)),
    )
}

/// A small firmness scenario in `dir` (its cache shared by every scenario there), with
/// `firmness` as extra keys of the `[firmness]` table.
fn scenario_text(dir: &Path, model_file: &str, firmness: &str) -> String {
    format!(
        r#"name = "small-firmness"
kind = "firmness"
seed = 1
model = "{model_file}"

[time]
duration = 1.0
rayleigh_fraction = 0.1

[firmness]
cone_angle_deg = 60.0
speed = 0.1
read_from = 0.003
read_to = 0.012
cache_dir = "{cache}"
{firmness}

[firmness.soil]
length = 0.06
width = 0.06
depth = 0.04

[guards]
max_overlap_ratio = 1.5

[output]
frame_interval = 1.0
series_interval = 0.002
"#,
        cache = dir.join("cache").display()
    )
}

fn load(dir: &Path, name: &str, bond_scale: f64, firmness: &str) -> Result<Scenario, String> {
    let model_file = dir.join(format!("{name}-model.toml"));
    std::fs::write(&model_file, model(bond_scale)).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(
        &file,
        scenario_text(dir, &model_file.display().to_string(), firmness),
    )
    .unwrap();
    Scenario::load(&file)
}

fn run_on(threads: usize, scenario: &Scenario, out: &Path) -> Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| experiments::run(scenario, out, &RunOptions::default()).unwrap())
}

/// (depth m, firmness N/cm²) of each series row.
fn profile(out: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (d, f) = (col("tip_depth_m"), col("firmness_n_cm2"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[d], v[f])
        })
        .collect()
}

#[test]
fn a_bed_with_stiffer_stronger_bonds_reads_firmer_and_one_and_two_threads_agree() {
    let dir = temp_dir("firmness-trend");
    let soft = load(&dir, "soft", 1.0, "").unwrap();
    let two = run_on(2, &soft, &dir.join("soft"));
    let reading = two.observables["firmness_n_cm2"].as_f64().unwrap();
    assert!(
        reading > 0.0 && reading.is_finite(),
        "{:?}",
        two.observables
    );
    // Nothing touches the tip above the surface (the apex starts 2 mm over it and the
    // cone's base is 11 mm above the apex); below it the reading grows with depth.
    let rows = profile(&dir.join("soft"));
    let apex_above = |depth: f64| depth + 0.0111 < -1e-4;
    assert!(
        rows.iter()
            .filter(|(d, _)| apex_above(*d))
            .all(|(_, f)| *f == 0.0),
        "a reading before the apex met the bed: {rows:?}"
    );
    let mean_over = |lo: f64, hi: f64| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|(d, _)| *d >= lo && *d < hi)
            .map(|(_, f)| *f)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (shallow, deep) = (mean_over(-0.008, -0.003), mean_over(0.006, 0.012));
    assert!(deep > 2.0 * shallow, "{shallow} N/cm² → {deep} N/cm²");
    for file in ["firmness.svg", "series.csv"] {
        assert!(dir.join("soft").join(file).is_file(), "{file} written");
    }
    let one = run_on(1, &soft, &dir.join("soft-one"));
    assert_eq!(
        serde_json::to_string(&one.observables).unwrap(),
        serde_json::to_string(&two.observables).unwrap(),
        "one and two threads"
    );
    // Asleep until the tip or a moving neighbour wakes it, the bed reads the same within
    // its stick–slip scatter.
    let sleeping = load(&dir, "sleeping", 1.0, "soil_sleeps = true").unwrap();
    let sleeping = run_on(2, &sleeping, &dir.join("sleeping"));
    let asleep_reading = sleeping.observables["firmness_n_cm2"].as_f64().unwrap();
    eprintln!("firmness {reading:.2} N/cm², the bed asleep {asleep_reading:.2} N/cm²");
    assert!(
        (asleep_reading - reading).abs() < 0.05 * reading,
        "asleep {asleep_reading} N/cm² against {reading} N/cm²"
    );
    // The same bed (bonds are formed after the cached bed is read) with bonds ten times
    // stiffer and stronger.
    let firm = load(&dir, "firm", 10.0, "").unwrap();
    let firm = run_on(2, &firm, &dir.join("firm"));
    let firmer = firm.observables["firmness_n_cm2"].as_f64().unwrap();
    assert_eq!(
        firm.observables["soil_particles"],
        two.observables["soil_particles"]
    );
    eprintln!("firmness {reading:.2} N/cm², bonds ×10 {firmer:.2} N/cm²");
    assert!(
        firmer > 1.3 * reading,
        "bonds ×10: {firmer} N/cm² against {reading} N/cm²"
    );
}

#[test]
fn bad_firmness_settings_name_the_file_and_key() {
    let dir = temp_dir("firmness-errors");
    for (extra, key, words) in [
        ("tip_diametre = 0.01", "tip_diametre", "unknown field"),
        (
            "tip_diameter = -0.01",
            "firmness.tip_diameter",
            "diameter > 0",
        ),
        (
            "shaft_diameter = 0.02",
            "firmness.shaft_diameter",
            "no wider than tip_diameter",
        ),
        ("max_depth = 0.035", "firmness.max_depth", "floor"),
        ("tip = \"ball\"", "tip", "cone"),
        (
            "tester_material = \"brass\"",
            "firmness.tester_material",
            "not in the model",
        ),
    ] {
        // Ranges are checked as the file loads; the material when the run looks it up.
        let e = match load(&dir, "bad", 1.0, extra) {
            Err(e) => e,
            Ok(s) => experiments::run(&s, &dir.join("bad"), &RunOptions::default())
                .expect_err("a run with a material the model lacks"),
        };
        assert!(
            e.contains("bad.toml") && e.contains(key) && e.contains(words),
            "{extra}: {e}"
        );
    }
}
