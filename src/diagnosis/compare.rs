//! `dibble compare MODEL.toml MEASUREMENTS.csv`: every measured condition re-simulated
//! (through [`super::engine`]), each measured value set beside its prediction, and where the
//! model fails.
//!
//! For each measured value y with standard uncertainty u_m (from the file, or the model's
//! `unreported_uncertainty` × |y| where it gives none) and prediction ŷ (the mean over the
//! replicates, standard error u_s): the residual r = ŷ − y, the normalised residual
//! z = r / √(u_m² + u_s²), its χ² = z², and the relative error r / y. The model fails a
//! point when |z| > 2. Summary: χ² per point and the RMS relative error.
//!
//! Written to the output directory: `comparison.csv` (one row per measured value),
//! `report.md`, `predicted-vs-measured.svg` (each observable relative to its mean measured
//! value, on the 1:1 line), `<experiment>-<observable>.svg` against each condition that
//! takes more than one value (a number, or true / false as 1 / 0), measured and predicted
//! with their bars, one pair of lines per setting of the other conditions, and
//! `z-vs-<condition>.svg`. The report also sets each measured film reading against what its
//! impact can give a sampled film ([`super::consistency`]). Each compare also
//! appends one row to the ledger ([`super::ledger`]).

use super::engine::{Engine, Point, PointPrediction, Prediction};
use super::measurements::{Measurement, Measurements};
use super::model_file::{ComparisonModel, Variant};
use super::plots::{points_plot, Guides, Marked, Series};
use crate::io::numbers::significant;
use crate::io::plot::file_safe;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One measured value beside its prediction.
#[derive(Debug, Clone)]
pub struct Residual {
    /// The measured row.
    pub measured: Measurement,
    /// Index into the points.
    pub point: usize,
    /// The prediction.
    pub predicted: Prediction,
    /// Standard uncertainty of the measured value.
    pub measured_sigma: f64,
    /// Whether that uncertainty was assumed (the row gives none).
    pub assumed: bool,
    /// √(u_m² + u_s²).
    pub sigma: f64,
    /// ŷ − y.
    pub residual: f64,
    /// r / σ.
    pub z: f64,
}

impl Residual {
    /// r / y.
    pub fn relative(&self) -> f64 {
        self.residual / self.measured.value
    }
}

/// A comparison of one variant with the measurements.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The measured conditions.
    pub points: Vec<Point>,
    /// One per measured value, in file order.
    pub residuals: Vec<Residual>,
}

/// The measured conditions of `measurements`, each once, in order of first appearance.
pub fn points_of(measurements: &Measurements) -> Vec<Point> {
    let mut points: Vec<Point> = Vec::new();
    for r in &measurements.rows {
        let p = Point {
            experiment: r.experiment.clone(),
            conditions: r.conditions.clone(),
        };
        if !points.contains(&p) {
            points.push(p);
        }
    }
    points
}

/// Index of the point of `row` among `points`.
pub fn point_of(points: &[Point], row: &Measurement) -> usize {
    points
        .iter()
        .position(|p| p.experiment == row.experiment && p.conditions == row.conditions)
        .expect("points are made from the rows")
}

/// Measured uncertainty of `row`: its own, or `relative` × |value| (true: assumed).
pub fn measured_sigma(row: &Measurement, relative: f64) -> (f64, bool) {
    match row.standard_uncertainty() {
        Some(u) if u > 0.0 => (u, false),
        _ => (relative * row.value.abs().max(1e-300), true),
    }
}

impl Comparison {
    /// Sets `predictions` (one per point) beside `measurements`.
    pub fn of(
        measurements: &Measurements,
        points: &[Point],
        predictions: &[PointPrediction],
        unreported_uncertainty: f64,
    ) -> Self {
        let residuals = measurements
            .rows
            .iter()
            .map(|row| {
                let point = point_of(points, row);
                let predicted = predictions[point][&row.observable];
                let (measured_sigma, assumed) = measured_sigma(row, unreported_uncertainty);
                let sigma = (measured_sigma.powi(2) + predicted.standard_error().powi(2)).sqrt();
                let residual = predicted.mean - row.value;
                Residual {
                    measured: row.clone(),
                    point,
                    predicted,
                    measured_sigma,
                    assumed,
                    sigma,
                    residual,
                    z: residual / sigma,
                }
            })
            .collect();
        Self {
            points: points.to_vec(),
            residuals,
        }
    }

    /// Σ z².
    pub fn chi2(&self) -> f64 {
        self.residuals.iter().map(|r| r.z * r.z).sum()
    }

    /// χ² per measured value.
    pub fn chi2_per_point(&self) -> f64 {
        self.chi2() / self.residuals.len() as f64
    }

    /// √(mean of (r/y)²).
    pub fn rms_relative_error(&self) -> f64 {
        let n = self.residuals.len() as f64;
        (self
            .residuals
            .iter()
            .map(|r| r.relative().powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }

    /// The values the model fails (|z| > 2).
    pub fn failing(&self) -> Vec<&Residual> {
        self.residuals.iter().filter(|r| r.z.abs() > 2.0).collect()
    }
}

/// What a compare produced.
#[derive(Debug, Clone)]
pub struct CompareOutcome {
    /// The comparison.
    pub comparison: Comparison,
    /// The measured film readings against what their impacts can give.
    pub film_ceilings: Vec<super::consistency::FilmCeiling>,
    /// The output directory.
    pub out_dir: PathBuf,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Runs executed and answered from the cache.
    pub executed: usize,
    /// Runs answered from the cache.
    pub cached: usize,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// The terminal summary.
    pub summary: String,
}

/// Compares `variant` of `model` with `measurements`, writing into `out_dir`.
pub fn compare(
    engine: &Engine<'_>,
    variant: &Variant,
    measurements: &Measurements,
    out_dir: &Path,
) -> Result<CompareOutcome, crate::run::RunError> {
    let started = std::time::Instant::now();
    let model = engine.model;
    measurements
        .check_names(
            &model.experiment_names(),
            &|e| model.observable_names(e),
            &model.origin,
        )
        .map_err(crate::run::RunError::Failed)?;
    let points = points_of(measurements);
    let predictions = engine.predict(std::slice::from_ref(variant), &points)?;
    let comparison = Comparison::of(
        measurements,
        &points,
        &predictions[0],
        model.settings.unreported_uncertainty,
    );
    std::fs::create_dir_all(out_dir)
        .map_err(|e| crate::run::RunError::Failed(format!("{}: {e}", out_dir.display())))?;
    let mut files = write_table(&comparison, out_dir).map_err(crate::run::RunError::Failed)?;
    files.extend(draw(&comparison, measurements, out_dir).map_err(crate::run::RunError::Failed)?);
    let film_ceilings = super::consistency::film_ceilings(model, measurements, |point| {
        engine.first_record(variant, point)
    });
    let report = report(model, variant, measurements, &comparison, &film_ceilings);
    let report_path = out_dir.join("report.md");
    crate::io::write_atomic(&report_path, report.as_bytes())
        .map_err(crate::run::RunError::Failed)?;
    files.push(report_path);
    let mut summary = summary_line(&comparison);
    let above = film_ceilings.iter().filter(|c| c.exceeded()).count();
    if above > 0 {
        let _ = write!(
            summary,
            "; {above} measured film reading{} above what the impact can give (report.md)",
            if above == 1 { "" } else { "s" }
        );
    }
    Ok(CompareOutcome {
        comparison,
        film_ceilings,
        out_dir: out_dir.to_path_buf(),
        files,
        executed: engine.executed.get(),
        cached: engine.cached.get(),
        wall_seconds: started.elapsed().as_secs_f64(),
        summary,
    })
}

/// `χ²/point 3.1 over 7 values, RMS relative error 18 %, 4 failing (|z| > 2)`.
pub fn summary_line(c: &Comparison) -> String {
    format!(
        "χ²/point {} over {} values, RMS relative error {} %, {} failing (|z| > 2)",
        significant(c.chi2_per_point(), 3),
        c.residuals.len(),
        significant(100.0 * c.rms_relative_error(), 3),
        c.failing().len()
    )
}

fn write_table(c: &Comparison, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let e = |e: csv::Error| format!("comparison.csv: {e}");
    w.write_record([
        "experiment",
        "conditions",
        "observable",
        "measured",
        "measured_sd",
        "measured_sd_assumed",
        "predicted",
        "predicted_sd",
        "replicates",
        "residual",
        "relative_error",
        "z",
        "chi2",
        "fails",
    ])
    .map_err(e)?;
    for r in &c.residuals {
        w.write_record([
            r.measured.experiment.clone(),
            r.measured.condition_text(),
            r.measured.observable.clone(),
            format!("{}", r.measured.value),
            format!("{}", r.measured_sigma),
            format!("{}", r.assumed),
            format!("{}", r.predicted.mean),
            r.predicted.sd.map_or(String::new(), |s| format!("{s}")),
            r.predicted.n.to_string(),
            format!("{}", r.residual),
            format!("{}", r.relative()),
            format!("{}", r.z),
            format!("{}", r.z * r.z),
            format!("{}", r.z.abs() > 2.0),
        ])
        .map_err(e)?;
    }
    let path = dir.join("comparison.csv");
    crate::io::write_atomic(&path, &w.into_inner().map_err(|e| e.to_string())?)?;
    Ok(vec![path])
}

/// The observables measured, as (experiment, observable), in order of appearance.
fn observables(c: &Comparison) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for r in &c.residuals {
        let key = (r.measured.experiment.clone(), r.measured.observable.clone());
        if !out.contains(&key) {
            out.push(key);
        }
    }
    out
}

/// The value of condition `column` of `r` on a plot's axis: its number, or 0 / 1 for a
/// false / true condition (the planter entering the hole or not).
fn numeric_condition(r: &Residual, column: &str) -> Option<f64> {
    let text = r.measured.conditions.get(column)?;
    truth_value(text).or_else(|| text.parse().ok())
}

/// 1 / 0 for a true / false condition cell, None for any other text.
fn truth_value(text: &str) -> Option<f64> {
    match text.to_ascii_lowercase().as_str() {
        "true" => Some(1.0),
        "false" => Some(0.0),
        _ => None,
    }
}

/// The ticks of a true/false condition's axis: false at 0, true at 1.
fn true_false() -> Vec<(f64, String)> {
    vec![(0.0, "false".into()), (1.0, "true".into())]
}

/// Whether every value of `column` among `rows` is true or false.
fn is_boolean(rows: &[&&Residual], column: &str) -> bool {
    rows.iter().all(|r| {
        r.measured
            .conditions
            .get(column)
            .is_some_and(|t| truth_value(t).is_some())
    })
}

/// The other conditions of `r` than `column`, as `k=v, …` (empty when there are none).
fn other_conditions(r: &Residual, column: &str) -> String {
    r.measured
        .conditions
        .iter()
        .filter(|(k, _)| k.as_str() != column)
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn draw(c: &Comparison, m: &Measurements, dir: &Path) -> Result<Vec<PathBuf>, String> {
    // The plots against conditions of an earlier compare here: which are drawn depends on
    // the data, so one left from other data would be taken for this one's.
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".svg") && name.contains("-vs-") && name != "predicted-vs-measured.svg" {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    let mut files = Vec::new();
    let obs = observables(c);
    // Parity: each observable relative to its mean measured value.
    let mut parity = Vec::new();
    for (experiment, observable) in &obs {
        let rows: Vec<&Residual> = c
            .residuals
            .iter()
            .filter(|r| {
                &r.measured.experiment == experiment && &r.measured.observable == observable
            })
            .collect();
        let scale = rows.iter().map(|r| r.measured.value.abs()).sum::<f64>() / rows.len() as f64;
        let scale = if scale > 0.0 { scale } else { 1.0 };
        parity.push(Series {
            label: format!("{experiment}: {observable}"),
            points: rows
                .iter()
                .map(|r| Marked {
                    x: r.measured.value / scale,
                    y: r.predicted.mean / scale,
                    x_err: r.measured_sigma / scale,
                    y_err: r.predicted.sd.unwrap_or(0.0) / scale,
                })
                .collect(),
            joined: false,
        });
    }
    let path = dir.join("predicted-vs-measured.svg");
    points_plot(
        &path,
        "predicted against measured (each observable over its mean measured value)",
        "measured / mean measured",
        "predicted / mean measured",
        &parity,
        &Guides {
            diagonal: true,
            ..Guides::default()
        },
    )?;
    files.push(path);
    for column in &m.condition_columns {
        let with: Vec<&Residual> = c
            .residuals
            .iter()
            .filter(|r| numeric_condition(r, column).is_some())
            .collect();
        if with.is_empty() {
            continue;
        }
        let mut z_series = Vec::new();
        let all_boolean = {
            let rows: Vec<&&Residual> = with.iter().collect();
            is_boolean(&rows, column)
        };
        for (experiment, observable) in &obs {
            let mut rows: Vec<&&Residual> = with
                .iter()
                .filter(|r| {
                    &r.measured.experiment == experiment && &r.measured.observable == observable
                })
                .collect();
            if rows.is_empty() {
                continue;
            }
            rows.sort_by(|a, b| {
                numeric_condition(a, column)
                    .partial_cmp(&numeric_condition(b, column))
                    .unwrap()
            });
            let x = |r: &Residual| numeric_condition(r, column).unwrap();
            let mut values: Vec<f64> = rows.iter().map(|r| x(r)).collect();
            values.dedup();
            z_series.push(Series {
                label: format!("{experiment}: {observable}"),
                points: rows
                    .iter()
                    .map(|r| Marked {
                        x: x(r),
                        y: r.z,
                        x_err: 0.0,
                        y_err: 0.0,
                    })
                    .collect(),
                // A curve only when each row is at its own value of the condition.
                joined: rows.len() > 1 && values.len() == rows.len(),
            });
            if values.len() > 1 {
                let unit = &rows[0].measured.unit;
                let path = dir.join(format!(
                    "{}-{}-vs-{}.svg",
                    file_safe(experiment),
                    file_safe(observable),
                    file_safe(column)
                ));
                // One measured and one predicted line for each setting of the other
                // conditions: points at other speeds or depths are not one curve.
                // True and false are two cases, not the ends of a curve.
                let boolean = is_boolean(&rows, column);
                let mut groups: Vec<String> = Vec::new();
                for r in &rows {
                    let g = other_conditions(r, column);
                    if !groups.contains(&g) {
                        groups.push(g);
                    }
                }
                let mut series = Vec::new();
                for g in &groups {
                    let of: Vec<&&&Residual> = rows
                        .iter()
                        .filter(|r| &other_conditions(r, column) == g)
                        .collect();
                    let named = |what: &str| {
                        if groups.len() > 1 && !g.is_empty() {
                            format!("{what}, {g}")
                        } else {
                            what.to_string()
                        }
                    };
                    series.push(Series {
                        label: named("measured"),
                        points: of
                            .iter()
                            .map(|r| Marked {
                                x: x(r),
                                y: r.measured.value,
                                x_err: 0.0,
                                y_err: r.measured_sigma,
                            })
                            .collect(),
                        joined: of.len() > 1 && !boolean,
                    });
                    series.push(Series {
                        label: named("predicted"),
                        points: of
                            .iter()
                            .map(|r| Marked {
                                x: x(r),
                                y: r.predicted.mean,
                                x_err: 0.0,
                                y_err: r.predicted.sd.unwrap_or(0.0),
                            })
                            .collect(),
                        joined: of.len() > 1 && !boolean,
                    });
                }
                points_plot(
                    &path,
                    &format!("{experiment}: {observable}, measured and predicted"),
                    column,
                    &if unit.is_empty() {
                        observable.clone()
                    } else {
                        format!("{observable} ({unit})")
                    },
                    &series,
                    &Guides {
                        x_names: if boolean { true_false() } else { Vec::new() },
                        ..Guides::default()
                    },
                )?;
                files.push(path);
            }
        }
        // A condition held at one value by every row says nothing against it.
        let mut xs = z_series.iter().flat_map(|s| s.points.iter().map(|p| p.x));
        let first = xs.next();
        if xs.all(|x| Some(x) == first) {
            continue;
        }
        let path = dir.join(format!("z-vs-{}.svg", file_safe(column)));
        points_plot(
            &path,
            &format!("normalised residual z against {column}"),
            column,
            "z = (predicted − measured) / σ",
            &z_series,
            &Guides {
                levels: vec![-2.0, 0.0, 2.0],
                x_names: if all_boolean {
                    true_false()
                } else {
                    Vec::new()
                },
                ..Guides::default()
            },
        )?;
        files.push(path);
    }
    Ok(files)
}

/// The Markdown report of a comparison.
pub fn report(
    model: &ComparisonModel,
    variant: &Variant,
    m: &Measurements,
    c: &Comparison,
    film_ceilings: &[super::consistency::FilmCeiling],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {} against {}\n", model.name, m.file);
    if !model.description.is_empty() {
        let _ = writeln!(s, "{}\n", model.description);
    }
    let _ = writeln!(s, "Model file: {}  ", model.origin);
    let _ = writeln!(s, "{}\n", describe_variant(model, variant));
    let _ = writeln!(s, "**{}**\n", summary_line(c));
    let _ = writeln!(
        s,
        "| experiment | conditions | observable | measured | predicted | residual | z |\n|---|---|---|---|---|---|---|"
    );
    for r in &c.residuals {
        let sd = r
            .predicted
            .sd
            .map_or(String::new(), |sd| format!(" ± {}", significant(sd, 2)));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} ± {}{} | {}{} (n {}) | {} ({} %) | {}{} |",
            r.measured.experiment,
            r.measured.condition_text(),
            r.measured.observable,
            significant(r.measured.value, 4),
            significant(r.measured_sigma, 2),
            if r.assumed { " (assumed)" } else { "" },
            significant(r.predicted.mean, 4),
            sd,
            r.predicted.n,
            significant(r.residual, 3),
            significant(100.0 * r.relative(), 3),
            significant(r.z, 3),
            if r.z.abs() > 2.0 { " **fails**" } else { "" },
        );
    }
    let failing = c.failing();
    let _ = writeln!(s);
    if failing.is_empty() {
        let _ = writeln!(s, "No value fails (every |z| ≤ 2).");
    } else {
        let _ = writeln!(s, "Where the model fails (|z| > 2):\n");
        for r in failing {
            let _ = writeln!(
                s,
                "- {} {} at [{}]: predicted {} against {} measured ({} %, z = {})",
                r.measured.experiment,
                r.measured.observable,
                r.measured.condition_text(),
                significant(r.predicted.mean, 4),
                significant(r.measured.value, 4),
                significant(100.0 * r.relative(), 3),
                significant(r.z, 3)
            );
        }
    }
    let _ = writeln!(
        s,
        "\nUncertainties: σ = √(u_m² + u_s²), u_m the measured value's standard uncertainty (SD/√repeats, a range's (hi − lo)/√12, or {} % of the value where the file gives none: marked assumed), u_s the standard error of the replicates' mean.",
        significant(100.0 * model.settings.unreported_uncertainty, 3)
    );
    s.push_str(&super::consistency::report_section(film_ceilings));
    s
}

/// Parameters and effects of a variant, in one line each.
pub fn describe_variant(model: &ComparisonModel, variant: &Variant) -> String {
    let params: Vec<String> = model
        .parameters
        .iter()
        .zip(&variant.values)
        .map(|(p, v)| format!("{} = {}", p.name, significant(*v, 4)))
        .collect();
    let effects: Vec<String> = variant.effects.iter().map(|e| e.label()).collect();
    format!(
        "Parameters: {}  \nEffects on: {}",
        if params.is_empty() {
            "none".into()
        } else {
            params.join(", ")
        },
        if effects.is_empty() {
            "none".into()
        } else {
            effects.join(", ")
        }
    )
}
