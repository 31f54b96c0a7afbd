//! Factor-level files: one factor per line with its symbol, name, unit and the actual values
//! at coded −1, 0 and +1 (`factor,name,unit,low_-1,mid_0,high_+1`), as the study's
//! `paper-factor-levels.csv` gives them.

use super::design::Factor;
use crate::batch::data::{parse_table, DataError};
use std::path::Path;

/// A factor with the symbol used for it in tables (such as `A`).
#[derive(Debug, Clone, PartialEq)]
pub struct FactorLevels {
    /// Short symbol (`A`, `B`, …).
    pub symbol: String,
    /// The factor, named by its long name, with its three levels.
    pub factor: Factor,
}

impl FactorLevels {
    /// True when a data column called `column` refers to this factor: its symbol, its
    /// long name, or either followed by `_coded`.
    pub fn matches_column(&self, column: &str) -> bool {
        let base = column.strip_suffix("_coded").unwrap_or(column);
        base == self.symbol || base == self.factor.name
    }
}

/// Reads a factor-level file with columns `factor,name,unit,low_-1,mid_0,high_+1`.
pub fn read_factor_levels(path: &Path) -> Result<Vec<FactorLevels>, DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| DataError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse_factor_levels(&file, &bytes)
}

/// Parses a factor-level table (see [`read_factor_levels`]).
pub fn parse_factor_levels(file: &str, bytes: &[u8]) -> Result<Vec<FactorLevels>, DataError> {
    let table = parse_table(file, bytes)?;
    let column = |name: &str| {
        table
            .header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| DataError::MissingColumn {
                file: file.to_string(),
                line: table.header_line,
                column: name.to_string(),
                available: table.header.clone(),
            })
    };
    let symbol_column = column("factor")?;
    let name_column = column("name")?;
    let unit_column = column("unit")?;
    let low_column = column("low_-1")?;
    let mid_column = column("mid_0")?;
    let high_column = column("high_+1")?;
    let mut levels = Vec::new();
    for row in &table.rows {
        let low = table.number(row, low_column)?;
        let mid = table.number(row, mid_column)?;
        let high = table.number(row, high_column)?;
        let symbol = table.cell(row, symbol_column)?.to_string();
        let name = table.cell(row, name_column)?;
        let unit = row.fields.get(unit_column).cloned().unwrap_or_default();
        let factor = Factor::new(if name.is_empty() { &symbol } else { name }, low, high)
            .with_mid(mid)
            .with_unit(unit);
        let factor = if factor.is_evenly_spaced() {
            Factor {
                mid: None,
                ..factor
            }
        } else {
            factor
        };
        factor.validate().map_err(|e| DataError::Malformed {
            file: file.to_string(),
            line: Some(row.line),
            message: e.to_string(),
        })?;
        levels.push(FactorLevels { symbol, factor });
    }
    Ok(levels)
}
