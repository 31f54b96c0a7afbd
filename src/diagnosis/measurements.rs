//! Measured data in one CSV format, for `dibble compare`, `diagnose` and `synth`.
//!
//! One row per measured value. Fixed columns:
//! - `experiment` — the experiment it was measured in, as the model under test names its
//!   experiments (`drop`, `bounce`, `incline`, `transplant`);
//! - `observable` — what was measured, as that experiment names it (`impact_force`);
//! - `value` — the measured mean; may be empty when `uncertainty` is a range;
//! - `uncertainty` — the SD over the repeats (a number), or the range `lo-hi` the repeats
//!   spanned; empty when the source reports none;
//! - `repeats` — how many repeats the value is the mean of (empty: not reported);
//! - `unit`, `source` — free text.
//!
//! Every other column is a condition (`height_mm`, `speed_kmh`, `depth_mm`,
//! `planter_enters_hole`); an empty cell means the condition does not apply to that row.
//!
//! The standard uncertainty of a measured mean is SD/√repeats (SD alone when the repeats are
//! not reported); a range is read as a uniform spread around the unknown mean, (hi − lo)/√12,
//! its midpoint the value when none is given. Errors name the file, the row (as a line
//! number) and the column.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The fixed columns, in the order they are written.
pub const FIXED_COLUMNS: [&str; 7] = [
    "experiment",
    "observable",
    "value",
    "uncertainty",
    "repeats",
    "unit",
    "source",
];

/// The uncertainty of one measured value as the source gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Uncertainty {
    /// Not reported.
    Unreported,
    /// SD over the repeats.
    Sd(f64),
    /// The range the repeats spanned.
    Range(f64, f64),
}

/// One measured value.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// Line of the file (the header is line 1).
    pub line: usize,
    /// Experiment name.
    pub experiment: String,
    /// Conditions that apply (condition column → cell text).
    pub conditions: BTreeMap<String, String>,
    /// Observable name.
    pub observable: String,
    /// The measured mean (a range's midpoint when no value is given).
    pub value: f64,
    /// As the source gives it.
    pub uncertainty: Uncertainty,
    /// Repeats behind the mean.
    pub repeats: Option<u32>,
    /// Unit.
    pub unit: String,
    /// Where it comes from.
    pub source: String,
}

/// Names rows of a measurement file: `EXPERIMENT`, `EXPERIMENT:OBSERVABLE`, either followed
/// by `@COLUMN=VALUE` (conditions, `,`-separated, all of which must hold; numbers compare
/// as numbers, so `drop_height_mm=50` matches a cell `50.0`).
#[derive(Debug, Clone, PartialEq)]
pub struct RowSelector {
    /// The experiment.
    pub experiment: String,
    /// The observable, if named.
    pub observable: Option<String>,
    /// Conditions that must hold (column, value).
    pub conditions: Vec<(String, String)>,
}

impl RowSelector {
    /// Reads a selector.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (names, conditions) = match text.split_once('@') {
            Some((n, c)) => (n, Some(c)),
            None => (text, None),
        };
        let (experiment, observable) = match names.split_once(':') {
            Some((e, o)) => (e.trim(), Some(o.trim().to_string())),
            None => (names.trim(), None),
        };
        if experiment.is_empty() || observable.as_deref() == Some("") {
            return Err("expected EXPERIMENT[:OBSERVABLE][@COLUMN=VALUE,...]".into());
        }
        let conditions = match conditions {
            None => Vec::new(),
            Some(c) => c
                .split(',')
                .map(|pair| match pair.split_once('=') {
                    Some((k, v)) if !k.trim().is_empty() && !v.trim().is_empty() => {
                        Ok((k.trim().to_string(), v.trim().to_string()))
                    }
                    _ => Err(format!("condition \"{pair}\": expected COLUMN=VALUE")),
                })
                .collect::<Result<_, _>>()?,
        };
        Ok(Self {
            experiment: experiment.to_string(),
            observable,
            conditions,
        })
    }

    /// Whether the row is one of those named.
    pub fn matches(&self, row: &Measurement) -> bool {
        row.experiment == self.experiment
            && self
                .observable
                .as_ref()
                .is_none_or(|o| &row.observable == o)
            && self.conditions.iter().all(|(column, value)| {
                row.conditions
                    .get(column)
                    .is_some_and(|cell| same_cell(cell, value))
            })
    }
}

fn same_cell(cell: &str, value: &str) -> bool {
    match (cell.trim().parse::<f64>(), value.parse::<f64>()) {
        (Ok(a), Ok(b)) => a == b,
        _ => cell.trim() == value,
    }
}

impl Measurement {
    /// The standard uncertainty of the measured mean, if the source gives one (see the
    /// module docs).
    pub fn standard_uncertainty(&self) -> Option<f64> {
        match self.uncertainty {
            Uncertainty::Unreported => None,
            Uncertainty::Sd(sd) => Some(sd / (self.repeats.unwrap_or(1).max(1) as f64).sqrt()),
            Uncertainty::Range(lo, hi) => Some((hi - lo) / 12f64.sqrt()),
        }
    }

    /// The conditions as `key=value; …` text (empty when none apply).
    pub fn condition_text(&self) -> String {
        condition_text(&self.conditions)
    }
}

/// `key=value; …` of a set of conditions.
pub fn condition_text(conditions: &BTreeMap<String, String>) -> String {
    conditions
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join("; ")
}

/// A measurements file.
#[derive(Clone, Debug)]
pub struct Measurements {
    /// The file, for messages.
    pub file: String,
    /// The condition columns, in file order.
    pub condition_columns: Vec<String>,
    /// The rows.
    pub rows: Vec<Measurement>,
}

impl Measurements {
    /// Reads and checks a measurements file.
    pub fn read(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path)
            .map_err(|e| format!("{}: cannot read measurements: {e}", path.display()))?;
        Self::parse(&path.display().to_string(), &bytes)
    }

    /// Parses measurements; `file` names them in messages.
    pub fn parse(file: &str, bytes: &[u8]) -> Result<Self, String> {
        Self::parse_with(file, bytes, true)
    }

    /// Reads a file of conditions to measure (the format with `value` and `uncertainty`
    /// optional, as `dibble synth` takes it).
    pub fn read_conditions(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path)
            .map_err(|e| format!("{}: cannot read conditions: {e}", path.display()))?;
        Self::parse_with(&path.display().to_string(), &bytes, false)
    }

    /// Parses the format; without `values_required` an empty value reads as NaN.
    pub fn parse_with(file: &str, bytes: &[u8], values_required: bool) -> Result<Self, String> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(bytes);
        let headers = reader
            .headers()
            .map_err(|e| format!("{file}: {e}"))?
            .clone();
        let position = |name: &str| headers.iter().position(|h| h == name);
        let required: &[&str] = if values_required {
            &["experiment", "observable", "value"]
        } else {
            &["experiment", "observable"]
        };
        for &required in required {
            if position(required).is_none() {
                return Err(format!(
                    "{file}: no column '{required}' (the columns are {:?}; the format needs experiment, observable, value and optionally uncertainty, repeats, unit, source and condition columns)",
                    headers.iter().collect::<Vec<_>>()
                ));
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        for h in headers.iter() {
            if h.is_empty() || !seen.insert(h) {
                return Err(format!(
                    "{file}: column '{h}': {} column name",
                    if h.is_empty() {
                        "an empty"
                    } else {
                        "a repeated"
                    }
                ));
            }
        }
        let condition_columns: Vec<String> = headers
            .iter()
            .filter(|h| !FIXED_COLUMNS.contains(h))
            .map(str::to_string)
            .collect();
        let mut rows: Vec<Measurement> = Vec::new();
        let mut keys: BTreeMap<(String, String, String), usize> = BTreeMap::new();
        for record in reader.records() {
            let record = record.map_err(|e| format!("{file}: {e}"))?;
            let line = record.position().map_or(0, |p| p.line() as usize);
            let cell = |name: &str| {
                position(name)
                    .and_then(|c| record.get(c))
                    .unwrap_or("")
                    .to_string()
            };
            let at = |column: &str| format!("{file}: line {line}: column '{column}'");
            let experiment = cell("experiment");
            if experiment.is_empty() {
                return Err(format!(
                    "{}: empty, expected an experiment name",
                    at("experiment")
                ));
            }
            let observable = cell("observable");
            if observable.is_empty() {
                return Err(format!(
                    "{}: empty, expected an observable name",
                    at("observable")
                ));
            }
            let number = |column: &str, text: &str| {
                text.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| format!("{}: found \"{text}\", expected a number", at(column)))
            };
            let uncertainty_text = cell("uncertainty");
            let uncertainty = if uncertainty_text.is_empty() {
                Uncertainty::Unreported
            } else if let Some((lo, hi)) = split_range(&uncertainty_text) {
                let (lo, hi) = (number("uncertainty", lo)?, number("uncertainty", hi)?);
                if lo > hi {
                    return Err(format!(
                        "{}: found the range {lo}-{hi}, expected lo ≤ hi",
                        at("uncertainty")
                    ));
                }
                Uncertainty::Range(lo, hi)
            } else {
                let sd = number("uncertainty", &uncertainty_text)?;
                if sd < 0.0 {
                    return Err(format!(
                        "{}: found {sd}, expected an SD ≥ 0 or a range lo-hi",
                        at("uncertainty")
                    ));
                }
                Uncertainty::Sd(sd)
            };
            let value_text = cell("value");
            let value = match (&uncertainty, value_text.is_empty()) {
                (Uncertainty::Range(lo, hi), true) => 0.5 * (lo + hi),
                (_, true) if !values_required => f64::NAN,
                (_, true) => {
                    return Err(format!(
                        "{}: empty, expected a number (it may be empty only when 'uncertainty' is a range lo-hi)",
                        at("value")
                    ))
                }
                (_, false) => number("value", &value_text)?,
            };
            let repeats_text = cell("repeats");
            let repeats = if repeats_text.is_empty() {
                None
            } else {
                Some(
                    repeats_text
                        .parse::<u32>()
                        .ok()
                        .filter(|&n| n >= 1)
                        .ok_or_else(|| {
                            format!(
                                "{}: found \"{repeats_text}\", expected a whole number ≥ 1",
                                at("repeats")
                            )
                        })?,
                )
            };
            let conditions: BTreeMap<String, String> = condition_columns
                .iter()
                .map(|c| (c.clone(), cell(c)))
                .filter(|(_, v)| !v.is_empty())
                .collect();
            let key = (
                experiment.clone(),
                condition_text(&conditions),
                observable.clone(),
            );
            if let Some(first) = keys.insert(key, line) {
                return Err(format!(
                    "{file}: line {line}: experiment '{experiment}', observable '{observable}' at the condition [{}] is already measured on line {first}: a duplicate condition",
                    condition_text(&conditions)
                ));
            }
            rows.push(Measurement {
                line,
                experiment,
                conditions,
                observable,
                value,
                uncertainty,
                repeats,
                unit: cell("unit"),
                source: cell("source"),
            });
        }
        if rows.is_empty() {
            return Err(format!("{file}: no rows below the header"));
        }
        Ok(Self {
            file: file.to_string(),
            condition_columns,
            rows,
        })
    }

    /// These measurements without the rows `skip` names (see [`RowSelector`]), each of
    /// which must name some; returns them and a line saying what was left out (empty when
    /// nothing was).
    pub fn without(self, skip: &[String]) -> Result<(Self, String), String> {
        let (kept, _, note) = self.split(skip, "--skip")?;
        Ok((
            kept,
            note.map_or(String::new(), |n| format!("left out: {n}\n")),
        ))
    }

    /// Splits these measurements into the rows no selector names and the rows some does;
    /// each selector must name some rows and the first part must keep some. `flag` names
    /// the option the selectors came from, for errors; the note lists what was split off.
    pub fn split(
        mut self,
        selectors: &[String],
        flag: &str,
    ) -> Result<(Self, Self, Option<String>), String> {
        let mut taken = Vec::new();
        let mut notes = Vec::new();
        for item in selectors {
            let selector = RowSelector::parse(item).map_err(|e| format!("{flag} {item}: {e}"))?;
            let (hit, rest): (Vec<Measurement>, Vec<Measurement>) =
                self.rows.into_iter().partition(|r| selector.matches(r));
            self.rows = rest;
            if hit.is_empty() {
                return Err(format!("{flag} {item}: {} has no rows of it", self.file));
            }
            notes.push(format!("{item} ({} rows)", hit.len()));
            taken.extend(hit);
        }
        if self.rows.is_empty() {
            return Err(format!("{}: {flag} leaves no rows", self.file));
        }
        taken.sort_by_key(|r| r.line);
        let split_off = Self {
            file: self.file.clone(),
            condition_columns: self.condition_columns.clone(),
            rows: taken,
        };
        let note = (!notes.is_empty()).then(|| notes.join(", "));
        Ok((self, split_off, note))
    }

    /// Writes `rows` in the format, with these condition columns, as CSV text.
    pub fn to_csv(condition_columns: &[String], rows: &[Measurement]) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header: Vec<&str> = FIXED_COLUMNS[..2].to_vec();
        header.extend(condition_columns.iter().map(String::as_str));
        header.extend(&FIXED_COLUMNS[2..]);
        w.write_record(&header).expect("in memory");
        for r in rows {
            let mut cells = vec![r.experiment.clone(), r.observable.clone()];
            for c in condition_columns {
                cells.push(r.conditions.get(c).cloned().unwrap_or_default());
            }
            cells.push(format!("{}", r.value));
            cells.push(match r.uncertainty {
                Uncertainty::Unreported => String::new(),
                Uncertainty::Sd(sd) => format!("{sd}"),
                Uncertainty::Range(lo, hi) => format!("{lo}-{hi}"),
            });
            cells.push(r.repeats.map(|n| n.to_string()).unwrap_or_default());
            cells.push(r.unit.clone());
            cells.push(r.source.clone());
            w.write_record(&cells).expect("in memory");
        }
        String::from_utf8(w.into_inner().expect("in memory")).expect("utf-8 in, utf-8 out")
    }

    /// Checks every row against what the model under test knows: `experiment` says whether
    /// an experiment exists (and lists them), `observable` whether it measures an observable.
    pub fn check_names(
        &self,
        experiments: &[String],
        observables: &dyn Fn(&str) -> Vec<String>,
        model_file: &str,
    ) -> Result<(), String> {
        for r in &self.rows {
            if !experiments.contains(&r.experiment) {
                return Err(format!(
                    "{}: line {}: column 'experiment': found \"{}\", which {model_file} does not define; it defines {experiments:?}",
                    self.file, r.line, r.experiment
                ));
            }
            let known = observables(&r.experiment);
            if !known.contains(&r.observable) {
                let mut text = String::new();
                let _ = write!(
                    text,
                    "{}: line {}: column 'observable': found \"{}\", which the experiment '{}' of {model_file} does not read; it reads {known:?}",
                    self.file, r.line, r.observable, r.experiment
                );
                return Err(text);
            }
        }
        Ok(())
    }
}

/// `lo-hi` (either may carry a sign or an exponent) split at the dash between them.
fn split_range(text: &str) -> Option<(&str, &str)> {
    let bytes = text.as_bytes();
    (1..bytes.len()).find_map(|i| {
        let before = bytes[i - 1];
        let is_exponent_sign = before == b'e' || before == b'E';
        (bytes[i] == b'-' && !is_exponent_sign).then(|| (text[..i].trim(), text[i + 1..].trim()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "experiment,observable,height_mm,value,uncertainty,repeats,unit,source
drop,impact_force,350,7.87,0.4,5,N,Table 4
bounce,restitution,350,,0.24-0.36,,,video
incline,static_friction,,0.7,,,,
";

    #[test]
    fn reads_values_ranges_and_conditions() {
        let m = Measurements::parse("m.csv", GOOD.as_bytes()).unwrap();
        assert_eq!(m.condition_columns, vec!["height_mm"]);
        assert_eq!(m.rows.len(), 3);
        let drop = &m.rows[0];
        assert_eq!(drop.conditions["height_mm"], "350");
        assert!((drop.standard_uncertainty().unwrap() - 0.4 / 5f64.sqrt()).abs() < 1e-12);
        let bounce = &m.rows[1];
        assert!((bounce.value - 0.30).abs() < 1e-12);
        assert!((bounce.standard_uncertainty().unwrap() - 0.12 / 12f64.sqrt()).abs() < 1e-12);
        assert!(m.rows[2].conditions.is_empty());
        assert_eq!(m.rows[2].standard_uncertainty(), None);
        let again = Measurements::to_csv(&m.condition_columns, &m.rows);
        let m2 = Measurements::parse("again.csv", again.as_bytes()).unwrap();
        assert_eq!(m2.rows.len(), 3);
        assert_eq!(m2.rows[1].uncertainty, m.rows[1].uncertainty);
        assert_eq!(m2.rows[0].value, 7.87);
    }

    #[test]
    fn selectors_name_rows_by_experiment_observable_and_condition() {
        let m = Measurements::parse("m.csv", GOOD.as_bytes()).unwrap();
        let (rest, held, note) = m
            .clone()
            .split(&["drop:impact_force@height_mm=350.0".into()], "--hold-out")
            .unwrap();
        assert_eq!((rest.rows.len(), held.rows.len()), (2, 1));
        assert_eq!(held.rows[0].line, 2);
        assert_eq!(note.unwrap(), "drop:impact_force@height_mm=350.0 (1 rows)");
        let (rest, _) = m.clone().without(&["bounce".into()]).unwrap();
        assert!(rest.rows.iter().all(|r| r.experiment != "bounce"));
        for (selector, needle) in [
            (
                "drop@height_mm=50",
                "--skip drop@height_mm=50: m.csv has no rows of it",
            ),
            ("drop@height_mm", "expected COLUMN=VALUE"),
            (":x", "expected EXPERIMENT"),
        ] {
            let err = m.clone().without(&[selector.into()]).unwrap_err();
            assert!(err.contains(needle), "{selector}: {err}");
        }
        let all = ["drop".into(), "bounce".into(), "incline".into()];
        assert!(m
            .split(&all, "--hold-out")
            .unwrap_err()
            .contains("leaves no rows"));
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let cases = [
            ("experiment,value\ndrop,1\n", "no column 'observable'"),
            (
                "experiment,observable,value\ndrop,f,abc\n",
                "m.csv: line 2: column 'value': found \"abc\", expected a number",
            ),
            (
                "experiment,observable,value,uncertainty\ndrop,f,1,0.5-0.2\n",
                "line 2: column 'uncertainty': found the range 0.5-0.2, expected lo ≤ hi",
            ),
            (
                "experiment,observable,h,value\ndrop,f,1,2\ndrop,f,1,3\n",
                "line 3: experiment 'drop', observable 'f' at the condition [h=1] is already measured on line 2",
            ),
            (
                "experiment,observable,value,repeats\ndrop,f,1,0\n",
                "line 2: column 'repeats'",
            ),
            ("experiment,observable,value\n,f,1\n", "line 2: column 'experiment': empty"),
        ];
        for (text, expected) in cases {
            let e = Measurements::parse("m.csv", text.as_bytes()).unwrap_err();
            assert!(e.contains(expected), "{e}\nexpected: {expected}");
        }
        let m = Measurements::parse("m.csv", GOOD.as_bytes()).unwrap();
        let experiments = vec!["drop".to_string(), "bounce".to_string()];
        let e = m
            .check_names(
                &experiments,
                &|_| vec!["impact_force".into(), "restitution".into()],
                "model.toml",
            )
            .unwrap_err();
        assert!(
            e.contains("line 4: column 'experiment': found \"incline\""),
            "{e}"
        );
        let experiments = vec!["drop".into(), "bounce".into(), "incline".into()];
        let e = m
            .check_names(&experiments, &|_| vec!["impact_force".into()], "model.toml")
            .unwrap_err();
        assert!(
            e.contains("line 3: column 'observable': found \"restitution\""),
            "{e}"
        );
    }

    #[test]
    fn ranges_keep_signs_and_exponents() {
        assert_eq!(split_range("0.24-0.36"), Some(("0.24", "0.36")));
        assert_eq!(split_range("-1-2"), Some(("-1", "2")));
        assert_eq!(split_range("1e-3-2e-3"), Some(("1e-3", "2e-3")));
        assert_eq!(split_range("0.5"), None);
    }
}
