//! `dibble calibrate` end to end on the DEM: a small Box–Behnken study of three pot–soil
//! factors on a reduced bed and a coarse pot, with short drops. It produces the run files,
//! results, ANOVA, optimum, report and plots; run again, it re-runs nothing; and the
//! verification run's errors against the targets are reported.

use dibble::batch::runner::dem_executor;
use dibble::calibrate::flow::{run_calibration, CalibrateOptions};
use std::path::PathBuf;

#[test]
fn small_calibration_runs_resumes_and_verifies() {
    let dir = std::env::temp_dir().join(format!("dibble-calibrate-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/drop-350mm.toml");
    let text = format!(
        r#"
name = "e2e"
scenario = "{}"
responses = ["impact_force_peak_n"]

[fixed]
"time.duration" = 0.03
"time.rayleigh_fraction" = 0.1
"drop.cache_dir" = "{}"
"drop.soil.length" = 0.07
"drop.soil.width" = 0.07
"drop.soil.depth" = 0.024
"drop.pot.radius" = 0.002
"drop.film.frame_rate_hz" = 0.0
"output.series_interval" = 0.002

[design]
kind = "box_behnken"
centre_points = 2

[analysis]
feasible_samples = 300

[[factor]]
name = "A"
target = "interaction.pot/soil.restitution"
low = 0.26
mid = 0.37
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
unit = "J/m2"

[[target]]
response = "impact_force_sensor_n"
value = 7.87
tolerance = 0.39

[[target]]
response = "matrix_loss_pct"
value = 5.02
tolerance = 0.25
"#,
        scenario.display(),
        dir.join("cache").display()
    );
    let path = dir.join("e2e.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("study");
    let options = CalibrateOptions {
        out: Some(out.clone()),
        jobs: Some(2),
        threads_per_run: Some(1),
        ..CalibrateOptions::default()
    };
    let started = std::time::Instant::now();
    let first = run_calibration(&path, &options, &dem_executor).unwrap();
    let seconds = started.elapsed().as_secs_f64();
    eprintln!("first calibration: {seconds:.1} s\n{}", first.summary);

    // 12 edge runs + 2 centres + the verification (a cache hit when the optimum is a design
    // point).
    assert_eq!(first.runs_requested, 15);
    assert_eq!(first.executed + first.cache_hits, 15);
    assert!(
        first.executed >= 14,
        "every design run is new: {}",
        first.executed
    );
    let run_files = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "json")
        })
        .count();
    assert_eq!(run_files, first.executed);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 15,
        "header + 14 design rows + verification"
    );
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .contains("impact_force_sensor_n,matrix_loss_pct"));

    assert_eq!(first.models.len(), 3);
    for m in &first.models {
        assert_eq!(m.full.coefficients.len(), 10, "full quadratic in 3 factors");
        assert_eq!(m.full.anova.terms.len(), 9);
        let pure = m
            .full
            .anova
            .pure_error
            .as_ref()
            .expect("centre replicates give pure error");
        assert_eq!(pure.df, 1);
        assert!(
            pure.sum_of_squares > 0.0,
            "{}: replicates with other seeds differ physically",
            m.response
        );
    }
    let optimum = first.optimum.as_ref().unwrap();
    assert!(optimum.coded.iter().all(|x| (-1.0..=1.0).contains(x)));
    assert_eq!(first.feasible.len(), 3);

    let v = first.verification.as_ref().expect("a verification run");
    assert_eq!(v.rows.len(), 2);
    for row in &v.rows {
        assert!(row.simulated.is_finite() && row.relative_error.is_finite());
        assert!(
            (row.relative_error - (row.simulated - row.target) / row.target).abs() < 1e-12,
            "{row:?}"
        );
    }
    let report = std::fs::read_to_string(&first.report).unwrap();
    for needle in [
        "ANOVA for impact_force_sensor_n",
        "ANOVA for matrix_loss_pct",
        "Pure Error",
        "## Optimum",
        "## Feasible set",
        "## Verification run",
        "relative error",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }
    for plot in [
        "impact_force_sensor_n-predicted-vs-actual.svg",
        "matrix_loss_pct-A-B.svg",
        "matrix_loss_pct-A-D.svg",
        "matrix_loss_pct-B-D.svg",
    ] {
        assert!(out.join("plots").join(plot).exists(), "{plot}");
    }

    // Resumed: every run, the verification included, comes from the run files.
    let second = run_calibration(&path, &options, &dem_executor).unwrap();
    assert_eq!(second.executed, 0, "nothing re-run");
    assert_eq!(second.cache_hits, 15);
    let v2 = second.verification.unwrap();
    assert_eq!(v2.hash, v.hash);
    assert_eq!(v2.rows[0].simulated, v.rows[0].simulated);
    let _ = std::fs::remove_dir_all(&dir);
}
