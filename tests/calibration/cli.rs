//! Command-line entry points, driven through clap as the binary would.

use clap::{CommandFactory, Parser};
use dibble::calibrate::cli::{run_doe, run_optimize, run_rsm, DoeArgs, OptimizeArgs, RsmArgs};
use std::path::PathBuf;

#[derive(Parser)]
struct RsmCommand {
    #[command(flatten)]
    args: RsmArgs,
}

#[derive(Parser)]
struct DoeCommand {
    #[command(flatten)]
    args: DoeArgs,
}

#[derive(Parser)]
struct OptimizeCommand {
    #[command(flatten)]
    args: OptimizeArgs,
}

fn study_data(file: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios/zeng-2024")
        .join(file)
        .display()
        .to_string()
}

fn scratch_file(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

const PAPER_FACTORS: &str = "A_coded,B_coded,C_coded,D_coded";

#[test]
fn argument_definitions_are_consistent() {
    RsmCommand::command().debug_assert();
    DoeCommand::command().debug_assert();
    OptimizeCommand::command().debug_assert();
}

#[test]
fn rsm_report_on_the_paper_data() {
    let data = study_data("table3-bbd.csv");
    let levels = study_data("factor-levels.csv");
    let command = RsmCommand::try_parse_from([
        "rsm",
        &data,
        "--factors",
        PAPER_FACTORS,
        "--responses",
        "impact_force_N,matrix_loss_pct",
        "--levels",
        &levels,
    ])
    .unwrap();
    assert_eq!(command.args.alpha, 0.05);
    let report = run_rsm(&command.args).unwrap();
    for expected in [
        "=== Response impact_force_N ===",
        "=== Response matrix_loss_pct ===",
        "0.8717 not significant",
        "0.0826 not significant",
        "Reduced model (one-shot, α = 0.05): removed C (p = 0.1455), AB (p = 0.6895)",
        "In actual factors:",
        "Unequal level spacing",
        "B (levels 0.75/0.84/0.92",
    ] {
        assert!(
            report.contains(expected),
            "missing `{expected}` in\n{report}"
        );
    }
}

#[test]
fn rsm_json_carries_the_anova() {
    let data = study_data("table3-bbd.csv");
    let command = RsmCommand::try_parse_from([
        "rsm",
        &data,
        "--factors",
        PAPER_FACTORS,
        "--responses",
        "impact_force_N",
        "--reduce",
        "backward",
        "--json",
    ])
    .unwrap();
    let text = run_rsm(&command.args).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let response = &json["responses"][0];
    let r_squared = response["full"]["summary"]["r_squared"].as_f64().unwrap();
    assert!((r_squared - 0.9779).abs() < 5e-5);
    assert_eq!(response["full"]["anova"]["residual"]["df"], 14);
    assert!(
        response["reduced"]["coefficients"]
            .as_array()
            .unwrap()
            .len()
            < 15
    );
    assert_eq!(json["factors"][0], "A");
}

#[test]
fn rsm_reports_a_missing_column_with_the_file() {
    let data = study_data("table3-bbd.csv");
    let command = RsmCommand::try_parse_from([
        "rsm",
        &data,
        "--factors",
        "A_coded,E_coded",
        "--responses",
        "impact_force_N",
    ])
    .unwrap();
    let error = run_rsm(&command.args).unwrap_err();
    assert!(error.contains("table3-bbd.csv"), "{error}");
    assert!(error.contains("`E_coded`"), "{error}");
}

#[test]
fn optimize_hits_the_paper_targets_and_reports_the_feasible_set() {
    let data = study_data("table3-bbd.csv");
    let levels = study_data("factor-levels.csv");
    let command = OptimizeCommand::try_parse_from([
        "optimize",
        &data,
        "--factors",
        PAPER_FACTORS,
        "--levels",
        &levels,
        "--target",
        "impact_force_N=7.87,0.1",
        "--target",
        "matrix_loss_pct=5.02,0.1",
        "--samples",
        "1500",
        "--json",
    ])
    .unwrap();
    let text = run_optimize(&command.args).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(json["optimum"]["overall"].as_f64().unwrap() > 0.9, "{text}");
    let predicted: Vec<f64> = json["optimum"]["responses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((predicted[0] - 7.87).abs() < 0.01, "{predicted:?}");
    assert!((predicted[1] - 5.02).abs() < 0.01, "{predicted:?}");
    let extents = json["feasible_extents"].as_array().unwrap();
    assert_eq!(extents.len(), 4);
    assert!(json["feasible_points"].as_u64().unwrap() > 100, "{text}");
    // The study's choice (0.31, 0.88, 0.35, 1.07) lies inside the reported extents.
    for (extent, chosen) in extents.iter().zip([0.31, 0.88, 0.35, 1.07]) {
        let low = extent["actual_min"].as_f64().unwrap();
        let high = extent["actual_max"].as_f64().unwrap();
        assert!(low - 1e-3 <= chosen && chosen <= high + 1e-3, "{extent}");
    }

    let mut text_command = command;
    text_command.args.json = false;
    let report = run_optimize(&text_command.args).unwrap();
    assert!(report.contains("Feasible set:"), "{report}");
    assert!(report.contains("2 targets for 4 factors"), "{report}");
    println!("{report}");
}

#[test]
fn optimize_rejects_a_target_without_a_response() {
    let data = study_data("table3-bbd.csv");
    let command = OptimizeCommand::try_parse_from([
        "optimize",
        &data,
        "--factors",
        PAPER_FACTORS,
        "--responses",
        "impact_force_N",
        "--target",
        "matrix_loss_pct=5.02",
    ])
    .unwrap();
    let error = run_optimize(&command.args).unwrap_err();
    assert!(error.contains("matrix_loss_pct"), "{error}");
}

const DESIGN_TOML: &str = r#"
design = "box-behnken"
centre_points = 5

[[factor]]
name = "restitution"
low = 0.26
high = 0.48

[[factor]]
name = "static_friction"
low = 0.75
mid = 0.84
high = 0.92

[[factor]]
name = "rolling_friction"
low = 0.35
high = 0.43

[[factor]]
name = "surface_energy"
low = 1.0
high = 2.0
unit = "J/m2"
"#;

#[test]
fn doe_writes_a_box_behnken_design_from_toml() {
    let config = scratch_file("bbd.toml", DESIGN_TOML);
    let out = config.with_file_name("bbd.csv");
    let command = DoeCommand::try_parse_from([
        "doe",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let summary = run_doe(&command.args).unwrap();
    assert!(summary.contains("29 runs"), "{summary}");
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "run,restitution_coded,static_friction_coded,rolling_friction_coded,\
         surface_energy_coded,restitution,static_friction,rolling_friction,surface_energy"
    );
    assert_eq!(lines.count(), 29);
    assert!(
        csv.contains(",0.84,"),
        "the middle level of static friction is 0.84"
    );
}

#[test]
fn doe_toml_rejects_unknown_keys_naming_file_and_key() {
    let top_level = scratch_file("typo.toml", &format!("{DESIGN_TOML}\ncentre_pionts = 3\n"));
    let command =
        DoeCommand::try_parse_from(["doe", "--config", top_level.to_str().unwrap()]).unwrap();
    let error = run_doe(&command.args).unwrap_err();
    assert!(error.contains("typo.toml"), "{error}");
    assert!(error.contains("centre_pionts"), "{error}");

    let in_factor = scratch_file(
        "factor-typo.toml",
        "design = \"lhs\"\nruns = 4\n[[factor]]\nname = \"a\"\nlow = 0\nhigh = 1\nunits = \"m\"\n",
    );
    let command =
        DoeCommand::try_parse_from(["doe", "--config", in_factor.to_str().unwrap()]).unwrap();
    let error = run_doe(&command.args).unwrap_err();
    assert!(error.contains("factor-typo.toml"), "{error}");
    assert!(error.contains("units"), "{error}");
}

#[test]
fn doe_from_command_line_factors() {
    let command = DoeCommand::try_parse_from([
        "doe",
        "--factor",
        "a:0:1",
        "--factor",
        "b:10:20::mm",
        "--design",
        "lhs",
        "--runs",
        "8",
        "--seed",
        "3",
    ])
    .unwrap();
    let csv = run_doe(&command.args).unwrap();
    assert_eq!(csv.lines().count(), 9);
    assert_eq!(
        csv,
        run_doe(&command.args).unwrap(),
        "same seed, same design"
    );

    let bad = DoeCommand::try_parse_from(["doe", "--factor", "a:1:zero"]).unwrap();
    let error = run_doe(&bad.args).unwrap_err();
    assert!(error.contains("a:1:zero"), "{error}");
}
