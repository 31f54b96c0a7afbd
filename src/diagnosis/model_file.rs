//! The model under test: which scenario each measured experiment is simulated with, how the
//! measurements' condition columns and observable names map onto it, the model's own
//! parameters (what a re-calibration may move) and the physical effects switched on.
//!
//! ```toml
//! name = "bench-reduced"
//!
//! [[experiment]]
//! name = "drop"                        # as the measurements' `experiment` column
//! scenario = "drop-reduced.toml"       # relative to this file
//! fixed = { "time.duration" = 0.1 }    # overrides every run of it takes
//! [experiment.conditions]              # condition column → scenario path (× scale)
//! height_mm = { path = "drop.height", scale = 0.001 }
//! [experiment.observables]             # measured observable → the run's observable
//! impact_force = "impact_force_sensor_n"
//!
//! [[experiment]]                       # a second set-up of the same measured test:
//! name = "drop-whole-seedling"
//! measures = "drop"                    # the measurements' experiment (default: name)
//! scenario = "drop-reduced.toml"
//! fixed = { "drop.seedling.shoot_mass" = 0.003 }
//! [experiment.conditions]
//! height_mm = { path = "drop.height", scale = 0.001 }
//! [experiment.observables]             # the measured observables it answers for
//! impact_force_whole_seedling = "impact_force_sensor_n"
//!
//! [[parameter]]                        # the model's own parameters
//! name = "pot_soil_restitution"
//! path = "interaction.pot/soil.restitution"
//! low = 0.05
//! high = 0.9
//! # value = 0.31                       # default: as the scenarios have it
//!
//! [[effect]]                           # effects switched on (see `dibble effects`)
//! name = "air_drag"
//! drag_coefficient = 1.0
//!
//! [compare]
//! replicates = 1                       # runs per condition (seeds: the kind's defaults)
//! unreported_uncertainty = 0.05        # relative SD taken where a row gives none
//! ```
//!
//! A measured row goes to the experiment that `measures` its experiment and reads its
//! observable (from there on it goes by that experiment's name): so the rows of one
//! measured test can be simulated with different set-ups, the study's whole-seedling drops
//! beside its pot drops. Two experiments that measure the same test may not read the same
//! observable.
//!
//! A revision of a model can say only what changes: `extends = "model.toml"` takes that
//! model's experiments, parameters, effects and settings, `values = { name = 0.45 }` sets
//! parameters, and its `[[effect]]` entries add effects (or re-set one the parent has on).
//!
//! Unknown keys are errors naming the file and key.

use crate::batch::overrides::{BaseScenario, Override, TargetPath};
use crate::batch::replicates::ReplicateSeeds;
use crate::diagnosis::measurements::Measurements;
use crate::effects::EffectSetting;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFileSpec {
    name: String,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    extends: Option<String>,
    #[serde(default)]
    values: BTreeMap<String, f64>,
    #[serde(default)]
    experiment: Vec<ExperimentSpec>,
    #[serde(default)]
    parameter: Vec<ParameterSpec>,
    #[serde(default)]
    effect: Vec<toml::Table>,
    #[serde(default)]
    compare: CompareSettings,
    #[serde(skip)]
    compare_given: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentSpec {
    name: String,
    #[serde(default)]
    measures: Option<String>,
    scenario: String,
    #[serde(default)]
    fixed: BTreeMap<String, toml::Value>,
    #[serde(default)]
    conditions: BTreeMap<String, ConditionMap>,
    observables: BTreeMap<String, String>,
    #[serde(default)]
    seed_paths: Option<Vec<String>>,
}

/// What a model that extends another may say.
struct Extension {
    name: String,
    description: Option<String>,
    values: BTreeMap<String, f64>,
    effect: Vec<toml::Table>,
    compare: Option<CompareSettings>,
    has_own_tables: bool,
}

impl ModelFileSpec {
    fn clone_shallow(self) -> Extension {
        Extension {
            has_own_tables: !self.experiment.is_empty() || !self.parameter.is_empty(),
            name: self.name,
            description: self.description,
            values: self.values,
            effect: self.effect,
            compare: self.compare_given.then_some(self.compare),
        }
    }
}

/// How one condition column sets its scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionMap {
    /// Dotted path into the resolved scenario.
    pub path: String,
    /// Factor from the column's unit to the scenario's (numbers only).
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterSpec {
    name: String,
    path: String,
    #[serde(default)]
    value: Option<f64>,
    low: f64,
    high: f64,
    #[serde(default)]
    label: Option<String>,
}

/// The `[compare]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareSettings {
    /// Runs per condition (replicate seeds: each experiment's `seed_paths`, or its kind's).
    #[serde(default = "one_run")]
    pub replicates: usize,
    /// Relative SD taken for a measured row without an uncertainty.
    #[serde(default = "default_unreported")]
    pub unreported_uncertainty: f64,
    /// Runs at a time.
    #[serde(default)]
    pub jobs: Option<usize>,
    /// Threads per run.
    #[serde(default)]
    pub threads_per_run: Option<usize>,
}

fn one_run() -> usize {
    1
}
fn default_unreported() -> f64 {
    0.05
}

impl Default for CompareSettings {
    fn default() -> Self {
        Self {
            replicates: one_run(),
            unreported_uncertainty: default_unreported(),
            jobs: None,
            threads_per_run: None,
        }
    }
}

/// One experiment of the model.
#[derive(Debug, Clone)]
pub struct ExperimentModel {
    /// Its name: that of the measurements' experiment it simulates, unless `measures` says
    /// otherwise.
    pub name: String,
    /// The measurements' experiment whose rows it simulates (those of its observables).
    pub measures: String,
    /// The scenario file.
    pub scenario_file: PathBuf,
    /// The scenario with `fixed` written in.
    pub base: BaseScenario,
    /// Condition column → scenario path.
    pub conditions: BTreeMap<String, ConditionMap>,
    /// Measured observable → the run's observable.
    pub observables: BTreeMap<String, String>,
    /// Replicate seeds.
    pub seeds: ReplicateSeeds,
}

/// One of the model's own parameters.
#[derive(Debug, Clone)]
pub struct Parameter {
    /// Short name.
    pub name: String,
    /// What it is, for reports.
    pub label: String,
    /// Path into every experiment's scenario.
    pub path: TargetPath,
    /// Its value in the model.
    pub value: f64,
    /// Bounds of a re-calibration.
    pub low: f64,
    /// Bounds of a re-calibration.
    pub high: f64,
}

/// A loaded model under test.
#[derive(Debug, Clone)]
pub struct ComparisonModel {
    /// The file, for messages.
    pub origin: String,
    /// Its name (the default output directory `out/<name>`).
    pub name: String,
    /// A line on what it is.
    pub description: String,
    /// The experiments.
    pub experiments: Vec<ExperimentModel>,
    /// Own parameters.
    pub parameters: Vec<Parameter>,
    /// Effects switched on.
    pub effects: Vec<EffectSetting>,
    /// The `[compare]` table.
    pub settings: CompareSettings,
}

/// A variant of the model: its own parameters at some values and a set of effects (what a
/// re-calibration or a diagnosis tries).
#[derive(Debug, Clone)]
pub struct Variant {
    /// A label for results.csv.
    pub label: String,
    /// One value per [`ComparisonModel::parameters`].
    pub values: Vec<f64>,
    /// Effects on.
    pub effects: Vec<EffectSetting>,
}

impl ComparisonModel {
    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{origin}: cannot read model file: {e}"))?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str(&text, &origin, &base_dir)
    }

    /// Parses a model file's text; scenario files are read relative to `base_dir`.
    pub fn from_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, String> {
        let mut spec: ModelFileSpec = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        spec.compare_given = toml::from_str::<toml::Table>(text)
            .map(|t| t.contains_key("compare"))
            .unwrap_or(false);
        if let Some(parent) = &spec.extends {
            let parent = parent.clone();
            return Self::extending(spec.clone_shallow(), &parent, origin, base_dir);
        }
        if !spec.values.is_empty() {
            return Err(format!(
                "{origin}: key 'values': only a model that `extends` another sets its parameters' values this way; give [[parameter]] value = … instead"
            ));
        }
        if spec.experiment.is_empty() {
            return Err(format!(
                "{origin}: key 'experiment': found none, expected at least one [[experiment]]"
            ));
        }
        let s = &spec.compare;
        if s.replicates == 0 {
            return Err(format!(
                "{origin}: key 'compare.replicates': found 0, expected at least 1"
            ));
        }
        if !(s.unreported_uncertainty > 0.0 && s.unreported_uncertainty.is_finite()) {
            return Err(format!(
                "{origin}: key 'compare.unreported_uncertainty': found {}, expected a relative SD > 0 (0.05 is 5 %)",
                s.unreported_uncertainty
            ));
        }
        let mut experiments = Vec::new();
        for (k, e) in spec.experiment.iter().enumerate() {
            let at = format!("{origin}: [[experiment]] #{} ('{}')", k + 1, e.name);
            if experiments
                .iter()
                .any(|x: &ExperimentModel| x.name == e.name)
            {
                return Err(format!(
                    "{at}: key 'name': a second experiment of that name"
                ));
            }
            let file = base_dir.join(&e.scenario);
            let base =
                BaseScenario::load(&file).map_err(|m| format!("{at}: key 'scenario': {m}"))?;
            let fixed: Vec<Override> = e
                .fixed
                .iter()
                .map(|(p, v)| {
                    TargetPath::parse(p)
                        .map(|path| Override {
                            path,
                            value: v.clone(),
                        })
                        .map_err(|m| format!("{at}: key 'fixed.\"{p}\"': {m}"))
                })
                .collect::<Result<_, _>>()?;
            let base = base
                .with_overrides(&fixed)
                .map_err(|m| format!("{at}: key 'fixed': {m}"))?;
            for (column, map) in &e.conditions {
                TargetPath::parse(&map.path)
                    .map_err(|m| format!("{at}: key 'conditions.{column}.path': {m}"))?;
                if !(map.scale.is_finite() && map.scale != 0.0) {
                    return Err(format!(
                        "{at}: key 'conditions.{column}.scale': found {}, expected a finite factor ≠ 0",
                        map.scale
                    ));
                }
            }
            if e.observables.is_empty() {
                return Err(format!(
                    "{at}: key 'observables': empty, expected measured name = \"run observable\" entries"
                ));
            }
            let seeds =
                ReplicateSeeds::check(&base, e.seed_paths.as_deref(), &[], &at, "seed_paths")?;
            let measures = e.measures.clone().unwrap_or_else(|| e.name.clone());
            let taken = experiments
                .iter()
                .filter(|x: &&ExperimentModel| x.measures == measures)
                .find_map(|x| {
                    let o = e
                        .observables
                        .keys()
                        .find(|o| x.observables.contains_key(*o))?;
                    Some((x.name.clone(), o.clone()))
                });
            if let Some((other, observable)) = taken {
                return Err(format!(
                    "{at}: key 'observables.{observable}': the experiment '{other}' already reads it of the measured experiment '{measures}'; one measured row can go to one experiment only"
                ));
            }
            experiments.push(ExperimentModel {
                name: e.name.clone(),
                measures,
                scenario_file: file,
                base,
                conditions: e.conditions.clone(),
                observables: e.observables.clone(),
                seeds,
            });
        }
        let mut parameters = Vec::new();
        for (k, p) in spec.parameter.iter().enumerate() {
            let at = format!("{origin}: [[parameter]] #{} ('{}')", k + 1, p.name);
            let path = TargetPath::parse(&p.path).map_err(|m| format!("{at}: key 'path': {m}"))?;
            if !(p.low < p.high && p.low.is_finite() && p.high.is_finite()) {
                return Err(format!(
                    "{at}: keys 'low', 'high': found {} and {}, expected finite low < high",
                    p.low, p.high
                ));
            }
            let value = match p.value {
                Some(v) => v,
                None => experiments
                    .iter()
                    .find_map(|e| e.base.get(&path).and_then(as_number))
                    .ok_or_else(|| {
                        format!(
                            "{at}: key 'value': missing, and no experiment's scenario holds a number at '{}'",
                            p.path
                        )
                    })?,
            };
            if !(p.low..=p.high).contains(&value) {
                return Err(format!(
                    "{at}: key 'value': found {value}, expected a value in [{}, {}]",
                    p.low, p.high
                ));
            }
            parameters.push(Parameter {
                name: p.name.clone(),
                label: p.label.clone().unwrap_or_else(|| p.path.clone()),
                path,
                value,
                low: p.low,
                high: p.high,
            });
        }
        let mut effects: Vec<EffectSetting> = Vec::new();
        for (k, entry) in spec.effect.iter().enumerate() {
            let at = format!("{origin}: [[effect]] #{}", k + 1);
            let e = EffectSetting::parse(entry, &at)?;
            if effects.iter().any(|x| x.schema.name == e.schema.name) {
                return Err(format!(
                    "{at}: the effect \"{}\" is on twice",
                    e.schema.name
                ));
            }
            effects.push(e);
        }
        let model = Self {
            origin: origin.to_string(),
            name: spec.name,
            description: spec.description.unwrap_or_default(),
            experiments,
            parameters,
            effects,
            settings: spec.compare,
        };
        // Every experiment must take the model as it stands.
        let baseline = model.baseline();
        for e in &model.experiments {
            model.scenario(&baseline, e, &BTreeMap::new(), 0)?;
        }
        Ok(model)
    }

    /// A model that `extends` `parent`: the parent's experiments, parameters, effects and
    /// settings, with this file's `values` for parameters and its effects added (an effect
    /// the parent has on takes this file's parameters).
    fn extending(
        spec: Extension,
        parent: &str,
        origin: &str,
        base_dir: &Path,
    ) -> Result<Self, String> {
        let parent_path = base_dir.join(parent);
        let mut model =
            Self::load(&parent_path).map_err(|e| format!("{origin}: key 'extends': {e}"))?;
        if spec.has_own_tables {
            return Err(format!(
                "{origin}: a model that `extends` another takes only name, description, values, [[effect]] and [compare]; its experiments and parameters are the parent's ({})",
                parent_path.display()
            ));
        }
        for (name, value) in &spec.values {
            let Some(p) = model.parameters.iter_mut().find(|p| &p.name == name) else {
                return Err(format!(
                    "{origin}: key 'values.{name}': the parent {} has no parameter of that name; it has {:?}",
                    parent_path.display(),
                    model.parameters.iter().map(|p| p.name.as_str()).collect::<Vec<_>>()
                ));
            };
            if !(p.low..=p.high).contains(value) {
                return Err(format!(
                    "{origin}: key 'values.{name}': found {value}, expected a value in [{}, {}]",
                    p.low, p.high
                ));
            }
            p.value = *value;
        }
        for (k, entry) in spec.effect.iter().enumerate() {
            let e = EffectSetting::parse(entry, &format!("{origin}: [[effect]] #{}", k + 1))?;
            model.effects.retain(|x| x.schema.name != e.schema.name);
            model.effects.push(e);
        }
        if let Some(settings) = spec.compare {
            model.settings = settings;
        }
        model.origin = origin.to_string();
        model.name = spec.name;
        if let Some(d) = spec.description {
            model.description = d;
        }
        let baseline = model.baseline();
        for e in &model.experiments {
            model.scenario(&baseline, e, &BTreeMap::new(), 0)?;
        }
        Ok(model)
    }

    /// The model as the file states it.
    pub fn baseline(&self) -> Variant {
        Variant {
            label: "model".into(),
            values: self.parameters.iter().map(|p| p.value).collect(),
            effects: self.effects.clone(),
        }
    }

    /// The experiment named `name`.
    pub fn experiment(&self, name: &str) -> Option<&ExperimentModel> {
        self.experiments.iter().find(|e| e.name == name)
    }

    /// The base scenario of `experiment` for `variant`: parameters and effects written in.
    pub fn variant_base(
        &self,
        variant: &Variant,
        experiment: &ExperimentModel,
    ) -> Result<BaseScenario, String> {
        let overrides: Vec<Override> = self
            .parameters
            .iter()
            .zip(&variant.values)
            .map(|(p, v)| Override::number(p.path.clone(), *v))
            .collect();
        let mut base = experiment.base.with_overrides(&overrides).map_err(|e| {
            format!(
                "{}: experiment '{}': the parameters do not apply to its scenario: {e}",
                self.origin, experiment.name
            )
        })?;
        for effect in &variant.effects {
            base = effect.apply_to(&base)?;
        }
        Ok(base)
    }

    /// The overrides of a measured condition for `experiment`.
    pub fn condition_overrides(
        &self,
        experiment: &ExperimentModel,
        conditions: &BTreeMap<String, String>,
    ) -> Result<Vec<Override>, String> {
        let mut out = Vec::new();
        for (column, text) in conditions {
            let Some(map) = experiment.conditions.get(column) else {
                return Err(format!(
                    "condition '{column}': the experiment '{}' of {} maps no such condition; it maps {:?}",
                    experiment.name,
                    self.origin,
                    experiment.conditions.keys().collect::<Vec<_>>()
                ));
            };
            let path = TargetPath::parse(&map.path).map_err(|e| format!("{}: {e}", self.origin))?;
            let value = if let Ok(x) = text.parse::<f64>() {
                toml::Value::Float(crate::batch::overrides::round_significant(x * map.scale))
            } else if let Ok(b) = text.parse::<bool>() {
                toml::Value::Boolean(b)
            } else {
                toml::Value::String(text.clone())
            };
            out.push(Override { path, value });
        }
        Ok(out)
    }

    /// The resolved scenario of one run: `variant`, `experiment` at `conditions`, replicate
    /// `replicate`.
    pub fn scenario(
        &self,
        variant: &Variant,
        experiment: &ExperimentModel,
        conditions: &BTreeMap<String, String>,
        replicate: usize,
    ) -> Result<crate::batch::overrides::ResolvedScenario, String> {
        let base = self.variant_base(variant, experiment)?;
        let mut overrides = self.condition_overrides(experiment, conditions)?;
        overrides.extend(experiment.seeds.overrides(replicate));
        base.resolve(&overrides).map_err(|e| {
            format!(
                "{}: experiment '{}' at [{}]: {e}",
                self.origin,
                experiment.name,
                super::measurements::condition_text(conditions)
            )
        })
    }

    /// The measurements with each row given to the experiment that simulates it: the one
    /// that `measures` the row's experiment and reads its observable (rows no experiment
    /// takes are left as they are, for [`Measurements::check_names`] to report).
    pub fn route(&self, mut measurements: Measurements) -> Measurements {
        for row in &mut measurements.rows {
            if let Some(e) = self.experiments.iter().find(|e| {
                e.measures == row.experiment && e.observables.contains_key(&row.observable)
            }) {
                row.experiment = e.name.clone();
            }
        }
        measurements
    }

    /// The experiment names.
    pub fn experiment_names(&self) -> Vec<String> {
        self.experiments.iter().map(|e| e.name.clone()).collect()
    }

    /// The measured observable names `experiment` reads.
    pub fn observable_names(&self, experiment: &str) -> Vec<String> {
        self.experiment(experiment)
            .map(|e| e.observables.keys().cloned().collect())
            .unwrap_or_default()
    }
}

fn as_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}
