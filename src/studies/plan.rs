//! The study plan file: which scenario to run, the factors and their values (a full
//! factorial `[grid]` or a list of `[[point]]`s), the replicates and the seeds that tell them
//! apart, the responses to tabulate and what to plot. [`StudyPlan::load`] reads and checks
//! it completely before any run starts: unknown keys are errors naming the file and the key,
//! every factor's path is tried at each of its values, and every run is resolved.

use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::batch::overrides::{BaseScenario, Override, ResolvedScenario, TargetPath};
use crate::batch::replicates::ReplicateSeeds;
use crate::batch::settings::{flatten_table, plan_base, BatchSpec};

/// The `[plots]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    /// The factor on the x axis of the line plots (default: the first numeric factor).
    pub x: Option<String>,
    /// The factor with one line per value (default: the first other factor).
    pub lines: Option<String>,
    /// The two factors of the heat maps (default: the first two factors; `[]` for none).
    pub heat_map: Option<Vec<String>>,
    /// The responses plotted (default: every tabulated response).
    pub responses: Option<Vec<String>>,
}

/// A study plan file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Name of the study (default: the file stem).
    pub name: Option<String>,
    /// Base scenario, relative to the plan file.
    pub scenario: String,
    /// Runs per point (default 1).
    #[serde(default = "one")]
    pub replicates: usize,
    /// Integer paths to which the replicate index is added (default by the scenario's kind,
    /// see [`crate::batch::replicates`]).
    pub replicate_seeds: Option<Vec<String>>,
    /// Settings of every run: path = value.
    #[serde(default)]
    pub fixed: toml::Table,
    /// A full factorial: path = [values…].
    pub grid: Option<toml::Table>,
    /// Explicit points: each a table of path = value.
    #[serde(rename = "point")]
    pub points: Option<Vec<toml::Table>>,
    /// Observables to tabulate and plot (default: every numeric observable).
    pub responses: Option<Vec<String>>,
    /// What to plot.
    #[serde(default)]
    pub plots: PlotSpec,
    /// Parallel runs.
    #[serde(default)]
    pub batch: BatchSpec,
}

fn one() -> usize {
    1
}

/// A factor of the study: a path and the values it takes, in the order of the file (a
/// `[[point]]` list: its distinct values in order of first appearance).
#[derive(Debug, Clone)]
pub struct StudyFactor {
    /// The path it overrides.
    pub path: TargetPath,
    /// Its values.
    pub values: Vec<toml::Value>,
}

impl StudyFactor {
    /// True when every value is a number (the factor can be an x axis).
    pub fn is_numeric(&self) -> bool {
        self.values.iter().all(|v| value_number(v).is_some())
    }
}

/// One point of the study: a value per factor, `None` where a `[[point]]` leaves the factor
/// at a default the scenario does not write out.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyPoint {
    /// The factors' values, in the order of [`StudyPlan::factors`].
    pub values: Vec<Option<toml::Value>>,
}

impl StudyPoint {
    /// `path = value, …` for messages.
    pub fn describe(&self, factors: &[StudyFactor]) -> String {
        factors
            .iter()
            .zip(&self.values)
            .map(|(f, v)| format!("{} = {}", f.path, optional_text(v.as_ref())))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// One run the study asks for.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// Run number, from 1, in study order (point by point, replicates together).
    pub run: usize,
    /// Index of its point in [`StudyPlan::points`].
    pub point: usize,
    /// Replicate index, from 0.
    pub replicate: usize,
    /// The overrides (the point's values, then the replicate's seeds).
    pub overrides: Vec<Override>,
    /// The resolved scenario.
    pub resolved: ResolvedScenario,
}

/// Which factors the plots use (indices into [`StudyPlan::factors`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotChoice {
    /// The x axis of the line plots (`None`: no numeric factor, no line plots).
    pub x: Option<usize>,
    /// One line per value of this factor (`None`: one line).
    pub lines: Option<usize>,
    /// The two factors of the heat maps (`None`: no heat maps).
    pub heat_map: Option<(usize, usize)>,
    /// The responses plotted (`None`: every tabulated response).
    pub responses: Option<Vec<String>>,
}

/// A loaded, checked study.
#[derive(Debug, Clone)]
pub struct StudyPlan {
    /// The plan file.
    pub origin: String,
    /// Name of the study.
    pub name: String,
    /// The file as written.
    pub spec: StudySpec,
    /// The base scenario with the fixed settings applied.
    pub base: BaseScenario,
    /// The base scenario's file.
    pub scenario_path: PathBuf,
    /// Factors, in the order of the file.
    pub factors: Vec<StudyFactor>,
    /// Points: the grid's full factorial (the first factor varying slowest) or the listed
    /// points.
    pub points: Vec<StudyPoint>,
    /// The seeds replicates add their index to.
    pub replicate_seeds: ReplicateSeeds,
    /// Every run: points × replicates.
    pub runs: Vec<PlannedRun>,
    /// The responses named by the file (empty: every numeric observable).
    pub responses: Vec<String>,
    /// What the plots show.
    pub plots: PlotChoice,
}

/// A factor value as a table cell or label: strings bare, numbers as Rust prints them.
pub fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(x) => format!("{x}"),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.to_string(),
    }
}

/// [`value_text`], or `default` for a value the scenario leaves to its default.
pub fn optional_text(value: Option<&toml::Value>) -> String {
    value.map_or_else(|| "default".to_string(), value_text)
}

/// A factor value as a number, if it is one.
pub fn value_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) => Some(*x),
        _ => None,
    }
}

impl StudyPlan {
    /// Reads and checks a study plan file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read study file: {e}", path.display()))?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "study".into());
        Self::from_str(&text, &path.display().to_string(), &base_dir, &stem)
    }

    /// Parses plan text; `origin` names it in messages, `base_dir` resolves the scenario
    /// path, `default_name` is used when the file has no `name`.
    pub fn from_str(
        text: &str,
        origin: &str,
        base_dir: &Path,
        default_name: &str,
    ) -> Result<Self, String> {
        let spec: StudySpec = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let err = |key: &str, msg: String| format!("{origin}: key '{key}': {msg}");
        let (scenario_path, base) =
            plan_base(origin, base_dir, &spec.scenario, &spec.fixed, &spec.batch)?;
        if spec.replicates == 0 {
            return Err(err(
                "replicates",
                "found 0, expected at least 1 run per point".into(),
            ));
        }
        for (key, value) in [
            ("batch.jobs", spec.batch.jobs),
            ("batch.threads_per_run", spec.batch.threads_per_run),
        ] {
            if value == Some(0) {
                return Err(err(key, "found 0, expected at least 1".into()));
            }
        }

        let offsets = key_offsets(text);
        let (factors, points) = match (&spec.grid, &spec.points) {
            (Some(_), Some(_)) => {
                return Err(err(
                    "point",
                    "found both [grid] and [[point]]; expected one of them".into(),
                ))
            }
            (None, None) => {
                return Err(format!(
                    "{origin}: no points to run; expected a [grid] table (path = [values, …]) \
                     or [[point]] tables (path = value)"
                ))
            }
            (Some(grid), None) => grid_points(grid, &offsets.grid, &err)?,
            (None, Some(list)) => listed_points(list, &offsets.points, &base, &err)?,
        };
        // A listed point's keys are checked together, when its runs are resolved below: one
        // may need another (a setting that is only valid with the switch it refines).
        if spec.points.is_none() {
            for factor in &factors {
                check_factor(&base, factor, origin)?;
            }
        }

        let factor_paths: Vec<&TargetPath> = factors.iter().map(|f| &f.path).collect();
        let replicate_seeds = ReplicateSeeds::check(
            &base,
            spec.replicate_seeds.as_deref(),
            &factor_paths,
            origin,
            "replicate_seeds",
        )?;

        let responses = match &spec.responses {
            None => Vec::new(),
            Some(list) => checked_names(list, "responses", &err)?,
        };
        let plots = plot_choice(&spec.plots, &factors, &responses, &err)?;

        let mut runs = Vec::new();
        for (p, point) in points.iter().enumerate() {
            let mut overrides = point_overrides(&factors, point);
            let set_by_point = overrides.len();
            for replicate in 0..spec.replicates {
                overrides.truncate(set_by_point);
                overrides.extend(replicate_seeds.overrides(replicate));
                let resolved = base.resolve(&overrides).map_err(|e| {
                    // A listed point is named as its table is counted in the file.
                    let at = match spec.points {
                        Some(_) => format!("key 'point[{p}]'"),
                        None => format!("point {}", p + 1),
                    };
                    format!(
                        "{origin}: {at} ({}), replicate {replicate}: {e}",
                        point.describe(&factors)
                    )
                })?;
                runs.push(PlannedRun {
                    run: runs.len() + 1,
                    point: p,
                    replicate,
                    overrides: overrides.clone(),
                    resolved,
                });
            }
        }
        let name = spec
            .name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        Ok(Self {
            origin: origin.to_string(),
            name,
            spec,
            base,
            scenario_path,
            factors,
            points,
            replicate_seeds,
            runs,
            responses,
            plots,
        })
    }

    /// The directory results go to by default: `out/<name>`.
    pub fn default_out_dir(&self) -> PathBuf {
        PathBuf::from("out").join(&self.name)
    }

    /// The factor whose path is written `text`, by index.
    pub fn factor_index(&self, text: &str) -> Option<usize> {
        factor_index(&self.factors, text)
    }
}

fn factor_index(factors: &[StudyFactor], text: &str) -> Option<usize> {
    factors.iter().position(|f| f.path.as_str() == text.trim())
}

/// Where in the plan text each factor path is first written: parsed tables are sorted by key,
/// so the order of the factors in the file is taken from the keys' positions.
#[derive(Default)]
struct KeyOffsets {
    grid: HashMap<String, usize>,
    points: HashMap<String, usize>,
}

fn key_offsets(text: &str) -> KeyOffsets {
    use toml::de::{DeTable, DeValue};
    fn collect(table: &DeTable<'_>, prefix: &str, out: &mut HashMap<String, usize>) {
        for (key, value) in table.iter() {
            let path = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            match value.get_ref() {
                DeValue::Table(sub) => collect(sub, &path, out),
                _ => {
                    let at = key.span().start;
                    let slot = out.entry(path).or_insert(at);
                    *slot = (*slot).min(at);
                }
            }
        }
    }
    let mut offsets = KeyOffsets::default();
    let Ok(document) = DeTable::parse(text) else {
        return offsets;
    };
    for (key, value) in document.get_ref().iter() {
        let name: &str = key.get_ref();
        match (name, value.get_ref()) {
            ("grid", DeValue::Table(grid)) => collect(grid, "", &mut offsets.grid),
            ("point", DeValue::Array(items)) => {
                for item in items.iter() {
                    if let DeValue::Table(point) = item.get_ref() {
                        collect(point, "", &mut offsets.points);
                    }
                }
            }
            _ => {}
        }
    }
    offsets
}

/// `overrides` sorted by where their paths are written in the file.
fn in_file_order(mut overrides: Vec<Override>, offsets: &HashMap<String, usize>) -> Vec<Override> {
    overrides.sort_by_key(|o| {
        (
            offsets.get(o.path.as_str()).copied().unwrap_or(usize::MAX),
            o.path.to_string(),
        )
    });
    overrides
}

type KeyError<'a> = dyn Fn(&str, String) -> String + 'a;

/// The factors of a `[grid]` and its full factorial, the first factor varying slowest.
fn grid_points(
    grid: &toml::Table,
    offsets: &HashMap<String, usize>,
    err: &KeyError<'_>,
) -> Result<(Vec<StudyFactor>, Vec<StudyPoint>), String> {
    let mut entries = Vec::new();
    flatten_table(grid, "", &mut entries).map_err(|e| err("grid", e))?;
    if entries.is_empty() {
        return Err(err(
            "grid",
            "the table is empty; expected path = [values, …] such as \"drop.height\" = [0.2, 0.35]"
                .into(),
        ));
    }
    let mut factors: Vec<StudyFactor> = Vec::new();
    for entry in in_file_order(entries, offsets) {
        let key = format!("grid.\"{}\"", entry.path);
        let toml::Value::Array(values) = entry.value else {
            return Err(err(
                &key,
                format!(
                    "found a {}, expected a list of values such as [0.2, 0.35]",
                    entry.value.type_str()
                ),
            ));
        };
        if values.is_empty() {
            return Err(err(
                &key,
                "found an empty list, expected at least one value".into(),
            ));
        }
        for (k, v) in values.iter().enumerate() {
            if v.is_table() {
                return Err(err(
                    &format!("{key}[{k}]"),
                    "found a table, expected a number, string or boolean".into(),
                ));
            }
            if values[..k].iter().any(|w| value_text(w) == value_text(v)) {
                return Err(err(
                    &format!("{key}[{k}]"),
                    format!(
                        "{} is listed twice; expected distinct values (replicates repeat a point)",
                        value_text(v)
                    ),
                ));
            }
        }
        if factors.iter().any(|f| f.path == entry.path) {
            return Err(err(&key, "the path is given twice".into()));
        }
        factors.push(StudyFactor {
            path: entry.path,
            values,
        });
    }
    let mut points = vec![StudyPoint { values: Vec::new() }];
    for factor in &factors {
        points = points
            .into_iter()
            .flat_map(|p| {
                factor.values.iter().map(move |v| {
                    let mut values = p.values.clone();
                    values.push(Some(v.clone()));
                    StudyPoint { values }
                })
            })
            .collect();
    }
    Ok((factors, points))
}

/// The factors of a `[[point]]` list (every path any point sets) and its points; a point
/// that leaves a factor out takes the scenario's value of it.
fn listed_points(
    list: &[toml::Table],
    offsets: &HashMap<String, usize>,
    base: &BaseScenario,
    err: &KeyError<'_>,
) -> Result<(Vec<StudyFactor>, Vec<StudyPoint>), String> {
    if list.is_empty() {
        return Err(err(
            "point",
            "found no points, expected at least one".into(),
        ));
    }
    let mut assignments: Vec<Vec<Override>> = Vec::new();
    for (k, table) in list.iter().enumerate() {
        let key = format!("point[{k}]");
        let mut entries = Vec::new();
        flatten_table(table, "", &mut entries).map_err(|e| err(&key, e))?;
        if entries.is_empty() {
            return Err(err(
                &key,
                "the point sets nothing; expected path = value such as \"drop.height\" = 0.2"
                    .into(),
            ));
        }
        assignments.push(entries);
    }
    let mut paths: Vec<Override> = Vec::new();
    for entry in assignments.iter().flatten() {
        if !paths.iter().any(|p| p.path == entry.path) {
            paths.push(entry.clone());
        }
    }
    let paths: Vec<TargetPath> = in_file_order(paths, offsets)
        .into_iter()
        .map(|o| o.path)
        .collect();
    let mut factors: Vec<StudyFactor> = paths
        .iter()
        .map(|path| StudyFactor {
            path: path.clone(),
            values: Vec::new(),
        })
        .collect();
    let mut points: Vec<StudyPoint> = Vec::new();
    for (k, entries) in assignments.iter().enumerate() {
        let values: Vec<Option<toml::Value>> = paths
            .iter()
            .map(|path| {
                entries
                    .iter()
                    .find(|e| e.path == *path)
                    .map(|e| e.value.clone())
                    .or_else(|| base.get(path).cloned())
            })
            .collect();
        let point = StudyPoint { values };
        if let Some(same) = points.iter().position(|p| *p == point) {
            return Err(err(
                &format!("point[{k}]"),
                format!(
                    "repeats point[{same}] ({}); expected distinct points (replicates repeat a point)",
                    point.describe(&factors)
                ),
            ));
        }
        for (factor, value) in factors.iter_mut().zip(&point.values) {
            if let Some(v) = value {
                if !factor.values.iter().any(|w| value_text(w) == value_text(v)) {
                    factor.values.push(v.clone());
                }
            }
        }
        points.push(point);
    }
    Ok((factors, points))
}

/// Tries each value of a grid's `factor` on its own, so that a bad path or value names its
/// key.
fn check_factor(base: &BaseScenario, factor: &StudyFactor, origin: &str) -> Result<(), String> {
    for value in &factor.values {
        base.resolve(&[Override {
            path: factor.path.clone(),
            value: value.clone(),
        }])
        .map_err(|e| {
            format!(
                "{origin}: key 'grid.\"{}\"': at the value {}: {e}",
                factor.path,
                value_text(value)
            )
        })?;
    }
    Ok(())
}

/// The values `point` sets, as overrides of its factors' paths.
fn point_overrides(factors: &[StudyFactor], point: &StudyPoint) -> Vec<Override> {
    factors
        .iter()
        .zip(&point.values)
        .filter_map(|(f, v)| {
            v.as_ref().map(|value| Override {
                path: f.path.clone(),
                value: value.clone(),
            })
        })
        .collect()
}

/// `list` as names: non-empty, each once.
fn checked_names(list: &[String], key: &str, err: &KeyError<'_>) -> Result<Vec<String>, String> {
    if list.is_empty() {
        return Err(err(
            key,
            "found an empty list; expected observable names, or leave the key out for every \
             numeric observable"
                .into(),
        ));
    }
    let mut names: Vec<String> = Vec::new();
    for (k, name) in list.iter().enumerate() {
        let name = name.trim();
        if name.is_empty() {
            return Err(err(
                &format!("{key}[{k}]"),
                "expected an observable name".into(),
            ));
        }
        if names.iter().any(|n| n == name) {
            return Err(err(
                &format!("{key}[{k}]"),
                format!("\"{name}\" is listed twice"),
            ));
        }
        names.push(name.to_string());
    }
    Ok(names)
}

/// The plots the `[plots]` table asks for, checked against the factors, or the defaults.
fn plot_choice(
    spec: &PlotSpec,
    factors: &[StudyFactor],
    responses: &[String],
    err: &KeyError<'_>,
) -> Result<PlotChoice, String> {
    let names = || {
        factors
            .iter()
            .map(|f| format!("\"{}\"", f.path))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let find = |key: &str, text: &str| {
        factor_index(factors, text).ok_or_else(|| {
            err(
                key,
                format!(
                    "\"{text}\" is not a factor of the study; expected one of {}",
                    names()
                ),
            )
        })
    };
    let x = match &spec.x {
        Some(text) => {
            let i = find("plots.x", text)?;
            if !factors[i].is_numeric() {
                return Err(err(
                    "plots.x",
                    format!(
                        "\"{text}\" takes values that are not all numbers; expected a numeric \
                         factor for the x axis"
                    ),
                ));
            }
            Some(i)
        }
        None => factors.iter().position(StudyFactor::is_numeric),
    };
    let lines = match &spec.lines {
        Some(text) => {
            let i = find("plots.lines", text)?;
            if Some(i) == x {
                return Err(err(
                    "plots.lines",
                    format!("\"{text}\" is the x axis; expected another factor"),
                ));
            }
            Some(i)
        }
        None => (0..factors.len()).find(|&i| Some(i) != x),
    };
    let heat_map = match &spec.heat_map {
        Some(pair) if pair.is_empty() => None,
        Some(pair) => {
            let [a, b] = pair.as_slice() else {
                return Err(err(
                    "plots.heat_map",
                    format!(
                        "found {} factors, expected two (x and y of the map), or [] for none",
                        pair.len()
                    ),
                ));
            };
            let (i, j) = (find("plots.heat_map", a)?, find("plots.heat_map", b)?);
            if i == j {
                return Err(err(
                    "plots.heat_map",
                    format!("\"{a}\" is given twice; expected two different factors"),
                ));
            }
            Some((i, j))
        }
        None => (factors.len() >= 2).then_some((0, 1)),
    };
    let plotted = match &spec.responses {
        None => None,
        Some(list) => {
            let names = checked_names(list, "plots.responses", err)?;
            if let Some(missing) = names
                .iter()
                .find(|n| !responses.is_empty() && !responses.contains(n))
            {
                return Err(err(
                    "plots.responses",
                    format!(
                        "\"{missing}\" is not among the study's responses ({}); expected one of them",
                        responses.join(", ")
                    ),
                ));
            }
            Some(names)
        }
    };
    Ok(PlotChoice {
        x,
        lines,
        heat_map,
        responses: plotted,
    })
}
