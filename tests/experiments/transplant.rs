//! The reduced transplanting run (scenarios/transplant-reduced.toml): the pot loses some but
//! not all of its matrix, the run is the same bit for bit on one thread and on two, and a
//! malformed `[transplant]` or `[mechanism]` table is refused naming the file and the key.

use dibble::experiments::{self, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped reduced scenario, copied beside its model and URDF paths as they resolve from
/// scenarios/, with `edit` applied and the cache in `dir`.
fn reduced(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/transplant-reduced.toml")).unwrap();
    let models = root.join("models");
    let text = text
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .replace(
            "[transplant]\n",
            &format!(
                "[transplant]\ncache_dir = \"{}\"\n",
                dir.join("cache").display()
            ),
        );
    let file = dir.join("case.toml");
    std::fs::write(&file, edit(text)).unwrap();
    file
}

fn run_on(threads: usize, scenario: &Scenario, out: &Path) -> Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| experiments::run(scenario, out, &RunOptions::default()).unwrap())
}

#[test]
fn the_reduced_transplant_loses_part_of_the_matrix_and_is_the_same_on_one_and_two_threads() {
    let dir = temp_dir("transplant-threads");
    let s = Scenario::load(&reduced(&dir, |t| t)).expect("valid scenario");
    let two = run_on(2, &s, &dir.join("two"));
    let loss = two.observables["matrix_loss_pct"].as_f64().unwrap();
    assert!(loss > 0.0 && loss < 100.0, "matrix loss {loss} %");
    assert!(two.observables["peak_vertical_force_n"].as_f64().unwrap() > 0.0);
    assert!(
        two.observables["lowest_tip_depth_mm"].as_f64().unwrap() > 30.0,
        "{:?}",
        two.observables
    );
    let one = run_on(1, &s, &dir.join("one"));
    assert_eq!(
        serde_json::to_string(&one.observables).unwrap(),
        serde_json::to_string(&two.observables).unwrap()
    );
    for file in ["series.csv", "planter.pvd", "frames/planter_000001.vtu"] {
        let a = std::fs::read(dir.join("one").join(file)).unwrap();
        let b = std::fs::read(dir.join("two").join(file)).unwrap();
        assert!(a == b, "{file} differs between 1 and 2 threads");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_transplant_or_mechanism_table_names_the_file_and_key() {
    let dir = temp_dir("transplant-keys");
    for (edit, key) in [
        (("depth = 0.035", "deepness = 0.035"), "deepness"),
        (
            (
                "rotor_joint = \"rotor\"",
                "rotor_joint = \"rotor\"\nrotor_speed = 3",
            ),
            "rotor_speed",
        ),
        (("depth = 0.035", "depth = -0.035"), "transplant.depth"),
        (("cup = 0", "cup = 9"), "transplant.cup"),
    ] {
        let file = reduced(&dir, |t| t.replacen(edit.0, edit.1, 1));
        let err = Scenario::load(&file).expect_err("refused");
        assert!(
            err.contains(&file.display().to_string()) && err.contains(key),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
