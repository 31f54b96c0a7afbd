//! The results table of a batch: `results.csv`, one row per requested run whose run file is
//! present, regenerated from the run files (so it is whole after every finished run and
//! after an interruption), with the batch's own columns first (its factors), then its
//! responses, then every other numeric observable.
//!
//! [`write_run_rows`] writes any such table; [`ResultsTable`] is the layout of calibrations
//! and sweeps (coded and actual factor levels), and a batch with other columns (a study's
//! factor values, which may be text) implements [`ResultsWriter`] on top of
//! [`write_run_rows`] too.

use super::runner::{BatchDir, RunRecord};
use std::collections::BTreeSet;

/// What the batch runner regenerates `results.csv` from after every finished run.
pub trait ResultsWriter: Sync {
    /// Writes `results.csv` into the batch directory; returns the number of rows written.
    fn write_results(&self, dir: &BatchDir) -> Result<usize, String>;
}

/// The leading cells of one row of results.csv and the run they describe.
#[derive(Debug, Clone)]
pub struct RunRow {
    /// Hash of the run: the row is written once its run file is present.
    pub hash: String,
    /// The cells under the table's leading columns.
    pub cells: Vec<String>,
}

/// Writes `results.csv` (atomically) from the `rows` whose run files are present: the
/// `leading` columns with each row's cells, then `responses`, then every other numeric
/// observable of those runs (sorted by name). Returns the number of rows written.
pub fn write_run_rows(
    dir: &BatchDir,
    leading: &[String],
    rows: &[RunRow],
    responses: &[String],
) -> Result<usize, String> {
    let records: Vec<(&RunRow, RunRecord)> = rows
        .iter()
        .filter_map(|r| dir.read_record(&r.hash).map(|rec| (r, rec)))
        .collect();
    let mut others: BTreeSet<String> = BTreeSet::new();
    for (_, rec) in &records {
        others.extend(rec.numeric_names());
    }
    let mut columns = responses.to_vec();
    columns.extend(others.into_iter().filter(|n| !responses.contains(n)));
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = leading.to_vec();
    header.extend(columns.iter().cloned());
    let csv_err = |e: csv::Error| format!("results.csv: {e}");
    w.write_record(&header).map_err(csv_err)?;
    for (row, rec) in &records {
        let mut line = row.cells.clone();
        line.extend(
            columns
                .iter()
                .map(|c| rec.number(c).map_or(String::new(), |v| format!("{v}"))),
        );
        w.write_record(&line).map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| format!("results.csv: {e}"))?;
    crate::io::write_atomic(&dir.root.join("results.csv"), &bytes)?;
    Ok(records.len())
}

/// A row of results.csv.
#[derive(Debug, Clone)]
pub struct ResultRow {
    /// Run label.
    pub label: String,
    /// Replicate index.
    pub replicate: usize,
    /// Coded factor values (empty for a sweep over actual values).
    pub coded: Vec<f64>,
    /// Actual factor values.
    pub actual: Vec<f64>,
    /// Hash of the run.
    pub hash: String,
}

/// What results.csv holds: the study's rows and column names.
#[derive(Debug, Clone)]
pub struct ResultsTable {
    /// Factor names.
    pub factors: Vec<String>,
    /// Responses to put first.
    pub responses: Vec<String>,
    /// Rows in study order.
    pub rows: Vec<ResultRow>,
}

impl ResultsTable {
    /// Writes `results.csv` (atomically) from the rows whose run files are present: `run`,
    /// `replicate`, `hash`, `<factor>_coded`…, `<factor>`…, the responses, then every other
    /// numeric observable. Returns the number of rows written.
    pub fn write(&self, dir: &BatchDir) -> Result<usize, String> {
        let mut leading: Vec<String> = vec!["run".into(), "replicate".into(), "hash".into()];
        // Sweeps over actual values (a drop series) have no coded levels.
        let coded = self.rows.iter().any(|r| !r.coded.is_empty());
        if coded {
            leading.extend(self.factors.iter().map(|f| format!("{f}_coded")));
        }
        leading.extend(self.factors.iter().cloned());
        let rows: Vec<RunRow> = self
            .rows
            .iter()
            .map(|row| {
                let mut cells = vec![
                    row.label.clone(),
                    row.replicate.to_string(),
                    row.hash.clone(),
                ];
                if coded {
                    cells.extend(row.coded.iter().map(|v| format!("{v}")));
                }
                cells.extend(row.actual.iter().map(|v| format!("{v}")));
                RunRow {
                    hash: row.hash.clone(),
                    cells,
                }
            })
            .collect();
        write_run_rows(dir, &leading, &rows, &self.responses)
    }
}

impl ResultsWriter for ResultsTable {
    fn write_results(&self, dir: &BatchDir) -> Result<usize, String> {
        self.write(dir)
    }
}
