//! The results table of a batch: `results.csv`, one row per requested run whose run file is
//! present, regenerated from the run files (so it is whole after every finished run and
//! after an interruption), with the batch's factors first, then its responses, then every
//! other numeric observable.

use super::runner::{BatchDir, RunRecord};
use std::collections::BTreeSet;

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
        let records: Vec<(&ResultRow, RunRecord)> = self
            .rows
            .iter()
            .filter_map(|r| dir.read_record(&r.hash).map(|rec| (r, rec)))
            .collect();
        let mut others: BTreeSet<String> = BTreeSet::new();
        for (_, rec) in &records {
            others.extend(rec.numeric_names());
        }
        let mut columns = self.responses.clone();
        columns.extend(others.into_iter().filter(|n| !self.responses.contains(n)));
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header: Vec<String> = vec!["run".into(), "replicate".into(), "hash".into()];
        // Sweeps over actual values (a drop series) have no coded levels.
        let coded = self.rows.iter().any(|r| !r.coded.is_empty());
        if coded {
            header.extend(self.factors.iter().map(|f| format!("{f}_coded")));
        }
        header.extend(self.factors.iter().cloned());
        header.extend(columns.iter().cloned());
        let csv_err = |e: csv::Error| format!("results.csv: {e}");
        w.write_record(&header).map_err(csv_err)?;
        for (row, rec) in &records {
            let mut line = vec![
                row.label.clone(),
                row.replicate.to_string(),
                row.hash.clone(),
            ];
            if coded {
                line.extend(row.coded.iter().map(|v| format!("{v}")));
            }
            line.extend(row.actual.iter().map(|v| format!("{v}")));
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
}
