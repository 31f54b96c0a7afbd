//! A series of drops from several heights (the study's Table 4), each run as its own drop
//! into `OUT/h<mm>/`, then set beside the measured impact forces: a table
//! (`series_results.csv`) and a plot of force against height (`impact_force_vs_height.svg`).
//!
//! Measurements are read from a long-form CSV (`experiment,condition,observable,value,...`,
//! see `scenarios/measurements/README.md`): the rows with experiment `drop`, a condition
//! `height_mm=<h>` and the chosen observable.

use super::control::RunControl;
use super::drop::{self, Mode};
use super::{RunOptions, Summary, WallReport};
use crate::io::plot::{line_plot, Curve};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The `[series]` table of a drop-series scenario.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesSpec {
    /// Drop heights, m.
    pub heights: Vec<f64>,
    /// Measurements to compare with, relative to the scenario file.
    pub measurements: Option<String>,
    /// The measured observable the film's reading is compared with.
    #[serde(default = "default_observable")]
    pub observable: String,
}

fn default_observable() -> String {
    "impact_force".into()
}

impl SeriesSpec {
    /// Checks ranges; `at` names the scenario file.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        if self.heights.is_empty() {
            return Err(format!(
                "{at}: key 'series.heights': found an empty list, expected at least one height (m)"
            ));
        }
        for (k, h) in self.heights.iter().enumerate() {
            if !(*h > 0.0 && h.is_finite()) {
                return Err(format!(
                    "{at}: key 'series.heights[{k}]': found {h}, expected a height > 0 (m)"
                ));
            }
        }
        Ok(())
    }
}

/// One measured drop value.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredDrop {
    /// Drop height, mm.
    pub height_mm: f64,
    /// Measured value.
    pub value: f64,
}

/// Reads the drop rows of a long-form measurement CSV for `observable`.
pub fn read_drop_measurements(path: &Path, observable: &str) -> Result<Vec<MeasuredDrop>, String> {
    let at = path.display().to_string();
    let mut reader = csv::Reader::from_path(path).map_err(|e| format!("{at}: {e}"))?;
    let headers = reader.headers().map_err(|e| format!("{at}: {e}"))?.clone();
    let column = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            format!("{at}: no column '{name}'; expected experiment,condition,observable,value")
        })
    };
    let (ce, cc, co, cv) = (
        column("experiment")?,
        column("condition")?,
        column("observable")?,
        column("value")?,
    );
    let mut out = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| format!("{at}: {e}"))?;
        let field = |c: usize| record.get(c).unwrap_or("").trim();
        if field(ce) != "drop" || field(co) != observable {
            continue;
        }
        let height = field(cc)
            .split(';')
            .find_map(|kv| kv.trim().strip_prefix("height_mm="))
            .ok_or_else(|| {
                format!(
                    "{at}: line {}: column 'condition': found \"{}\", expected height_mm=<mm>",
                    line + 2,
                    field(cc)
                )
            })?;
        let parse = |text: &str, what: &str| {
            text.parse::<f64>().map_err(|_| {
                format!(
                    "{at}: line {}: column '{what}': found \"{text}\", expected a number",
                    line + 2
                )
            })
        };
        out.push(MeasuredDrop {
            height_mm: parse(height, "condition")?,
            value: parse(field(cv), "value")?,
        });
    }
    Ok(out)
}

/// Runs every drop of the series and compares.
/// Each drop runs to its end: checkpoints and resume apply to single drops, not to a series.
pub fn run(scenario: &Scenario, out: &Path, options: &RunOptions) -> Result<Summary, String> {
    let series = scenario.spec.series.as_ref().ok_or_else(|| {
        format!(
            "{}: kind = \"drop_series\" needs a [series] table",
            scenario.origin
        )
    })?;
    let measured = match &series.measurements {
        Some(file) => read_drop_measurements(&scenario.base_dir.join(file), &series.observable)?,
        None => Vec::new(),
    };
    let started = Instant::now();
    let mut rows = Vec::new();
    let mut last = None;
    let mut csv_text = String::from(
        "height_mm,impact_force_peak_n,impact_force_sensor_n,impact_force_sensor_phase_mean_n,matrix_loss_pct,restitution,measured_n,relative_error_pct\n",
    );
    let (mut steps, mut particles) = (0u64, 0usize);
    for &h in &series.heights {
        let mut one = scenario.clone();
        one.spec.kind = crate::scenario::Kind::Drop;
        if let Some(d) = one.spec.drop.as_mut() {
            d.height = h;
        }
        let mm = (h * 1e3).round();
        let dir = out.join(format!("h{mm:.0}"));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let summary = drop::run(&one, &dir, options, &RunControl::default(), Mode::Drop)
            .map_err(|e| e.to_string())?;
        let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
        crate::io::write_atomic(&dir.join("summary.json"), json.as_bytes())?;
        let o = &summary.observables;
        let get = |k: &str| o.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        let reading = get("impact_force_sensor_phase_mean_n");
        let reading = if reading.is_finite() {
            reading
        } else {
            get("impact_force_sensor_n")
        };
        let m = measured
            .iter()
            .find(|m| (m.height_mm - h * 1e3).abs() < 0.5)
            .map(|m| m.value);
        let error = m.map(|m| 100.0 * (reading - m) / m);
        csv_text.push_str(&format!(
            "{mm},{},{},{},{},{},{},{}\n",
            get("impact_force_peak_n"),
            get("impact_force_sensor_n"),
            get("impact_force_sensor_phase_mean_n"),
            get("matrix_loss_pct"),
            get("restitution"),
            m.map_or(String::new(), |v| v.to_string()),
            error.map_or(String::new(), |v| format!("{v:.2}")),
        ));
        rows.push(json!({
            "height_mm": mm,
            "impact_force_peak_n": get("impact_force_peak_n"),
            "impact_force_sensor_n": get("impact_force_sensor_n"),
            "film_reading_n": reading,
            "matrix_loss_pct": get("matrix_loss_pct"),
            "restitution": get("restitution"),
            "measured_n": m,
            "relative_error_pct": error,
        }));
        steps += summary.steps;
        particles = summary.particles;
        last = Some(summary);
    }
    crate::io::write_atomic(&out.join("series_results.csv"), csv_text.as_bytes())?;
    let curve = |key: &str| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|r| Some((r["height_mm"].as_f64()?, r[key].as_f64()?)))
            .collect()
    };
    let mut curves = vec![
        Curve {
            label: "simulated true peak",
            points: curve("impact_force_peak_n"),
        },
        Curve {
            label: "simulated film reading (phase mean)",
            points: curve("film_reading_n"),
        },
    ];
    if !measured.is_empty() {
        curves.push(Curve {
            label: "measured",
            points: measured.iter().map(|m| (m.height_mm, m.value)).collect(),
        });
    }
    line_plot(
        &out.join("impact_force_vs_height.svg"),
        &format!("{}: impact force against drop height", scenario.spec.name),
        "drop height (mm)",
        "impact force (N)",
        &curves,
        false,
    )?;
    let last = last.ok_or("drop series: no heights")?;
    let wall_seconds = started.elapsed().as_secs_f64();
    let mut obs = serde_json::Map::new();
    obs.insert("drops".into(), json!(rows));
    Ok(Summary {
        scenario: scenario.spec.name.clone(),
        kind: scenario.spec.kind,
        seed: scenario.spec.seed,
        particles,
        steps,
        dt: last.dt,
        simulated_time_s: 0.0,
        wall_seconds,
        particle_steps_per_second: particles as f64 * steps as f64 / wall_seconds.max(1e-9),
        threads: rayon::current_num_threads(),
        neighbour_builds: 0,
        time_step: last.time_step.clone(),
        observables: obs,
        walls: Vec::<WallReport>::new(),
        setup_wall_seconds: 0.0,
        step_timings: None,
    })
}
