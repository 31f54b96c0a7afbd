//! Reading a sub-model's parameters from a model-file table, with errors that name where the
//! value came from and rejection of keys that no sub-model read.

use std::collections::BTreeSet;

/// A TOML table handed to the sub-models' builders. Every read marks its key as used;
/// [`ParamReader::finish`] fails on keys nobody asked for, so a misspelt parameter is an
/// error instead of a silently ignored line.
pub struct ParamReader {
    table: toml::Table,
    used: BTreeSet<String>,
    location: String,
}

impl ParamReader {
    /// Wraps `table`; `location` (e.g. `models/soil.toml, [[interaction]] soil–soil`) prefixes
    /// every error.
    pub fn new(table: toml::Table, location: impl Into<String>) -> Self {
        Self {
            table,
            used: BTreeSet::new(),
            location: location.into(),
        }
    }

    /// Where the table came from.
    pub fn location(&self) -> &str {
        &self.location
    }

    /// An error message about `key`.
    pub fn error(&self, key: &str, message: impl std::fmt::Display) -> String {
        format!("{}: key '{}': {}", self.location, key, message)
    }

    fn number(&mut self, key: &str) -> Result<Option<f64>, String> {
        self.used.insert(key.to_string());
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::Float(x)) => Ok(Some(*x)),
            Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(other) => Err(self.error(
                key,
                format!("expected a number, found {}", other.type_str()),
            )),
        }
    }

    /// A required number within `[min, max]` (`open_min` excludes `min`).
    pub fn number_in(
        &mut self,
        key: &str,
        min: f64,
        open_min: bool,
        max: f64,
    ) -> Result<f64, String> {
        match self.number(key)? {
            None => Err(self.error(key, "missing; expected a number")),
            Some(x) => self.check_range(key, x, min, open_min, max),
        }
    }

    /// An optional number within `[min, max]`, `default` when absent.
    pub fn number_in_or(
        &mut self,
        key: &str,
        default: f64,
        min: f64,
        open_min: bool,
        max: f64,
    ) -> Result<f64, String> {
        match self.number(key)? {
            None => Ok(default),
            Some(x) => self.check_range(key, x, min, open_min, max),
        }
    }

    fn check_range(
        &self,
        key: &str,
        x: f64,
        min: f64,
        open_min: bool,
        max: f64,
    ) -> Result<f64, String> {
        let below = if open_min { x <= min } else { x < min };
        if !x.is_finite() || below || x > max {
            let lo = if open_min { "(" } else { "[" };
            let hi = if max.is_infinite() {
                "∞)".to_string()
            } else {
                format!("{max}]")
            };
            return Err(self.error(
                key,
                format!("found {x}, expected a value in {lo}{min}, {hi}"),
            ));
        }
        Ok(x)
    }

    /// An optional boolean.
    pub fn bool_or(&mut self, key: &str, default: bool) -> Result<bool, String> {
        self.used.insert(key.to_string());
        match self.table.get(key) {
            None => Ok(default),
            Some(toml::Value::Boolean(b)) => Ok(*b),
            Some(other) => Err(self.error(
                key,
                format!("expected true or false, found {}", other.type_str()),
            )),
        }
    }

    /// An optional string that must be one of `choices`.
    pub fn choice_or(
        &mut self,
        key: &str,
        default: &'static str,
        choices: &[&'static str],
    ) -> Result<&'static str, String> {
        self.used.insert(key.to_string());
        match self.table.get(key) {
            None => Ok(default),
            Some(toml::Value::String(s)) => {
                choices.iter().copied().find(|c| c == s).ok_or_else(|| {
                    self.error(key, format!("found \"{s}\", expected one of {choices:?}"))
                })
            }
            Some(other) => Err(self.error(
                key,
                format!("expected one of {choices:?}, found {}", other.type_str()),
            )),
        }
    }

    /// An optional string.
    pub fn string(&mut self, key: &str) -> Result<Option<String>, String> {
        self.used.insert(key.to_string());
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => Err(self.error(
                key,
                format!("expected a string, found {}", other.type_str()),
            )),
        }
    }

    /// Marks `key` as read by the caller (for keys handled outside the law).
    pub fn mark_used(&mut self, key: &str) {
        self.used.insert(key.to_string());
    }

    /// Fails if the table holds a key that nobody read.
    pub fn finish(self) -> Result<(), String> {
        let unknown: Vec<&String> = self
            .table
            .keys()
            .filter(|k| !self.used.contains(k.as_str()))
            .collect();
        if let Some(k) = unknown.first() {
            let known: Vec<&String> = self.used.iter().collect();
            return Err(format!(
                "{}: unknown key '{}'; the sub-models chosen here read {:?}",
                self.location, k, known
            ));
        }
        Ok(())
    }
}
