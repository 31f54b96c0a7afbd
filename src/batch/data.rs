//! Reading tables of runs and measurements: a CSV with named columns, from which factor and
//! response columns are picked by name ([`read_dataset`]), on a checked CSV table reader
//! ([`parse_table`]) that other readers build on (the factor-level files of
//! [`crate::calibrate::levels`]).
//!
//! Every error names the file and, where it applies, the line and column and what was
//! expected there. Arbitrary input never panics.

use std::fmt;
use std::path::Path;

/// What went wrong while reading a table.
#[derive(Debug, Clone, PartialEq)]
pub enum DataError {
    /// The file could not be read.
    Io {
        /// File name.
        file: String,
        /// System message.
        message: String,
    },
    /// The file has no header line or no data lines.
    Empty {
        /// File name.
        file: String,
        /// What is missing.
        detail: String,
    },
    /// A requested column is not in the header.
    MissingColumn {
        /// File name.
        file: String,
        /// 1-based line number of the header.
        line: u64,
        /// Requested column.
        column: String,
        /// Columns the header does have.
        available: Vec<String>,
    },
    /// A cell that should hold a number does not.
    NotANumber {
        /// File name.
        file: String,
        /// 1-based line number in the file.
        line: u64,
        /// Column name.
        column: String,
        /// The cell text.
        value: String,
    },
    /// A line that cannot be split into fields or has too few of them.
    Malformed {
        /// File name.
        file: String,
        /// 1-based line number, when known.
        line: Option<u64>,
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DataError::Io { file, message } => write!(f, "{file}: cannot read: {message}"),
            DataError::Empty { file, detail } => write!(f, "{file}: {detail}"),
            DataError::MissingColumn {
                file,
                line,
                column,
                available,
            } => write!(
                f,
                "{file}: line {line} (header): no column named `{column}` (the header has: {})",
                available.join(", ")
            ),
            DataError::NotANumber {
                file,
                line,
                column,
                value,
            } => write!(
                f,
                "{file}: line {line}, column `{column}`: expected a finite number, found `{value}`"
            ),
            DataError::Malformed {
                file,
                line: Some(line),
                message,
            } => write!(f, "{file}: line {line}: {message}"),
            DataError::Malformed {
                file,
                line: None,
                message,
            } => write!(f, "{file}: {message}"),
        }
    }
}

impl std::error::Error for DataError {}

/// Factor and response columns read from a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Factor column names, in the requested order.
    pub factor_names: Vec<String>,
    /// Response column names, in the requested order.
    pub response_names: Vec<String>,
    /// Factor values, one row per data line.
    pub factors: Vec<Vec<f64>>,
    /// Response values, one vector per response column.
    pub responses: Vec<Vec<f64>>,
    /// File line of each row.
    pub lines: Vec<u64>,
}

impl Dataset {
    /// Values of the response called `name`.
    pub fn response(&self, name: &str) -> Option<&[f64]> {
        let index = self.response_names.iter().position(|n| n == name)?;
        Some(&self.responses[index])
    }
}

/// Reads `factor_columns` and `response_columns` from the CSV file at `path`.
pub fn read_dataset(
    path: &Path,
    factor_columns: &[String],
    response_columns: &[String],
) -> Result<Dataset, DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| DataError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse_dataset(&file, &bytes, factor_columns, response_columns)
}

/// Parses CSV `bytes` (named `file` in messages) and picks the requested columns.
pub fn parse_dataset(
    file: &str,
    bytes: &[u8],
    factor_columns: &[String],
    response_columns: &[String],
) -> Result<Dataset, DataError> {
    let table = parse_table(file, bytes)?;
    let locate = |name: &String| -> Result<usize, DataError> {
        table
            .header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| DataError::MissingColumn {
                file: file.to_string(),
                line: table.header_line,
                column: name.clone(),
                available: table.header.clone(),
            })
    };
    let factor_index: Vec<usize> = factor_columns
        .iter()
        .map(locate)
        .collect::<Result<_, _>>()?;
    let response_index: Vec<usize> = response_columns
        .iter()
        .map(locate)
        .collect::<Result<_, _>>()?;

    let mut factors = Vec::with_capacity(table.rows.len());
    let mut responses = vec![Vec::with_capacity(table.rows.len()); response_index.len()];
    for row in &table.rows {
        factors.push(
            factor_index
                .iter()
                .map(|&c| table.number(row, c))
                .collect::<Result<Vec<f64>, _>>()?,
        );
        for (target, &c) in responses.iter_mut().zip(&response_index) {
            target.push(table.number(row, c)?);
        }
    }
    Ok(Dataset {
        factor_names: factor_columns.to_vec(),
        response_names: response_columns.to_vec(),
        factors,
        responses,
        lines: table.rows.iter().map(|r| r.line).collect(),
    })
}

/// One data line of a [`Table`].
pub struct Row {
    /// Its line in the file (1-based, blank lines counted).
    pub line: u64,
    /// Its fields, as written.
    pub fields: Vec<String>,
}

/// A CSV file read as text: its header and its data lines, with line numbers for messages.
pub struct Table<'a> {
    /// The file's name, for messages.
    pub file: &'a str,
    /// Column names.
    pub header: Vec<String>,
    /// The header's line.
    pub header_line: u64,
    /// The data lines.
    pub rows: Vec<Row>,
}

impl Table<'_> {
    /// The field of `row` in `column`, or an error naming the line.
    pub fn cell<'r>(&self, row: &'r Row, column: usize) -> Result<&'r str, DataError> {
        row.fields
            .get(column)
            .map(String::as_str)
            .ok_or_else(|| DataError::Malformed {
                file: self.file.to_string(),
                line: Some(row.line),
                message: format!(
                    "{} fields, but column `{}` is field {}",
                    row.fields.len(),
                    self.header[column],
                    column + 1
                ),
            })
    }

    /// The field of `row` in `column` as a finite number, or an error naming the line,
    /// column and value.
    pub fn number(&self, row: &Row, column: usize) -> Result<f64, DataError> {
        let text = self.cell(row, column)?;
        text.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| DataError::NotANumber {
                file: self.file.to_string(),
                line: row.line,
                column: self.header[column].clone(),
                value: text.to_string(),
            })
    }
}

/// Reads CSV `bytes` of the file `file` into a [`Table`]: a header, then data lines.
pub fn parse_table<'a>(file: &'a str, bytes: &[u8]) -> Result<Table<'a>, DataError> {
    let malformed = |line: Option<u64>, message: String| DataError::Malformed {
        file: file.to_string(),
        line,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut header: Option<(Vec<String>, u64)> = None;
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| line_of_offset(bytes, p.byte()));
            let message = match e.kind() {
                csv::ErrorKind::Utf8 { .. } => "text is not valid UTF-8".to_string(),
                _ => e.to_string(),
            };
            malformed(line, message)
        })?;
        let line = record
            .position()
            .map_or(0, |p| line_of_offset(bytes, p.byte()));
        let fields: Vec<String> = record.iter().map(str::to_string).collect();
        // Blank lines carry no data: skip them wherever they are.
        if fields.iter().all(String::is_empty) {
            continue;
        }
        if header.is_none() {
            header = Some((fields, line));
        } else {
            rows.push(Row { line, fields });
        }
    }
    let (header, header_line) = header.ok_or_else(|| DataError::Empty {
        file: file.to_string(),
        detail: "empty file: expected a header line with column names".to_string(),
    })?;
    if rows.is_empty() {
        return Err(DataError::Empty {
            file: file.to_string(),
            detail: "no data lines after the header".to_string(),
        });
    }
    Ok(Table {
        file,
        header,
        header_line,
        rows,
    })
}

/// 1-based line number of the record starting at byte `offset`. The CSV parser's own
/// line count ignores blank lines and its record offsets point before them, so both are
/// corrected here; `\r\n`, `\n` and a lone `\r` each end a line.
fn line_of_offset(bytes: &[u8], offset: u64) -> u64 {
    let mut end = usize::try_from(offset)
        .unwrap_or(usize::MAX)
        .min(bytes.len());
    while end < bytes.len() && matches!(bytes[end], b'\r' | b'\n') {
        end += 1;
    }
    let head = &bytes[..end];
    let breaks = head
        .iter()
        .enumerate()
        .filter(|&(i, &b)| b == b'\n' || (b == b'\r' && head.get(i + 1) != Some(&b'\n')))
        .count();
    breaks as u64 + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_numbers_count_blank_lines() {
        let bytes = b"A,y\n1,2\n\n0,oops\n";
        assert_eq!(line_of_offset(bytes, 8), 4);
        assert_eq!(line_of_offset(b"a\r\nb\rc", 5), 3);
    }
}
