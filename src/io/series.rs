//! A CSV time series written row by row: the header first, then each row flushed as soon as
//! it is complete, so an interrupted run keeps every row it produced.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An open time-series file.
pub struct SeriesWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
}

impl SeriesWriter {
    /// Creates `path` with the given column names.
    pub fn create(path: &Path, columns: &[String]) -> Result<Self, String> {
        let f =
            File::create(path).map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
        let mut s = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            columns: columns.len(),
        };
        s.write_line(&columns.join(","))?;
        Ok(s)
    }

    fn write_line(&mut self, line: &str) -> Result<(), String> {
        writeln!(self.out, "{line}")
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("{}: cannot write: {e}", self.path.display()))
    }

    /// Appends one row (must have as many values as there are columns).
    pub fn row(&mut self, values: &[f64]) -> Result<(), String> {
        assert_eq!(values.len(), self.columns, "series row width");
        let line: Vec<String> = values.iter().map(|v| format!("{v:.9e}")).collect();
        self.write_line(&line.join(","))
    }
}
