//! A series of drops from several heights (the study's Table 4), set beside the measured
//! impact forces. The drops are one sweep through the shared batch runner
//! ([`crate::batch::runner`]): each height is the scenario resolved as `kind = "drop"` with
//! that `drop.height`, run in parallel (one single-threaded drop per core), its result kept
//! as `OUT/runs/<hash>.json` and its outputs in `OUT/runs/<hash>/`, so a series run again
//! re-runs nothing it has, and an interrupted series resumes (`dibble resume OUT`): the
//! finished drops are kept and the interrupted ones go on from their checkpoints. Then a
//! table (`series_results.csv`, one row per height with the run's directory) and a plot of
//! force against height (`impact_force_vs_height.svg`).
//!
//! Measurements are read from a measurements file (the format of
//! [`crate::diagnosis::measurements`], see `scenarios/measurements/README.md`): the rows
//! with experiment `drop`, a `height_mm` and the chosen observable.

use super::control::run_sweep;
use super::drop::DropSpec;
use crate::batch::overrides::{BaseScenario, Override, TargetPath};
use crate::batch::results::{ResultRow, ResultsTable};
use crate::batch::runner::{BatchDir, RunRequest};
use crate::dem::timestep::TimeStepReport;
use crate::io::plot::{line_plot, Curve};
use crate::run::{RunControl, RunError, RunOptions, Summary, WallReport};
use crate::scenario::kinds::{from_table, KindSchema, KindSettings, RunSize};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The settings of a drop-series scenario: the drop (`[drop]`, its height replaced by each
/// of the series') and the series (`[series]`).
#[derive(Clone, Debug, Serialize)]
pub struct SeriesSettings {
    /// The `[drop]` table.
    pub drop: DropSpec,
    /// The `[series]` table.
    pub series: SeriesSpec,
}

fn parse(mut tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    let table = |tables: &mut toml::Table, name: &str, what: &str| match tables.remove(name) {
        Some(toml::Value::Table(t)) => Ok(t),
        _ => Err(format!(
            "{at}: key '{name}': missing; kind = \"drop_series\" needs a [{name}] table ({what})"
        )),
    };
    let drop = DropSpec::parse(table(&mut tables, "drop", "the drop: pot, bed, film")?, at)?;
    let series: SeriesSpec = from_table(table(&mut tables, "series", "'heights'")?, at, "series")?;
    series.validate(at)?;
    Ok(Arc::new(SeriesSettings { drop, series }))
}

inventory::submit! {
    KindSchema {
        name: "drop_series",
        summary: "drops from several heights as one cached, parallel sweep, beside measured impact forces (the study's Table 4)",
        tables: &["drop", "series"],
        parse,
    }
}

impl KindSettings for SeriesSettings {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        }
    }

    fn describe(&self) -> Option<String> {
        Some(format!(
            "drops from {:?} m, each a drop run (soil bed and pot are built or read from the cache at run time)",
            self.series.heights
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        run_series(scenario, &self.series, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        // One drop per height, one after another at worst.
        let one = super::drop::assembly_size(scenario, &self.drop.assembly)?;
        Some(RunSize {
            particles: one.particles,
            steps: one.steps * self.series.heights.len() as f64,
        })
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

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

/// Reads the drop rows of a measurements file (the format of
/// [`crate::diagnosis::measurements`]) for `observable`: each needs a `height_mm`. In order
/// of height, whatever the file's order, so that the measured curve is drawn along it.
pub fn read_drop_measurements(path: &Path, observable: &str) -> Result<Vec<MeasuredDrop>, String> {
    let file = crate::diagnosis::measurements::Measurements::read(path)?;
    let mut out = Vec::new();
    for r in file.rows {
        if r.experiment != "drop" || r.observable != observable {
            continue;
        }
        let text = r.conditions.get("height_mm").ok_or_else(|| {
            format!(
                "{}: line {}: column 'height_mm': empty, expected the drop height (mm)",
                file.file, r.line
            )
        })?;
        let height_mm = text.parse::<f64>().map_err(|_| {
            format!(
                "{}: line {}: column 'height_mm': found \"{text}\", expected a number",
                file.file, r.line
            )
        })?;
        out.push(MeasuredDrop {
            height_mm,
            value: r.value,
        });
    }
    out.sort_by(|a, b| a.height_mm.total_cmp(&b.height_mm));
    Ok(out)
}

/// Runs every drop of the series through the batch runner and compares.
fn run_series(
    scenario: &Scenario,
    series: &SeriesSpec,
    out: &Path,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    let measured = match &series.measurements {
        Some(file) => read_drop_measurements(&scenario.base_dir.join(file), &series.observable)?,
        None => Vec::new(),
    };
    let started = Instant::now();
    let base = BaseScenario::of_scenario(scenario)?.reshaped("series", &[("kind", "drop")]);
    let height = TargetPath::parse("drop.height")?;
    let mut requests = Vec::new();
    for &h in &series.heights {
        let resolved = base
            .resolve(&[Override::number(height.clone(), h)])
            .map_err(|e| e.to_string())?;
        requests.push(RunRequest {
            label: format!("h{:.0}", (h * 1e3).round()),
            group: "drop".into(),
            overrides: BTreeMap::from([("drop.height".to_string(), json!(h))]),
            resolved,
        });
    }
    let dir = BatchDir::create(out)?;
    let table = ResultsTable {
        factors: vec!["drop.height".into()],
        responses: vec![
            "impact_force_sensor_phase_mean_n".into(),
            "impact_force_peak_n".into(),
            "matrix_loss_pct".into(),
            "restitution".into(),
        ],
        rows: requests
            .iter()
            .zip(&series.heights)
            .map(|(r, &h)| ResultRow {
                label: r.label.clone(),
                replicate: 0,
                coded: Vec::new(),
                actual: vec![h],
                hash: r.resolved.hash.clone(),
            })
            .collect(),
    };
    let records = run_sweep(scenario, out, &requests, &table, options, control)?;
    let mut rows = Vec::new();
    let mut flat = serde_json::Map::new();
    let mut csv_text = String::from(
        "height_mm,impact_force_peak_n,impact_force_sensor_n,impact_force_sensor_phase_mean_n,matrix_loss_pct,restitution,measured_n,relative_error_pct,run_dir\n",
    );
    let (mut steps, mut particles) = (0u64, 0usize);
    let mut time_step: Option<TimeStepReport> = None;
    for (record, &h) in records.iter().zip(&series.heights) {
        let get = |k: &str| record.number(k).unwrap_or(f64::NAN);
        let reading = get("impact_force_sensor_phase_mean_n");
        let reading = if reading.is_finite() {
            reading
        } else {
            get("impact_force_sensor_n")
        };
        let mm = (h * 1e3).round();
        let m = measured
            .iter()
            .find(|m| (m.height_mm - h * 1e3).abs() < 0.5)
            .map(|m| m.value);
        let error = m.map(|m| 100.0 * (reading - m) / m);
        let run_dir = format!("runs/{}", record.hash);
        csv_text.push_str(&format!(
            "{mm},{},{},{},{},{},{},{},{run_dir}\n",
            get("impact_force_peak_n"),
            get("impact_force_sensor_n"),
            get("impact_force_sensor_phase_mean_n"),
            get("matrix_loss_pct"),
            get("restitution"),
            m.map_or(String::new(), |v| v.to_string()),
            error.map_or(String::new(), |v| format!("{v:.2}")),
        ));
        let row = json!({
            "height_mm": mm,
            "impact_force_peak_n": get("impact_force_peak_n"),
            "impact_force_sensor_n": get("impact_force_sensor_n"),
            "film_reading_n": reading,
            "matrix_loss_pct": get("matrix_loss_pct"),
            "restitution": get("restitution"),
            "measured_n": m,
            "relative_error_pct": error,
            "run_dir": run_dir,
        });
        // Each drop's numbers also as `h<mm>.<observable>`, so that a study or a calibration
        // over a series reads them as it reads any run's (`h350.film_reading_n`).
        for (key, value) in row.as_object().into_iter().flatten() {
            if key != "height_mm" && value.is_number() {
                flat.insert(format!("h{mm}.{key}"), value.clone());
            }
        }
        rows.push(row);
        steps += record.steps;
        particles = record.particles;
        time_step = read_time_step(&dir.output_dir(&record.hash)).or(time_step);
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
    let time_step = time_step.ok_or("drop series: no drop reported its time step")?;
    let wall_seconds = started.elapsed().as_secs_f64();
    let mut obs = flat;
    obs.insert("drops".into(), json!(rows));
    let label = scenario.label();
    Ok(Summary {
        scenario: label.scenario,
        kind: label.kind,
        seed: label.seed,
        particles,
        steps,
        dt: time_step.dt,
        simulated_time_s: 0.0,
        wall_seconds,
        particle_steps_per_second: particles as f64 * steps as f64 / wall_seconds.max(1e-9),
        threads: rayon::current_num_threads(),
        neighbour_builds: 0,
        time_step,
        observables: obs,
        walls: Vec::<WallReport>::new(),
        setup_wall_seconds: 0.0,
        step_timings: None,
        substeps: None,
    })
}

/// The time step a run's summary.json in `dir` reports.
pub(crate) fn read_time_step(dir: &Path) -> Option<TimeStepReport> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let summary: serde_json::Value = serde_json::from_str(&text).ok()?;
    serde_json::from_value(summary.get("time_step")?.clone()).ok()
}
