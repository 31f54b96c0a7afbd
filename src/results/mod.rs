//! The results document: the shipped bench-test scenarios run through the batch runner
//! (cached, so a second `dibble results` re-runs nothing) and set beside the study's
//! measurements, written as Markdown stamped with the date and the commit it was made from.
//!
//! What is run is a plan file (`scenarios/results.toml`): the measurements file (in the
//! format of [`crate::diagnosis::measurements`]) and the
//! scenarios. Each scenario's observables are set beside the measured rows of its kind
//! whose conditions match (a drop's `height_mm`): the film's reading (mean over frame phases)
//! beside the measured impact force, the matrix loss, the restitution beside the measured
//! range, the static friction of the incline. A measured range `lo-hi` is met when the
//! simulated value lies in it. The plan's comparisons add `dibble compare` reports, its
//! studies their replicates' means beside the measurements (the `studies` module), and its
//! `[cluster]` table the Slurm section ([`cluster`], measured anew each time, not cached).

pub mod cluster;
mod studies;

use crate::batch::overrides::BaseScenario;
use crate::batch::results::{ResultRow, ResultsTable};
use crate::batch::runner::{
    dem_executor, run_batch, BatchDir, BatchOptions, RunRecord, RunRequest,
};
use crate::run::{RunControl, RunError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The plan file of the results document.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultsPlan {
    /// Measured data (long form: experiment, condition, observable, value, unit, note),
    /// relative to the plan file.
    pub measurements: String,
    /// The scenarios to run, relative to the plan file.
    pub scenarios: Vec<String>,
    /// Models under test held against measurements by `dibble compare`, their reports set
    /// into the document (runs kept in `<out>/compare-<model name>/`).
    #[serde(default)]
    pub compare: Vec<ComparePlan>,
    /// Studies (`dibble study` files, relative to the plan file) whose replicates are set
    /// beside the measurements as mean ± SD (the `studies` module; runs kept in
    /// `<out>/<study name>/`).
    #[serde(default)]
    pub studies: Vec<String>,
    /// The Slurm section: a calibration run locally and through the Slurm controller that
    /// answers here, measured anew each time ([`cluster`]).
    #[serde(default)]
    pub cluster: Option<cluster::ClusterPlan>,
    #[serde(skip)]
    base_dir: PathBuf,
}

impl ResultsPlan {
    /// Reads a plan file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let mut plan: Self =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if plan.scenarios.is_empty() {
            return Err(format!(
                "{}: key 'scenarios': found an empty list, expected scenario files",
                path.display()
            ));
        }
        plan.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(plan)
    }
}

/// One comparison of the results document.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparePlan {
    /// The model under test, relative to the plan file.
    pub model: String,
    /// The measurements, relative to the plan file.
    pub measurements: String,
    /// Measured rows the model does not simulate: `EXPERIMENT` or `EXPERIMENT:OBSERVABLE`.
    #[serde(default)]
    pub skip: Vec<String>,
}

/// Runs the comparisons of `plan` (cached below `out`) and returns their reports, each
/// opened by a line saying what was left out.
fn comparisons(
    plan: &ResultsPlan,
    out: &Path,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    use crate::diagnosis::{compare, engine, measurements, model_file};
    let mut text = String::new();
    for c in &plan.compare {
        let model = model_file::ComparisonModel::load(&plan.base_dir.join(&c.model))?;
        let read = measurements::Measurements::read(&plan.base_dir.join(&c.measurements))?;
        let before = read.rows.len();
        let (data, _) = read.without(&c.skip)?;
        let mut data = model.route(data);
        data.file = format!("scenarios/{}", c.measurements);
        let root = out.join(format!(
            "compare-{}",
            crate::io::plot::file_safe(&model.name)
        ));
        let engine = engine::Engine::new(
            &model,
            &root,
            &engine::EngineOptions {
                progress,
                control: control.clone(),
                ..Default::default()
            },
            &dem_executor,
        )?;
        let variant = model.baseline();
        let outcome = compare::compare(&engine, &variant, &data, &root.join("compare"))?;
        let report = compare::report(
            &model,
            &variant,
            &data,
            &outcome.comparison,
            &outcome.film_ceilings,
        );
        // One level down: the document's sections are ##.
        let report = report.replacen("# ", "## Compare: ", 1);
        text.push_str(&report);
        let _ = writeln!(
            text,
            "
Made by `dibble compare scenarios/{} scenarios/{}{}`; {} measured rows left out{}. Plots in `{}`.
",
            c.model,
            c.measurements,
            if c.skip.is_empty() {
                String::new()
            } else {
                format!(" --skip {}", c.skip.join(","))
            },
            before - data.rows.len(),
            if c.skip.is_empty() {
                String::new()
            } else {
                format!(" ({})", c.skip.join(", "))
            },
            root.join("compare").display()
        );
    }
    Ok(text)
}

/// One measured row.
#[derive(Clone, Debug)]
struct Measured {
    experiment: String,
    condition: BTreeMap<String, String>,
    observable: String,
    /// The value, or the range lo–hi.
    value: (f64, f64),
    unit: String,
    note: String,
}

fn read_measurements(path: &Path) -> Result<Vec<Measured>, String> {
    use crate::diagnosis::measurements::{Measurements, Uncertainty};
    let file = Measurements::read(path)?;
    Ok(file
        .rows
        .into_iter()
        .map(|r| Measured {
            value: match r.uncertainty {
                Uncertainty::Range(lo, hi) => (lo, hi),
                _ => (r.value, r.value),
            },
            experiment: r.experiment,
            condition: r.conditions,
            observable: r.observable,
            unit: r.unit,
            note: r.source,
        })
        .collect())
}

/// The simulated observable a measured one is read as, by experiment kind.
fn simulated_name(observable: &str) -> Option<&'static str> {
    Some(match observable {
        "impact_force" => "impact_force_sensor_phase_mean_n",
        "matrix_loss" => "matrix_loss_pct",
        "pot_soil_restitution" => "restitution",
        "pot_soil_static_friction" => "static_friction",
        "firmness" => "firmness_n_cm2",
        _ => return None,
    })
}

/// `simulated` against `measured`: the relative error for a value, whether a range is met.
fn verdict(simulated: Option<f64>, measured: (f64, f64)) -> String {
    let Some(s) = simulated else {
        return "no value".into();
    };
    if measured.0 == measured.1 {
        format!("{:+.1} %", 100.0 * (s - measured.0) / measured.0)
    } else if (measured.0..=measured.1).contains(&s) {
        "in range".into()
    } else if s > measured.1 {
        format!("above by {:.3}", s - measured.1)
    } else {
        format!("below by {:.3}", measured.0 - s)
    }
}

fn show(value: (f64, f64)) -> String {
    if value.0 == value.1 {
        format!("{}", value.0)
    } else {
        format!("{}–{}", value.0, value.1)
    }
}

/// The date (UTC) as YYYY-MM-DD.
pub(crate) fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The commit the working tree is at, with "+ local changes" when it differs from it.
pub(crate) fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(hash) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{hash} + local changes")
            } else {
                hash
            }
        }
        None => "unknown (not a git checkout)".into(),
    }
}

/// Runs the plan at `plan_file` into `out` (its batch directory) and writes the document
/// to `doc`; returns a short summary. `control` is handed to every run.
pub fn write_results(
    plan_file: &Path,
    out: &Path,
    doc: &Path,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    let plan = ResultsPlan::load(plan_file)?;
    let measured = read_measurements(&plan.base_dir.join(&plan.measurements))?;
    let mut requests = Vec::new();
    for file in &plan.scenarios {
        let path = plan.base_dir.join(file);
        let resolved = BaseScenario::load(&path)?
            .resolve(&[])
            .map_err(|e| e.to_string())?;
        let label = Path::new(file)
            .file_stem()
            .map_or(file.clone(), |s| s.to_string_lossy().into_owned());
        requests.push(RunRequest {
            group: label.clone(),
            label,
            overrides: BTreeMap::new(),
            resolved,
        });
    }
    let dir = BatchDir::create(out)?;
    let table = ResultsTable {
        factors: Vec::new(),
        responses: Vec::new(),
        rows: requests
            .iter()
            .map(|r| ResultRow {
                label: r.label.clone(),
                replicate: 0,
                coded: Vec::new(),
                actual: Vec::new(),
                hash: r.resolved.hash.clone(),
            })
            .collect(),
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let batch = BatchOptions::new(Some(1), Some(cores), progress).with_control(control.clone());
    let report = run_batch(&dir, &requests, &table, &batch, &dem_executor)?;
    if report.interrupted {
        return Err(RunError::BatchInterrupted(format!(
            "{} of {} scenarios finished",
            report.results.iter().filter(|r| r.is_ok()).count(),
            requests.len()
        )));
    }
    let records = report.records()?;
    let mut text = document(&plan, &requests, &records, &measured);
    text.push_str(&comparisons(&plan, out, progress, control)?);
    text.push_str(&studies::section(
        &plan.base_dir,
        &plan.studies,
        &plan.base_dir.join(&plan.measurements),
        out,
        progress,
        control,
    )?);
    if let Some(c) = &plan.cluster {
        text.push_str(&cluster::section(&plan.base_dir, c, out));
    }
    if let Some(parent) = doc.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    crate::io::write_atomic(doc, text.as_bytes())?;
    Ok(format!(
        "{} scenarios ({} run now, {} from {}); written {}\n",
        requests.len(),
        report.executed,
        report.cache_hits,
        dir.runs().display(),
        doc.display()
    ))
}

fn document(
    plan: &ResultsPlan,
    requests: &[RunRequest],
    records: &[RunRecord],
    measured: &[Measured],
) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# dibble against the study's measurements\n");
    let _ = writeln!(
        out,
        "Made by `dibble results` on {} from commit {}, with the scenarios of \
         `scenarios/results.toml` and the measurements of `scenarios/{}`. Do not edit by hand: \
         run the command again.\n",
        today(),
        commit(),
        plan.measurements
    );
    let _ = writeln!(
        out,
        "The film's reading is the mean over 100 frame phases of what the scanning film records \
         (a single drop's reading depends on where its frames fall; the measured value is a mean \
         of repeated drops). A single drop's matrix loss is a draw: one broken bond can free a \
         corner of the pot, so it is compared as a mean over replicates, not one run against \
         another.\n"
    );
    for (request, record) in requests.iter().zip(records) {
        let kind = request.resolved.scenario.spec.kind.as_str();
        let _ = writeln!(
            out,
            "## {} (`kind = \"{kind}\"`)\n",
            request.resolved.scenario.spec.name
        );
        let _ = writeln!(
            out,
            "{} particles, {} steps, {:.0} s of wall clock; run `{}`.\n",
            record.particles, record.steps, record.wall_seconds, record.hash
        );
        match kind {
            "drop_series" => series_table(&mut out, record, measured),
            _ => single_table(&mut out, kind, record, measured),
        }
    }
    out
}

fn series_table(out: &mut String, record: &RunRecord, measured: &[Measured]) {
    let _ = writeln!(
        out,
        "| height | film reading (phase mean) | measured | error | true peak | matrix loss | restitution |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let drops = record.observables.get("drops").and_then(|d| d.as_array());
    for d in drops.into_iter().flatten() {
        let number = |k: &str| d.get(k).and_then(|v| v.as_f64());
        let Some(mm) = number("height_mm") else {
            continue;
        };
        let reading = number("film_reading_n");
        let m = measured.iter().find(|m| {
            m.experiment == "drop"
                && m.observable == "impact_force"
                && m.condition
                    .get("height_mm")
                    .and_then(|h| h.parse::<f64>().ok())
                    == Some(mm)
        });
        let _ = writeln!(
            out,
            "| {mm} mm | {} | {} | {} | {} | {} | {} |",
            fmt(reading, " N"),
            m.map_or("—".into(), |m| format!("{} {}", show(m.value), m.unit)),
            m.map_or("—".into(), |m| verdict(reading, m.value)),
            fmt(number("impact_force_peak_n"), " N"),
            fmt(number("matrix_loss_pct"), " %"),
            fmt(number("restitution"), ""),
        );
    }
    let _ = writeln!(out);
}

fn single_table(out: &mut String, kind: &str, record: &RunRecord, measured: &[Measured]) {
    let experiment = if kind == "drop" { "drop" } else { kind };
    let height = record
        .observables
        .get("drop_height_m")
        .and_then(|v| v.as_f64())
        .map(|h| (h * 1e3).round());
    let rows: Vec<&Measured> = measured
        .iter()
        .filter(|m| m.experiment == experiment)
        .filter(|m| match (m.condition.get("height_mm"), height) {
            (Some(h), Some(mm)) => h.parse::<f64>().ok() == Some(mm),
            (Some(_), None) => false,
            (None, _) => true,
        })
        .filter(|m| simulated_name(&m.observable).is_some())
        .collect();
    let _ = writeln!(out, "| observable | dibble | measured | verdict | note |");
    let _ = writeln!(out, "|---|---|---|---|---|");
    for m in &rows {
        let name = simulated_name(&m.observable).expect("filtered");
        let simulated = record.number(name);
        let _ = writeln!(
            out,
            "| {} (`{name}`) | {} | {} {} | {} | {} |",
            m.observable,
            fmt(simulated, ""),
            show(m.value),
            m.unit,
            verdict(simulated, m.value),
            m.note
        );
    }
    for (name, unit) in [
        ("impact_force_peak_n", " N"),
        ("impact_force_sensor_n", " N"),
        ("matrix_loss_pct", " %"),
        ("restitution", ""),
        ("bounce_height_mm", " mm"),
        ("slide_angle_deg", "°"),
        ("static_friction", ""),
        ("peak_firmness_n_cm2", " N/cm²"),
    ] {
        if rows
            .iter()
            .any(|m| simulated_name(&m.observable) == Some(name))
        {
            continue;
        }
        if let Some(v) = record.number(name) {
            let _ = writeln!(out, "| `{name}` | {} | — | — | |", fmt(Some(v), unit));
        }
    }
    if let Some(onset) = record.observables.get("onset").and_then(|v| v.as_str()) {
        let _ = writeln!(
            out,
            "| onset | {onset} | — | — | slide, tip, or none up to the largest tilt |"
        );
    }
    let _ = writeln!(out);
}

fn fmt(value: Option<f64>, unit: &str) -> String {
    match value {
        Some(v) if v.abs() >= 100.0 => format!("{v:.1}{unit}"),
        Some(v) => format!("{v:.3}{unit}"),
        None => "—".into(),
    }
}
