//! Studies (`dibble study`): plan files and their errors, the expansion of a grid or a list
//! of points into runs, and a tiny study on the DEM end to end — results.csv and summary.csv
//! with the right means and deviations, a second call that re-runs nothing, and an
//! interrupted study that resumes to the same results.

use dibble::batch::runner::dem_executor;
use dibble::experiments::drop::DropSettings;
use dibble::run::{RunControl, RunError};
use dibble::studies::flow::{plan_text, run_study, StudyOptions};
use dibble::studies::plan::StudyPlan;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn scenarios() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A plan over the shipped scenario `scenario` with `body` after its first line.
fn plan_over(dir: &Path, scenario: &str, body: &str) -> Result<StudyPlan, String> {
    let text = format!(
        "scenario = \"{}\"\n{body}",
        scenarios().join(scenario).display()
    );
    let path = dir.join("plan.toml");
    std::fs::write(&path, text).unwrap();
    StudyPlan::load(&path)
}

/// A plan over the full-size drop scenario with `body` after its first lines.
fn drop_plan(dir: &Path, body: &str) -> Result<StudyPlan, String> {
    plan_over(dir, "drop-350mm.toml", body)
}

#[test]
fn plan_errors_name_the_file_the_key_and_what_was_expected() {
    let dir = scratch("errors");
    let error = |body: &str| drop_plan(&dir, body).unwrap_err();
    let grid = "[grid]\n\"drop.height\" = [0.2, 0.35]\n";

    let e = error(&format!("replicats = 2\n{grid}"));
    assert!(
        e.contains("plan.toml") && e.contains("replicats") && e.contains("replicates"),
        "unknown key, with the keys expected: {e}"
    );
    let e = error(&format!("{grid}[plots]\nx_axis = \"drop.height\"\n"));
    assert!(e.contains("plan.toml") && e.contains("x_axis"), "{e}");

    let e = error("[grid]\n\"drop.heigth\" = [0.2, 0.35]\n");
    assert!(
        e.contains("plan.toml")
            && e.contains("key 'grid.\"drop.heigth\"'")
            && e.contains("not found"),
        "unknown field path, before any run: {e}"
    );
    let e = error("[grid]\n\"interaction.pot/glass.restitution\" = [0.3]\n");
    assert!(
        e.contains("pot/glass") && e.contains("pot/soil"),
        "lists the pairs: {e}"
    );

    let e = error("[grid]\n");
    assert!(
        e.contains("key 'grid'") && e.contains("empty") && e.contains("expected"),
        "{e}"
    );
    let e = error("[grid]\n\"drop.height\" = []\n");
    assert!(
        e.contains("grid.\"drop.height\"") && e.contains("empty list"),
        "{e}"
    );
    let e = error("[grid]\n\"drop.height\" = 0.2\n");
    assert!(e.contains("expected a list of values"), "{e}");
    let e = error("[grid]\n\"drop.height\" = [0.2, 0.2]\n");
    assert!(e.contains("listed twice"), "{e}");
    let e = error("[grid]\n\"drop.height\" = [0.2, -1.0]\n");
    assert!(
        e.contains("grid.\"drop.height\"") && e.contains("-1"),
        "a value out of range names the key and the value: {e}"
    );
    let e = error("");
    assert!(e.contains("[grid]") && e.contains("[[point]]"), "{e}");
    let e = error(&format!("{grid}[[point]]\n\"drop.height\" = 0.2\n"));
    assert!(e.contains("both"), "{e}");
    let e = error(&format!("replicates = 0\n{grid}"));
    assert!(
        e.contains("key 'replicates'") && e.contains("at least 1"),
        "{e}"
    );
    let e = error(&format!("responses = []\n{grid}"));
    assert!(e.contains("key 'responses'"), "{e}");
    let e = error("replicate_seeds = [\"drop.pot.seed\"]\n[grid]\n\"drop.pot.seed\" = [3, 4]\n");
    assert!(
        e.contains("replicate_seeds[0]") && e.contains("factor"),
        "a seed may not be a factor: {e}"
    );
    let e = error(&format!("{grid}[plots]\nx = \"drop.depth\"\n"));
    assert!(
        e.contains("key 'plots.x'") && e.contains("not a factor") && e.contains("drop.height"),
        "{e}"
    );
    let e = error(&format!("{grid}[plots]\nheat_map = [\"drop.height\"]\n"));
    assert!(
        e.contains("plots.heat_map") && e.contains("expected two"),
        "{e}"
    );
    let e = error("[[point]]\n\"drop.height\" = 0.2\n[[point]]\n\"drop.height\" = 0.2\n");
    assert!(
        e.contains("point[1]") && e.contains("repeats point[0]"),
        "{e}"
    );
    let e = error("[[point]]\n\"drop.heigth\" = 0.2\n");
    assert!(e.contains("drop.heigth") && e.contains("not found"), "{e}");
}

#[test]
fn a_listed_point_is_checked_with_all_its_keys_at_once() {
    let dir = scratch("point-keys");
    let plan = |points: &str| plan_over(&dir, "transplant-reduced.toml", points);
    // `soil_sleeps_again_below` is only valid with `soil_sleeps_beyond`: alone it is an
    // error, with it a point.
    let live = "[[point]]\n\"transplant.soil_sleeps_beyond\" = 0.0\n";
    let asleep = "[[point]]\n\"transplant.soil_sleeps_beyond\" = 0.03\n\
                  \"transplant.soil_sleeps_again_below\" = 0.002\n";
    let both = plan(&format!("{live}{asleep}")).unwrap();
    assert_eq!(both.points.len(), 2);
    let e = plan(&format!(
        "{live}[[point]]\n\"transplant.soil_sleeps_again_below\" = 0.002\n"
    ))
    .unwrap_err();
    assert!(
        e.contains("point[1]") && e.contains("soil_sleeps_again_below") && e.contains("expected"),
        "{e}"
    );
}

#[test]
fn a_grid_expands_to_the_product_of_its_values_times_the_replicates() {
    let dir = scratch("grid");
    // Written restitution first: the file's order, not the keys' alphabetical one, decides
    // which factor is first (the x axis) and which varies slowest.
    let plan = drop_plan(
        &dir,
        "replicates = 3\n[grid]\n\"interaction.pot/soil.restitution\" = [0.26, 0.37, 0.48]\n\
         drop.height = [0.2, 0.35]\n",
    )
    .unwrap();
    let paths: Vec<&str> = plan.factors.iter().map(|f| f.path.as_str()).collect();
    assert_eq!(paths, ["interaction.pot/soil.restitution", "drop.height"]);
    assert_eq!(plan.points.len(), 3 * 2);
    assert_eq!(plan.runs.len(), 3 * 2 * 3);
    let first: Vec<String> = plan
        .points
        .iter()
        .map(|p| p.describe(&plan.factors))
        .collect();
    assert_eq!(
        first[..3],
        [
            "interaction.pot/soil.restitution = 0.26, drop.height = 0.2",
            "interaction.pot/soil.restitution = 0.26, drop.height = 0.35",
            "interaction.pot/soil.restitution = 0.37, drop.height = 0.2",
        ]
    );
    for run in &plan.runs {
        let drop = &run
            .resolved
            .scenario
            .settings_as::<DropSettings>()
            .unwrap()
            .drop;
        let height = plan.points[run.point].values[1]
            .as_ref()
            .and_then(|v| v.as_float())
            .unwrap();
        assert_eq!(drop.height, height);
        // A drop's replicates differ in the pot's packing and the film's phase.
        assert_eq!(drop.assembly.pot.seed, run.replicate as u64);
        assert_eq!(drop.film.seed, 1 + run.replicate as u64);
    }
    let mut hashes: Vec<&str> = plan.runs.iter().map(|r| r.resolved.hash.as_str()).collect();
    hashes.sort();
    hashes.dedup();
    assert_eq!(
        hashes.len(),
        plan.runs.len(),
        "every run is its own simulation"
    );
    // Plots by default: the first numeric factor on x, one line per value of the next, a
    // heat map of the two.
    assert_eq!(plan.plots.x, Some(0));
    assert_eq!(plan.plots.lines, Some(1));
    assert_eq!(plan.plots.heat_map, Some((0, 1)));
    assert_eq!(plan.name, "plan", "the file stem");
}

#[test]
fn listed_points_take_the_scenario_value_of_a_factor_they_leave_out() {
    let dir = scratch("points");
    let plan = drop_plan(
        &dir,
        "[[point]]\n\"drop.height\" = 0.2\n\n[[point]]\n\"drop.height\" = 0.5\n\
         \"interaction.pot/soil.restitution\" = 0.3\n\n[[point]]\n\
         \"interaction.pot/soil.restitution\" = 0.45\n",
    )
    .unwrap();
    assert_eq!(plan.runs.len(), 3, "one replicate by default");
    let rows: Vec<String> = plan
        .points
        .iter()
        .map(|p| p.describe(&plan.factors))
        .collect();
    // The scenario's drop is from 350 mm; the model's pot–soil restitution is its own.
    let model_e = plan
        .base
        .get(
            &dibble::batch::overrides::TargetPath::parse("interaction.pot/soil.restitution")
                .unwrap(),
        )
        .map(dibble::studies::plan::value_text)
        .unwrap();
    assert_eq!(
        rows,
        [
            format!("drop.height = 0.2, interaction.pot/soil.restitution = {model_e}"),
            "drop.height = 0.5, interaction.pot/soil.restitution = 0.3".to_string(),
            "drop.height = 0.35, interaction.pot/soil.restitution = 0.45".to_string(),
        ]
    );
}

#[test]
fn shipped_studies_are_valid() {
    let full = StudyPlan::load(&scenarios().join("study-drop-height.toml")).unwrap();
    assert_eq!(full.runs.len(), 4 * 3 * 3);
    assert_eq!(full.responses.len(), 5);
    let reduced = StudyPlan::load(&scenarios().join("study-reduced.toml")).unwrap();
    assert_eq!(reduced.runs.len(), 2 * 2 * 2);
    let bed = reduced
        .runs
        .iter()
        .map(|r| {
            r.resolved
                .scenario
                .settings_as::<DropSettings>()
                .unwrap()
                .drop
                .assembly
                .soil
                .length
        })
        .collect::<Vec<f64>>();
    assert!(bed.iter().all(|&l| l == 0.07), "the reduced bed: {bed:?}");
    // Every shipped study file plans, its runs resolved from the scenario it names.
    let mut planned = 0;
    for entry in std::fs::read_dir(scenarios()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("study-") && name.ends_with(".toml") {
            let plan = StudyPlan::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!plan.runs.is_empty(), "{name} plans no runs");
            planned += 1;
        }
    }
    assert!(planned >= 7, "{planned} study files found");
}

const MODEL: &str = r#"
[[material]]
name = "soil"
density = 1452.0
shear_modulus = 1.0e6
poisson_ratio = 0.42

[[interaction]]
materials = ["soil", "soil"]
restitution = 0.45
static_friction = 0.4
rolling = "epsd"
rolling_friction = 0.3
"#;

/// 64 spheres poured into a 30 mm bin for 0.1 s: a run of a fraction of a second.
const SCENARIO: &str = r#"
name = "tiny"
kind = "settle"
seed = 2
model = "model.toml"

[time]
duration = 0.1
rayleigh_fraction = 0.2

[[particles]]
material = "soil"
radius = 0.003
region_min = [0.0, 0.0, 0.0]
region_max = [0.03, 0.03, 0.03]
spacing = 0.007
jitter = 0.0003

[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.03, 0.03, 0.1]

[output]
frame_interval = 0.05
series_interval = 0.01
"#;

const STUDY: &str = r#"
name = "tiny-study"
scenario = "tiny.toml"
replicates = 2
responses = ["kinetic_energy_final_j", "bed_height_m"]

[grid]
"interaction.soil/soil.restitution" = [0.3, 0.6]
"interaction.soil/soil.static_friction" = [0.2, 0.5]
"#;

/// results.csv or summary.csv as rows of column → cell.
fn table(path: &Path) -> (Vec<String>, Vec<BTreeMap<String, String>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            header
                .iter()
                .cloned()
                .zip(r.iter().map(String::from))
                .collect()
        })
        .collect();
    (header, rows)
}

fn number(row: &BTreeMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column}: {:?}", row[column]))
}

fn options(out: &Path, control: RunControl) -> StudyOptions {
    StudyOptions {
        out: Some(out.to_path_buf()),
        jobs: Some(2),
        threads_per_run: Some(1),
        progress: false,
        control,
    }
}

#[test]
fn a_tiny_study_tabulates_caches_and_resumes() {
    let dir = scratch("tiny");
    std::fs::write(dir.join("model.toml"), MODEL).unwrap();
    std::fs::write(dir.join("tiny.toml"), SCENARIO).unwrap();
    let plan = dir.join("study.toml");
    std::fs::write(&plan, STUDY).unwrap();
    let out = dir.join("out");

    let first = run_study(&plan, &options(&out, RunControl::default()), &dem_executor).unwrap();
    eprintln!("{}", first.summary);
    assert_eq!(first.runs_requested, 8);
    assert_eq!((first.executed, first.cache_hits), (8, 0));
    assert!(first.failures.is_empty());

    let (header, runs) = table(&out.join("results.csv"));
    assert_eq!(
        header[..8],
        [
            "run",
            "point",
            "replicate",
            "hash",
            "run_dir",
            "interaction.soil/soil.restitution",
            "interaction.soil/soil.static_friction",
            "kinetic_energy_final_j",
        ]
    );
    assert_eq!(header[8], "bed_height_m", "the named responses first");
    assert!(
        header.contains(&"mean_coordination".to_string()),
        "then the others"
    );
    assert_eq!(runs.len(), 8);
    for row in &runs {
        assert_eq!(row["run_dir"], format!("runs/{}", row["hash"]));
        assert!(out.join(&row["run_dir"]).join("summary.json").exists());
    }

    let (header, points) = table(&out.join("summary.csv"));
    assert_eq!(
        header,
        [
            "point",
            "interaction.soil/soil.restitution",
            "interaction.soil/soil.static_friction",
            "runs",
            "kinetic_energy_final_j_mean",
            "kinetic_energy_final_j_sd",
            "kinetic_energy_final_j_n",
            "bed_height_m_mean",
            "bed_height_m_sd",
            "bed_height_m_n",
        ]
    );
    assert_eq!(points.len(), 4);
    let mut spread = 0.0f64;
    for p in &points {
        let here: Vec<&BTreeMap<String, String>> =
            runs.iter().filter(|r| r["point"] == p["point"]).collect();
        assert_eq!(here.len(), 2);
        assert_eq!(p["runs"], "2");
        for r in &here {
            for f in [
                "interaction.soil/soil.restitution",
                "interaction.soil/soil.static_friction",
            ] {
                assert_eq!(r[f], p[f]);
            }
        }
        for response in ["kinetic_energy_final_j", "bed_height_m"] {
            let (a, b) = (number(here[0], response), number(here[1], response));
            let mean = 0.5 * (a + b);
            // The sample SD of two values: |a − b| / √2.
            let sd = (a - b).abs() / 2f64.sqrt();
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1e-300);
            assert!(close(number(p, &format!("{response}_mean")), mean), "{p:?}");
            assert!(close(number(p, &format!("{response}_sd")), sd), "{p:?}");
            assert_eq!(p[&format!("{response}_n")], "2");
            if response == "bed_height_m" {
                spread = spread.max(sd);
            }
        }
    }
    assert!(
        spread > 0.0,
        "replicates (other lattice jitter) differ physically"
    );
    for plot in [
        "plots/kinetic_energy_final_j-vs-interaction_soil_soil_restitution.svg",
        "plots/bed_height_m-vs-interaction_soil_soil_restitution.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(plot)).unwrap();
        for line in ["0.2", "0.5"] {
            let legend = format!("interaction.soil/soil.static_friction = {line}");
            assert!(svg.contains(&legend), "{plot}: one line per friction");
        }
    }
    let map = std::fs::read_to_string(out.join("plots/bed_height_m-heat-map.svg")).unwrap();
    assert!(
        map.contains("interaction.soil/soil.restitution")
            && map.contains("interaction.soil/soil.static_friction"),
        "the map's axes"
    );
    assert_eq!(first.plots.len(), 4);

    // Again: everything from the cache, the same tables.
    let csv_before = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let second = run_study(&plan, &options(&out, RunControl::default()), &dem_executor).unwrap();
    assert_eq!((second.executed, second.cache_hits), (0, 8));
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        csv_before
    );
    let listing = plan_text(&plan, Some(&out)).unwrap();
    assert!(listing.contains("8 runs, 8 already in"), "{listing}");

    // Interrupted after 20 steps of its first run: the study stops with that run's
    // checkpoint and starts no other; run again, it resumes it and runs the rest, to the
    // same results as the uninterrupted study.
    let cut = dir.join("cut");
    let stop = RunControl {
        stop_after_step: Some(20),
        ..RunControl::default()
    };
    let mut one_at_a_time = options(&cut, stop);
    one_at_a_time.jobs = Some(1);
    match run_study(&plan, &one_at_a_time, &dem_executor) {
        Err(RunError::BatchInterrupted(m)) => assert!(m.contains("0 of 8 runs"), "{m}"),
        other => panic!("expected an interrupted study, got {other:?}"),
    }
    let first_run = &runs[0]["hash"];
    assert!(cut
        .join("runs")
        .join(first_run)
        .join("checkpoint")
        .read_dir()
        .unwrap()
        .next()
        .is_some());
    assert!(!cut.join("summary.csv").exists());
    let resumed = run_study(&plan, &options(&cut, RunControl::default()), &dem_executor).unwrap();
    assert_eq!((resumed.executed, resumed.cache_hits), (8, 0));
    assert_eq!(
        std::fs::read_to_string(cut.join("results.csv")).unwrap(),
        csv_before,
        "the resumed run ends as the uninterrupted one"
    );
    assert_eq!(
        std::fs::read_to_string(cut.join("summary.csv")).unwrap(),
        std::fs::read_to_string(out.join("summary.csv")).unwrap()
    );
}
