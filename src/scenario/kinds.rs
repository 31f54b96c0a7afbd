//! Experiment kinds as a scenario file sees them. A kind registers a [`KindSchema`]: its
//! name, one line on what it does, the top-level tables it reads beside the common keys
//! ([`super::spec::COMMON_KEYS`]), and the parser that turns those tables into its
//! [`KindSettings`]. Loading a scenario looks the kind up by name, refuses a top-level key
//! that is neither common nor one of the kind's tables, and hands the kind its tables; the
//! kind's own checks name the file and key as the common checks do.
//!
//! The settings run their experiment ([`KindSettings::run`]), so a kind is one file that
//! defines its settings and submits its [`KindSchema`] with `inventory::submit!` (the
//! experiments in `crate::experiments` are the examples); this module knows no kind by
//! name.

use super::Scenario;
use crate::run::{RunControl, RunError, RunOptions, Summary};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::any::Any;
use std::fmt::Debug;
use std::path::Path;
use std::sync::Arc;

/// A kind's own tables, parsed and checked.
pub trait KindSettings: Any + Debug + Send + Sync {
    /// The tables as resolved (defaults filled in), keyed by table name: what a checkpoint
    /// records so that a resume is refused when they changed.
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value>;
    /// What `dibble check` says of the kind's settings, beyond the common checks.
    fn describe(&self) -> Option<String> {
        None
    }
    /// Runs `scenario` (whose settings these are) into `out`.
    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError>;
    /// The particles and steps of a run, as far as they can be told before it runs (a
    /// batch backend sets a task's time limit by them); `None` when they cannot be.
    fn size(&self, _scenario: &Scenario) -> Option<RunSize> {
        None
    }
    /// What a run reads beyond the scenario and its model (other scenario files), as lines
    /// of text appended to the resolved scenario, so that its hash changes when they do and
    /// a cached result is not taken for a run of changed inputs; `None` when nothing else is read.
    fn inputs(&self, _scenario: &Scenario) -> Result<Option<String>, String> {
        Ok(None)
    }
    /// The settings, for the kind's experiment to take back its own type.
    fn as_any(&self) -> &dyn Any;
}

/// How big a run is: [`KindSettings::size`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSize {
    /// Particles simulated (the most at any time).
    pub particles: usize,
    /// Time steps, at most.
    pub steps: f64,
}

/// Settings read with serde: one field per table, each table rejecting unknown keys.
pub trait KindTables: DeserializeOwned + Serialize + Debug + Send + Sync + 'static {
    /// Checks ranges and combinations; `at` names the scenario file.
    fn validate(&self, at: &str) -> Result<(), String>;
    /// See [`KindSettings::describe`].
    fn describe(&self) -> Option<String> {
        None
    }
    /// See [`KindSettings::run`].
    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError>;
    /// See [`KindSettings::size`].
    fn size(&self, _scenario: &Scenario) -> Option<RunSize> {
        None
    }
}

impl<T: KindTables> KindSettings for T {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        }
    }
    fn describe(&self) -> Option<String> {
        KindTables::describe(self)
    }
    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        KindTables::run(self, scenario, out, options, control)
    }
    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        KindTables::size(self, scenario)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Parses a kind's tables (the scenario's top-level keys that are not common).
pub type KindParser = fn(toml::Table, &str) -> Result<Arc<dyn KindSettings>, String>;

/// A registered experiment kind, as scenario files name it.
pub struct KindSchema {
    /// The name `kind = "..."` gives.
    pub name: &'static str,
    /// One line on what the experiment does.
    pub summary: &'static str,
    /// The top-level tables it reads.
    pub tables: &'static [&'static str],
    /// Parses and checks them.
    pub parse: KindParser,
}

inventory::collect!(KindSchema);

/// The registered kind called `name`.
pub fn kind_schema(name: &str) -> Option<&'static KindSchema> {
    inventory::iter::<KindSchema>().find(|k| k.name == name)
}

/// Every registered kind, sorted by name.
pub fn kinds() -> Vec<&'static KindSchema> {
    let mut all: Vec<_> = inventory::iter::<KindSchema>().collect();
    all.sort_by_key(|k| k.name);
    all
}

/// Names of the registered kinds, sorted.
pub fn kind_names() -> Vec<&'static str> {
    kinds().into_iter().map(|k| k.name).collect()
}

/// The parser of settings `T` read with serde ([`KindTables`]): the tables deserialised,
/// errors prefixed with the file, then `T`'s own checks.
pub fn parse_tables<T: KindTables>(
    tables: toml::Table,
    origin: &str,
) -> Result<Arc<dyn KindSettings>, String> {
    let settings: T = from_table(tables, origin, "")?;
    settings.validate(origin)?;
    Ok(Arc::new(settings))
}

/// Deserialises `table` (the table `[path]` of the scenario `origin`, or its top level when
/// `path` is empty) as `T`; the error names the file and the table.
pub fn from_table<T: DeserializeOwned>(
    table: toml::Table,
    origin: &str,
    path: &str,
) -> Result<T, String> {
    T::deserialize(toml::Value::Table(table)).map_err(|e| {
        let message = e.to_string().trim().replace('\n', " ");
        if path.is_empty() {
            format!("{origin}: {message}")
        } else {
            format!("{origin}: [{path}]: {message}")
        }
    })
}

/// Splits `table` into the keys in `keys` and the rest.
pub fn split_keys(table: toml::Table, keys: &[&str]) -> (toml::Table, toml::Table) {
    table
        .into_iter()
        .partition(|(k, _)| keys.contains(&k.as_str()))
}
