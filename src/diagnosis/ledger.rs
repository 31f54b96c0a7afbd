//! The ledger: one row per comparison, appended by every `dibble compare` (and by a
//! diagnosis for the model it starts from and the models it confirms), so that the error of
//! a model can be followed across its revisions — "watch the error fall". `dibble ledger`
//! prints it and plots χ² per point against revision, one line per measurements file.
//!
//! Columns: revision (row number), date, commit, model, model_file, content_hash (of every
//! resolved scenario the comparison ran: a changed parameter, effect or scenario is a new
//! revision), measurements, effects, parameters, points, chi2, chi2_per_point,
//! rms_relative_error, failing, label.

use super::compare::Comparison;
use super::model_file::{ComparisonModel, Variant};
use super::plots::{points_plot, Guides, Marked, Series};
use crate::io::numbers::significant;
use std::fmt::Write as _;
use std::path::Path;

const COLUMNS: [&str; 16] = [
    "revision",
    "date",
    "commit",
    "model",
    "model_file",
    "content_hash",
    "measurements",
    "effects",
    "parameters",
    "points",
    "chi2",
    "chi2_per_point",
    "rms_relative_error",
    "failing",
    "label",
    "source",
];

/// One ledger row.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Row number, from 1.
    pub revision: usize,
    /// Date (UTC).
    pub date: String,
    /// The commit of dibble.
    pub commit: String,
    /// Model name.
    pub model: String,
    /// Model file.
    pub model_file: String,
    /// Hash of what was simulated.
    pub content_hash: String,
    /// Measurements file.
    pub measurements: String,
    /// Effects on.
    pub effects: String,
    /// Parameter values.
    pub parameters: String,
    /// Measured values compared.
    pub points: usize,
    /// Σ z².
    pub chi2: f64,
    /// χ² per point.
    pub chi2_per_point: f64,
    /// RMS relative error.
    pub rms_relative_error: f64,
    /// Values with |z| > 2.
    pub failing: usize,
    /// The user's label of this revision.
    pub label: String,
    /// Which command wrote it.
    pub source: String,
}

/// Hash of the variant's resolved scenarios (one per experiment).
pub fn content_hash(model: &ComparisonModel, variant: &Variant) -> Result<String, String> {
    let mut text = String::new();
    for e in &model.experiments {
        let resolved = model.scenario(variant, e, &Default::default(), 0)?;
        text.push_str(&resolved.text);
    }
    Ok(crate::batch::overrides::run_hash(&text)[..16].to_string())
}

/// The entry for comparing `variant` of `model`.
pub fn entry(
    model: &ComparisonModel,
    variant: &Variant,
    measurements_file: &str,
    c: &Comparison,
    label: &str,
    source: &str,
) -> Result<Entry, String> {
    Ok(Entry {
        revision: 0,
        date: crate::results::today(),
        commit: crate::results::commit(),
        model: model.name.clone(),
        model_file: model.origin.clone(),
        content_hash: content_hash(model, variant)?,
        measurements: measurements_file.to_string(),
        effects: variant
            .effects
            .iter()
            .map(|e| e.label())
            .collect::<Vec<_>>()
            .join("; "),
        parameters: model
            .parameters
            .iter()
            .zip(&variant.values)
            .map(|(p, v)| format!("{}={}", p.name, significant(*v, 5)))
            .collect::<Vec<_>>()
            .join("; "),
        points: c.residuals.len(),
        chi2: c.chi2(),
        chi2_per_point: c.chi2_per_point(),
        rms_relative_error: c.rms_relative_error(),
        failing: c.failing().len(),
        label: label.to_string(),
        source: source.to_string(),
    })
}

/// Reads a ledger (empty when the file does not exist).
pub fn read(path: &Path) -> Result<Vec<Entry>, String> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let at = path.display().to_string();
    let mut reader = csv::Reader::from_path(path).map_err(|e| format!("{at}: {e}"))?;
    let headers = reader.headers().map_err(|e| format!("{at}: {e}"))?.clone();
    if headers.iter().collect::<Vec<_>>() != COLUMNS {
        return Err(format!(
            "{at}: not a ledger: expected the columns {COLUMNS:?}"
        ));
    }
    let mut out = Vec::new();
    for record in reader.records() {
        let r = record.map_err(|e| format!("{at}: {e}"))?;
        let line = r.position().map_or(0, |p| p.line());
        let num = |k: usize| {
            r.get(k).unwrap_or("").parse::<f64>().map_err(|_| {
                format!(
                    "{at}: line {line}: column '{}': expected a number",
                    COLUMNS[k]
                )
            })
        };
        let text = |k: usize| r.get(k).unwrap_or("").to_string();
        out.push(Entry {
            revision: num(0)? as usize,
            date: text(1),
            commit: text(2),
            model: text(3),
            model_file: text(4),
            content_hash: text(5),
            measurements: text(6),
            effects: text(7),
            parameters: text(8),
            points: num(9)? as usize,
            chi2: num(10)?,
            chi2_per_point: num(11)?,
            rms_relative_error: num(12)?,
            failing: num(13)? as usize,
            label: text(14),
            source: text(15),
        });
    }
    Ok(out)
}

/// Appends `entry` (numbered as the next revision) to the ledger at `path`, rewriting the
/// file atomically; returns the entry as written.
pub fn append(path: &Path, mut entry: Entry) -> Result<Entry, String> {
    let mut entries = read(path)?;
    entry.revision = entries.len() + 1;
    entries.push(entry.clone());
    let mut w = csv::Writer::from_writer(Vec::new());
    let e = |e: csv::Error| format!("{}: {e}", path.display());
    w.write_record(COLUMNS).map_err(e)?;
    for x in &entries {
        w.write_record([
            x.revision.to_string(),
            x.date.clone(),
            x.commit.clone(),
            x.model.clone(),
            x.model_file.clone(),
            x.content_hash.clone(),
            x.measurements.clone(),
            x.effects.clone(),
            x.parameters.clone(),
            x.points.to_string(),
            format!("{}", x.chi2),
            format!("{}", x.chi2_per_point),
            format!("{}", x.rms_relative_error),
            x.failing.to_string(),
            x.label.clone(),
            x.source.clone(),
        ])
        .map_err(e)?;
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    crate::io::write_atomic(path, &w.into_inner().map_err(|e| e.to_string())?)?;
    Ok(entry)
}

/// The table `dibble ledger` prints.
pub fn table(entries: &[Entry]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>4}  {:<10}  {:<22}  {:>9}  {:>8}  {:>7}  effects / parameters",
        "rev", "date", "model", "χ²/point", "RMS rel", "failing"
    );
    for e in entries {
        let _ = writeln!(
            s,
            "{:>4}  {:<10}  {:<22}  {:>9}  {:>7} %  {:>3}/{:<3}  {}{}{}",
            e.revision,
            e.date,
            e.model,
            significant(e.chi2_per_point, 3),
            significant(100.0 * e.rms_relative_error, 3),
            e.failing,
            e.points,
            if e.effects.is_empty() {
                "no effects"
            } else {
                &e.effects
            },
            if e.parameters.is_empty() {
                String::new()
            } else {
                format!(" | {}", e.parameters)
            },
            if e.label.is_empty() {
                String::new()
            } else {
                format!(" — {}", e.label)
            },
        );
    }
    s
}

/// Plots χ² per point against revision, one line per measurements file.
pub fn plot(entries: &[Entry], path: &Path) -> Result<(), String> {
    let mut files: Vec<&str> = Vec::new();
    for e in entries {
        if !files.contains(&e.measurements.as_str()) {
            files.push(&e.measurements);
        }
    }
    let series: Vec<Series> = files
        .iter()
        .map(|f| Series {
            label: f.to_string(),
            points: entries
                .iter()
                .filter(|e| e.measurements == *f)
                .map(|e| Marked {
                    x: e.revision as f64,
                    y: e.chi2_per_point,
                    x_err: 0.0,
                    y_err: 0.0,
                })
                .collect(),
            joined: true,
        })
        .collect();
    points_plot(
        path,
        "χ² per point against revision",
        "revision",
        "χ² per point",
        &series,
        &Guides {
            levels: vec![1.0],
            ..Guides::default()
        },
    )
}
