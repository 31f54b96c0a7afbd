//! A CSV time series written row by row: the header first, then each row flushed as soon as
//! it is complete, so an interrupted run keeps every row it produced. A resumed run reopens
//! the file cut back to its length at the checkpoint and appends from there, so the file ends
//! as an uninterrupted run would have written it.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// An open time-series file.
pub struct SeriesWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
    bytes: u64,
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
            bytes: 0,
        };
        s.write_line(&columns.join(","))?;
        Ok(s)
    }

    /// Reopens a series written with these `columns`, cut back to its first `bytes` bytes
    /// (its length at a checkpoint), to append to it. Fails when the file is shorter than
    /// that or its header differs.
    pub fn reopen(path: &Path, columns: &[String], bytes: u64) -> Result<Self, String> {
        let fail = |what: String| format!("{}: cannot resume the series: {what}", path.display());
        let f = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| fail(e.to_string()))?;
        let length = f.metadata().map_err(|e| fail(e.to_string()))?.len();
        if length < bytes {
            return Err(fail(format!(
                "it holds {length} bytes, fewer than the {bytes} it had at the checkpoint"
            )));
        }
        let mut header = String::new();
        BufReader::new(&f)
            .read_line(&mut header)
            .map_err(|e| fail(e.to_string()))?;
        let expected = columns.join(",");
        if header.trim_end_matches('\n') != expected {
            return Err(fail(format!(
                "its header is \"{}\", expected \"{expected}\"",
                header.trim_end()
            )));
        }
        f.set_len(bytes).map_err(|e| fail(e.to_string()))?;
        let mut f = f;
        f.seek(SeekFrom::End(0)).map_err(|e| fail(e.to_string()))?;
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            columns: columns.len(),
            bytes,
        })
    }

    fn write_line(&mut self, line: &str) -> Result<(), String> {
        writeln!(self.out, "{line}")
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("{}: cannot write: {e}", self.path.display()))?;
        self.bytes += line.len() as u64 + 1;
        Ok(())
    }

    /// Appends one row (must have as many values as there are columns).
    pub fn row(&mut self, values: &[f64]) -> Result<(), String> {
        assert_eq!(values.len(), self.columns, "series row width");
        let line: Vec<String> = values.iter().map(|v| format!("{v:.9e}")).collect();
        self.write_line(&line.join(","))
    }

    /// Appends one row of fields already written as text (as many as there are columns).
    pub fn line(&mut self, fields: &[String]) -> Result<(), String> {
        assert_eq!(fields.len(), self.columns, "series row width");
        self.write_line(&fields.join(","))
    }

    /// Bytes written so far (every row is flushed): the file's length.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}
