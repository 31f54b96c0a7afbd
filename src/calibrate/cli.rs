//! Command-line entry points of the calibration workbench: argument structs for clap
//! and `run_*` functions that return the report text (or an error message) for the
//! binary to print.
//!
//! - `rsm`: response-surface fit with ANOVA, model reduction and coefficients.
//! - `doe`: writes a design CSV from factors given on the command line or in TOML.
//! - `optimize`: fits the surfaces, maximises the desirability of targets and reports
//!   the feasible set and which factors the targets determine.

use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::design::{
    box_behnken, central_composite, full_factorial, latin_hypercube, CcdAlpha, Design, Factor,
};
use super::desirability::{
    feasible_set, maximise_desirability, FactorExtent, FeasibleOptions, Goal, OptimizerOptions,
    Optimum, ResponseGoal, ResponseSurface, SearchBox, TargetBand,
};
use super::levels::{read_factor_levels, FactorLevels};
use super::rsm::{fit_full_quadratic, ActualCoefficient, EliminationStep, Reduction, RsmFit};
use crate::batch::data::read_dataset;
use crate::run::{RunControl, RunError};

/// How to reduce the full quadratic model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
pub enum ReduceMode {
    /// Keep the full model.
    None,
    /// Drop every term with p > α in the full model and refit once.
    OneShot,
    /// Remove the least significant term one at a time while some p > α.
    Backward,
}

impl From<ReduceMode> for Reduction {
    fn from(mode: ReduceMode) -> Self {
        match mode {
            ReduceMode::None => Reduction::None,
            ReduceMode::OneShot => Reduction::OneShot,
            ReduceMode::Backward => Reduction::Backward,
        }
    }
}

/// Arguments of `rsm`: fit response surfaces to a table of runs.
#[derive(Debug, Clone, Args)]
pub struct RsmArgs {
    /// CSV file with one row per run and named columns.
    pub data: PathBuf,
    /// Comma-separated factor columns (coded values, unless --actual).
    #[arg(long)]
    pub factors: String,
    /// Comma-separated response columns.
    #[arg(long)]
    pub responses: String,
    /// Significance level for model reduction.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Model reduction.
    #[arg(long, value_enum, default_value_t = ReduceMode::OneShot)]
    pub reduce: ReduceMode,
    /// Keep the linear terms that retained interactions and squares contain.
    #[arg(long)]
    pub hierarchical: bool,
    /// Factor-level CSV (factor,name,unit,low_-1,mid_0,high_+1) to report actual units.
    #[arg(long)]
    pub levels: Option<PathBuf>,
    /// The factor columns hold actual values: code them with --levels (or, without
    /// it, with each column's min and max).
    #[arg(long)]
    pub actual: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `optimize`: fit surfaces, then aim the responses at targets.
#[derive(Debug, Clone, Args)]
pub struct OptimizeArgs {
    /// CSV file with one row per run and named columns.
    pub data: PathBuf,
    /// Comma-separated factor columns (coded values, unless --actual).
    #[arg(long)]
    pub factors: String,
    /// Comma-separated response columns (default: the responses named by --target).
    #[arg(long)]
    pub responses: Option<String>,
    /// Target as `RESPONSE=VALUE[,TOLERANCE]`; the tolerance defaults to 1 % of |VALUE|.
    #[arg(long = "target", required = true)]
    pub targets: Vec<String>,
    /// Significance level for model reduction.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Model reduction.
    #[arg(long, value_enum, default_value_t = ReduceMode::OneShot)]
    pub reduce: ReduceMode,
    /// Keep the linear terms that retained interactions and squares contain.
    #[arg(long)]
    pub hierarchical: bool,
    /// Factor-level CSV (factor,name,unit,low_-1,mid_0,high_+1) to report actual units.
    #[arg(long)]
    pub levels: Option<PathBuf>,
    /// The factor columns hold actual values (see `rsm --actual`).
    #[arg(long)]
    pub actual: bool,
    /// Start points of the feasible-set sample.
    #[arg(long, default_value_t = 4000)]
    pub samples: usize,
    /// Seed of the optimiser screen and of the feasible-set sample.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Design families offered by `doe`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesignChoice {
    /// Box–Behnken (k ≥ 3).
    BoxBehnken,
    /// Central composite.
    Ccd,
    /// Full factorial.
    Factorial,
    /// Latin hypercube.
    Lhs,
}

/// Axial distance of a central composite design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaChoice {
    /// α = 1.
    FaceCentred,
    /// α = (2^k)^{1/4}.
    Rotatable,
}

/// Arguments of `doe`: write a design CSV. Command-line values override the TOML file.
#[derive(Debug, Clone, Args)]
pub struct DoeArgs {
    /// TOML file: `design`, `centre_points`, `runs`, `seed`, `levels`, `alpha` and
    /// `[[factor]]` tables with `name`, `low`, `high`, optional `mid` and `unit`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Factor as `NAME:LOW:HIGH[:MID[:UNIT]]` (MID may be empty); repeatable.
    #[arg(long = "factor")]
    pub factors: Vec<String>,
    /// Design family.
    #[arg(long, value_enum)]
    pub design: Option<DesignChoice>,
    /// Centre runs of Box–Behnken and central composite designs (default 5).
    #[arg(long)]
    pub centre_points: Option<usize>,
    /// Runs of a Latin hypercube.
    #[arg(long)]
    pub runs: Option<usize>,
    /// Seed of a Latin hypercube (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Levels per factor of a full factorial (default 3).
    #[arg(long)]
    pub levels: Option<usize>,
    /// Axial distance of a central composite design (default face-centred).
    #[arg(long, value_enum)]
    pub alpha: Option<AlphaChoice>,
    /// Output CSV; without it the CSV is returned as the report.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The `doe` TOML file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignFile {
    design: Option<DesignChoice>,
    centre_points: Option<usize>,
    runs: Option<usize>,
    seed: Option<u64>,
    levels: Option<usize>,
    alpha: Option<AlphaChoice>,
    #[serde(default)]
    factor: Vec<FactorEntry>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FactorEntry {
    name: String,
    low: f64,
    high: f64,
    mid: Option<f64>,
    #[serde(default)]
    unit: String,
}

fn split_list(list: &str) -> Vec<String> {
    list.split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// Surfaces fitted to one data file, with the factor coding that goes with them.
struct FittedData {
    display_names: Vec<String>,
    factors: Option<Vec<Factor>>,
    coding_note: Option<String>,
    models: Vec<FittedResponse>,
}

#[derive(Serialize)]
struct FittedResponse {
    response: String,
    full: RsmFit,
    reduced: Option<RsmFit>,
    removed: Vec<EliminationStep>,
    actual_coefficients: Option<Vec<ActualCoefficient>>,
}

impl FittedResponse {
    fn final_model(&self) -> &RsmFit {
        self.reduced.as_ref().unwrap_or(&self.full)
    }
}

struct FitRequest<'a> {
    data: &'a Path,
    factor_columns: Vec<String>,
    response_columns: Vec<String>,
    levels: Option<&'a Path>,
    actual: bool,
    reduce: ReduceMode,
    alpha: f64,
    hierarchical: bool,
}

fn fit_data(request: &FitRequest<'_>) -> Result<FittedData, String> {
    if request.factor_columns.is_empty() {
        return Err("no factor columns given".to_string());
    }
    if request.response_columns.is_empty() {
        return Err("no response columns given".to_string());
    }
    if !(request.alpha > 0.0 && request.alpha < 1.0) {
        return Err(format!(
            "alpha must lie between 0 and 1, got {}",
            request.alpha
        ));
    }
    let dataset = read_dataset(
        request.data,
        &request.factor_columns,
        &request.response_columns,
    )
    .map_err(|e| e.to_string())?;

    let matched_levels: Option<Vec<FactorLevels>> = match request.levels {
        Some(path) => {
            let levels = read_factor_levels(path).map_err(|e| e.to_string())?;
            let matched = request
                .factor_columns
                .iter()
                .map(|column| {
                    levels
                        .iter()
                        .find(|l| l.matches_column(column))
                        .cloned()
                        .ok_or_else(|| {
                            format!(
                                "{}: no factor matches data column `{column}` (symbols: {})",
                                path.display(),
                                levels
                                    .iter()
                                    .map(|l| l.symbol.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            )
                        })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Some(matched)
        }
        None => None,
    };

    let display_names: Vec<String> = match &matched_levels {
        Some(levels) => levels.iter().map(|l| l.symbol.clone()).collect(),
        None => request
            .factor_columns
            .iter()
            .map(|c| c.strip_suffix("_coded").unwrap_or(c).to_string())
            .collect(),
    };
    let mut factors: Option<Vec<Factor>> = matched_levels
        .as_ref()
        .map(|levels| levels.iter().map(|l| l.factor.clone()).collect());
    let mut coding_note = None;

    let coded_rows: Vec<Vec<f64>> = if request.actual {
        let coding = match factors.clone() {
            Some(coding) => coding,
            None => {
                coding_note = Some(
                    "Factor columns coded with each column's minimum and maximum as −1 and +1."
                        .to_string(),
                );
                let derived = (0..display_names.len())
                    .map(|d| {
                        let (low, high) = dataset
                            .factors
                            .iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, row| {
                                (acc.0.min(row[d]), acc.1.max(row[d]))
                            });
                        let factor = Factor::new(display_names[d].clone(), low, high);
                        factor
                            .validate()
                            .map(|_| factor)
                            .map_err(|_| format!("column `{}` does not vary", display_names[d]))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                factors = Some(derived.clone());
                derived
            }
        };
        dataset
            .factors
            .iter()
            .map(|row| {
                row.iter()
                    .zip(&coding)
                    .map(|(v, f)| f.to_coded(*v))
                    .collect()
            })
            .collect()
    } else {
        dataset.factors.clone()
    };

    if let Some(factors) = &factors {
        let uneven: Vec<String> = factors
            .iter()
            .zip(&display_names)
            .filter(|(f, _)| !f.is_evenly_spaced())
            .map(|(f, name)| {
                let (centre, half) = f.linear_coding();
                format!(
                    "{name} (levels {}/{}/{}: the equation uses x = (X − {centre:.6})/{half:.6}, \
                     placing the middle level at coded {:.4})",
                    f.low,
                    f.centre(),
                    f.high,
                    (f.centre() - centre) / half
                )
            })
            .collect();
        if !uneven.is_empty() {
            let note = format!(
                "Unequal level spacing: the model was fitted in the design's coding (each side \
                 of the middle level mapped separately, exact at all three levels), but a \
                 polynomial in actual units needs one linear coding per factor, so the \
                 actual-unit equation is an approximation for {}.",
                uneven.join("; ")
            );
            coding_note = Some(match coding_note {
                Some(previous) => format!("{previous}\n{note}"),
                None => note,
            });
        }
    }

    let codings: Option<Vec<(f64, f64)>> = factors
        .as_ref()
        .map(|f| f.iter().map(Factor::linear_coding).collect());
    let mut models = Vec::new();
    for (response, y) in request.response_columns.iter().zip(&dataset.responses) {
        let full = fit_full_quadratic(response, &display_names, &coded_rows, y)
            .map_err(|e| format!("{}: response `{response}`: {e}", request.data.display()))?;
        let (reduced, removed) = if request.reduce == ReduceMode::None {
            (None, Vec::new())
        } else {
            let (model, removed) = full
                .reduce(request.reduce.into(), request.alpha, request.hierarchical)
                .map_err(|e| format!("response `{response}`: reduced model: {e}"))?;
            (Some(model), removed)
        };
        let final_model = reduced.as_ref().unwrap_or(&full);
        let actual_coefficients = codings
            .as_ref()
            .map(|codings| final_model.actual_coefficients(codings));
        models.push(FittedResponse {
            response: response.clone(),
            full,
            reduced,
            removed,
            actual_coefficients,
        });
    }
    Ok(FittedData {
        display_names,
        factors,
        coding_note,
        models,
    })
}

fn reduction_name(mode: ReduceMode) -> &'static str {
    match mode {
        ReduceMode::None => "none",
        ReduceMode::OneShot => "one-shot",
        ReduceMode::Backward => "backward elimination",
    }
}

/// Runs `rsm` and returns the report (text, or JSON with `--json`).
pub fn run_rsm(args: &RsmArgs) -> Result<String, String> {
    let fitted = fit_data(&FitRequest {
        data: &args.data,
        factor_columns: split_list(&args.factors),
        response_columns: split_list(&args.responses),
        levels: args.levels.as_deref(),
        actual: args.actual,
        reduce: args.reduce,
        alpha: args.alpha,
        hierarchical: args.hierarchical,
    })?;
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            factors: &'a [String],
            alpha: f64,
            reduction: ReduceMode,
            coding_note: &'a Option<String>,
            responses: &'a [FittedResponse],
        }
        return serde_json::to_string_pretty(&Report {
            factors: &fitted.display_names,
            alpha: args.alpha,
            reduction: args.reduce,
            coding_note: &fitted.coding_note,
            responses: &fitted.models,
        })
        .map_err(|e| format!("cannot write JSON: {e}"));
    }
    let mut out = String::new();
    let _ = writeln!(out, "Data: {}", args.data.display());
    if let Some(factors) = &fitted.factors {
        for (name, factor) in fitted.display_names.iter().zip(factors) {
            let _ = writeln!(
                out,
                "  {name} = {} [{} | {} | {}] {}",
                factor.name,
                factor.low,
                factor.centre(),
                factor.high,
                factor.unit
            );
        }
    }
    let codings: Option<Vec<(f64, f64)>> = fitted
        .factors
        .as_ref()
        .map(|f| f.iter().map(Factor::linear_coding).collect());
    for model in &fitted.models {
        let _ = writeln!(out, "\n=== Response {} ===\n", model.response);
        let _ = writeln!(out, "Full quadratic model");
        out.push_str(&model.full.anova_text());
        if let Some(reduced) = &model.reduced {
            let removed: Vec<String> = model
                .removed
                .iter()
                .map(|s| format!("{} (p = {:.4})", s.removed, s.p_value))
                .collect();
            let _ = writeln!(
                out,
                "\nReduced model ({}, α = {}): removed {}",
                reduction_name(args.reduce),
                args.alpha,
                if removed.is_empty() {
                    "nothing".to_string()
                } else {
                    removed.join(", ")
                }
            );
            out.push_str(&reduced.anova_text());
        }
        out.push('\n');
        out.push_str(&model.final_model().coefficients_text(codings.as_deref()));
    }
    if let Some(note) = &fitted.coding_note {
        let _ = writeln!(out, "\n{note}");
    }
    Ok(out)
}

fn parse_target(text: &str) -> Result<TargetBand, String> {
    let bad = || format!("target `{text}`: expected RESPONSE=VALUE[,TOLERANCE]");
    let (name, rest) = text.split_once('=').ok_or_else(bad)?;
    let (value_text, tolerance_text) = match rest.split_once(',') {
        Some((v, t)) => (v, Some(t)),
        None => (rest, None),
    };
    let value: f64 = value_text.trim().parse().map_err(|_| bad())?;
    let tolerance = match tolerance_text {
        Some(t) => t.trim().parse::<f64>().map_err(|_| bad())?,
        None => 0.01 * value.abs(),
    };
    if name.trim().is_empty() || !value.is_finite() || !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(format!(
            "target `{text}`: needs a response name, a finite value and a positive tolerance \
             (give one explicitly when the value is 0)"
        ));
    }
    Ok(TargetBand {
        name: name.trim().to_string(),
        value,
        tolerance,
    })
}

/// Runs `optimize` and returns the report (text, or JSON with `--json`).
pub fn run_optimize(args: &OptimizeArgs) -> Result<String, String> {
    let targets: Vec<TargetBand> = args
        .targets
        .iter()
        .map(|t| parse_target(t))
        .collect::<Result<_, _>>()?;
    let response_columns = match &args.responses {
        Some(list) => split_list(list),
        None => targets.iter().map(|t| t.name.clone()).collect(),
    };
    for target in &targets {
        if !response_columns.contains(&target.name) {
            return Err(format!(
                "target `{}` names no response column (responses: {})",
                target.name,
                response_columns.join(", ")
            ));
        }
    }
    let fitted = fit_data(&FitRequest {
        data: &args.data,
        factor_columns: split_list(&args.factors),
        response_columns,
        levels: args.levels.as_deref(),
        actual: args.actual,
        reduce: args.reduce,
        alpha: args.alpha,
        hierarchical: args.hierarchical,
    })?;
    let surfaces: Vec<&dyn ResponseSurface> = targets
        .iter()
        .map(|t| {
            let model = fitted
                .models
                .iter()
                .find(|m| m.response == t.name)
                .expect("every target was checked against the responses");
            model.final_model() as &dyn ResponseSurface
        })
        .collect();
    let goals: Vec<ResponseGoal> = targets
        .iter()
        .map(|t| ResponseGoal {
            name: t.name.clone(),
            goal: Goal::target_within(t.value, t.tolerance),
            importance: 1.0,
        })
        .collect();
    let k = fitted.display_names.len();
    let bounds = SearchBox::coded(k);
    let optimum = maximise_desirability(
        &surfaces,
        &goals,
        &bounds,
        &OptimizerOptions {
            seed: args.seed,
            ..OptimizerOptions::default()
        },
    )?;
    let feasible = feasible_set(
        &surfaces,
        &targets,
        &fitted.display_names,
        &bounds,
        &FeasibleOptions {
            samples: args.samples,
            seed: args.seed,
            ..FeasibleOptions::default()
        },
    )?;
    let to_actual = |d: usize, coded: f64| {
        fitted
            .factors
            .as_ref()
            .map(|factors| factors[d].to_actual(coded))
    };

    if args.json {
        #[derive(Serialize)]
        struct ExtentReport<'a> {
            #[serde(flatten)]
            extent: &'a FactorExtent,
            actual_min: Option<f64>,
            actual_max: Option<f64>,
        }
        #[derive(Serialize)]
        struct Report<'a> {
            factors: &'a [String],
            targets: &'a [TargetBand],
            optimum: &'a Optimum,
            optimum_actual: Option<Vec<f64>>,
            feasible_points: usize,
            feasible_tried: usize,
            feasible_extents: Vec<ExtentReport<'a>>,
        }
        let report = Report {
            factors: &fitted.display_names,
            targets: &targets,
            optimum: &optimum,
            optimum_actual: fitted.factors.as_ref().map(|_| {
                (0..k)
                    .filter_map(|d| to_actual(d, optimum.coded[d]))
                    .collect()
            }),
            feasible_points: feasible.points.len(),
            feasible_tried: feasible.tried,
            feasible_extents: feasible
                .extents
                .iter()
                .enumerate()
                .map(|(d, extent)| ExtentReport {
                    extent,
                    actual_min: to_actual(d, extent.coded_min),
                    actual_max: to_actual(d, extent.coded_max),
                })
                .collect(),
        };
        return serde_json::to_string_pretty(&report)
            .map_err(|e| format!("cannot write JSON: {e}"));
    }

    let mut out = String::new();
    let _ = writeln!(
        out,
        "Surfaces fitted to {} ({} reduction, α = {}):",
        args.data.display(),
        reduction_name(args.reduce),
        args.alpha
    );
    for model in &fitted.models {
        let final_model = model.final_model();
        let _ = writeln!(
            out,
            "  {}: {} terms, R² = {:.4}",
            model.response,
            final_model.coefficients.len(),
            final_model.summary.r_squared
        );
    }
    let _ = writeln!(
        out,
        "\nOptimum (overall desirability D = {:.4}):",
        optimum.overall
    );
    for d in 0..k {
        let actual = to_actual(d, optimum.coded[d]).map_or(String::new(), |a| {
            let unit = fitted.factors.as_ref().map_or("", |f| f[d].unit.as_str());
            format!("  actual {a:.4} {unit}")
        });
        let _ = writeln!(
            out,
            "  {:<6} coded {:>8.4}{actual}",
            fitted.display_names[d], optimum.coded[d]
        );
    }
    for ((target, predicted), d) in targets
        .iter()
        .zip(&optimum.responses)
        .zip(&optimum.desirabilities)
    {
        let _ = writeln!(
            out,
            "  {} predicted {predicted:.4} (target {} ± {}, d = {d:.4})",
            target.name, target.value, target.tolerance
        );
    }
    let _ = writeln!(
        out,
        "\nFeasible set: {} of {} start points reach every target band.",
        feasible.points.len(),
        feasible.tried
    );
    for (d, extent) in feasible.extents.iter().enumerate() {
        if feasible.points.is_empty() {
            break;
        }
        let actual = match (
            to_actual(d, extent.coded_min),
            to_actual(d, extent.coded_max),
        ) {
            (Some(low), Some(high)) => format!(", actual {low:.4} … {high:.4}"),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "  {:<6} coded {:>7.3} … {:>7.3}{actual}, {:>3.0} % of the box: {}",
            extent.factor,
            extent.coded_min,
            extent.coded_max,
            100.0 * extent.coverage,
            extent.determination
        );
    }
    if feasible.points.is_empty() {
        let _ = writeln!(
            out,
            "  No factor combination in the design box meets every target within tolerance."
        );
    } else if targets.len() < k {
        let _ = writeln!(
            out,
            "\n{} targets for {k} factors: the optimum above is one member of this set; \
             factors reported as not determined can take almost any value in the box.",
            targets.len()
        );
    }
    if let Some(note) = &fitted.coding_note {
        let _ = writeln!(out, "\n{note}");
    }
    Ok(out)
}

fn parse_factor_spec(text: &str) -> Result<Factor, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let bad = |why: &str| format!("--factor `{text}`: {why}; expected NAME:LOW:HIGH[:MID[:UNIT]]");
    if !(3..=5).contains(&parts.len()) {
        return Err(bad("wrong number of fields"));
    }
    let number = |field: &str, what: &str| {
        field
            .trim()
            .parse::<f64>()
            .map_err(|_| bad(&format!("{what} `{field}` is not a number")))
    };
    let mut factor = Factor::new(
        parts[0].trim(),
        number(parts[1], "LOW")?,
        number(parts[2], "HIGH")?,
    );
    if let Some(mid) = parts.get(3).filter(|m| !m.trim().is_empty()) {
        factor = factor.with_mid(number(mid, "MID")?);
    }
    if let Some(unit) = parts.get(4) {
        factor = factor.with_unit(unit.trim());
    }
    if factor.name.is_empty() {
        return Err(bad("empty NAME"));
    }
    factor.validate().map_err(|e| bad(&e.to_string()))?;
    Ok(factor)
}

fn read_design_file(path: &Path) -> Result<DesignFile, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Builds the design that `doe` would write.
pub fn build_design(args: &DoeArgs) -> Result<Design, String> {
    let file = match &args.config {
        Some(path) => Some(read_design_file(path)?),
        None => None,
    };
    let source = args
        .config
        .as_ref()
        .map_or("command line".to_string(), |p| p.display().to_string());
    let mut factors: Vec<Factor> = match &file {
        Some(file) => file
            .factor
            .iter()
            .map(|entry| {
                let factor = Factor {
                    name: entry.name.clone(),
                    low: entry.low,
                    high: entry.high,
                    mid: entry.mid,
                    unit: entry.unit.clone(),
                };
                factor
                    .validate()
                    .map(|_| factor)
                    .map_err(|e| format!("{source}: {e}"))
            })
            .collect::<Result<_, _>>()?,
        None => Vec::new(),
    };
    if !args.factors.is_empty() {
        // Factors on the command line replace those of the file.
        factors = args
            .factors
            .iter()
            .map(|s| parse_factor_spec(s))
            .collect::<Result<_, _>>()?;
    }
    if factors.is_empty() {
        return Err(format!(
            "{source}: no factors (give --factor NAME:LOW:HIGH or [[factor]] tables)"
        ));
    }
    let pick = |cli: Option<usize>, from_file: Option<usize>| cli.or(from_file);
    let design = args
        .design
        .or(file.as_ref().and_then(|f| f.design))
        .unwrap_or(DesignChoice::BoxBehnken);
    let centre_points = pick(
        args.centre_points,
        file.as_ref().and_then(|f| f.centre_points),
    )
    .unwrap_or(5);
    let result = match design {
        DesignChoice::BoxBehnken => box_behnken(&factors, centre_points),
        DesignChoice::Ccd => {
            let alpha = match args
                .alpha
                .or(file.as_ref().and_then(|f| f.alpha))
                .unwrap_or(AlphaChoice::FaceCentred)
            {
                AlphaChoice::FaceCentred => CcdAlpha::FaceCentred,
                AlphaChoice::Rotatable => CcdAlpha::Rotatable,
            };
            central_composite(&factors, alpha, centre_points)
        }
        DesignChoice::Factorial => {
            let levels = pick(args.levels, file.as_ref().and_then(|f| f.levels)).unwrap_or(3);
            full_factorial(&factors, &vec![levels; factors.len()])
        }
        DesignChoice::Lhs => {
            let runs = pick(args.runs, file.as_ref().and_then(|f| f.runs))
                .ok_or_else(|| format!("{source}: a Latin hypercube needs `runs`"))?;
            let seed = args
                .seed
                .or(file.as_ref().and_then(|f| f.seed))
                .unwrap_or(1);
            latin_hypercube(&factors, runs, seed)
        }
    };
    result.map_err(|e| format!("{source}: {e}"))
}

/// Runs `doe`: writes the design CSV to `--out` and returns a one-line summary, or
/// returns the CSV itself when no output file is given.
pub fn run_doe(args: &DoeArgs) -> Result<String, String> {
    let design = build_design(args)?;
    match &args.out {
        Some(path) => {
            design.save_csv(path)?;
            Ok(format!(
                "wrote {} runs of {} factors to {}\n",
                design.len(),
                design.factors.len(),
                path.display()
            ))
        }
        None => Ok(design.to_csv_string()),
    }
}

/// Arguments of `calibrate`: the whole calibration from one file.
#[derive(Debug, Clone, Args)]
pub struct CalibrateArgs {
    /// Calibration file (TOML): base scenario, factors, targets, design or direct optimiser.
    pub calibration: PathBuf,
    /// Output directory of the calibration (default `out/<calibration name>`); runs already in it are not re-run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// DEM runs at a time (default: cores / threads per run).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Worker threads of each run (default 1).
    #[arg(long)]
    pub threads_per_run: Option<usize>,
    /// Check the file and list the runs (with their cache state) without running any.
    #[arg(long)]
    pub plan: bool,
}

/// Runs `calibrate` with the DEM and returns the summary (or, with `--plan`, the run list);
/// `control` is handed to every run (an interrupt ends the batch, keeping what finished).
pub fn run_calibrate(
    args: &CalibrateArgs,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    for (flag, value) in [
        ("--jobs", args.jobs),
        ("--threads-per-run", args.threads_per_run),
    ] {
        if value == Some(0) {
            return Err(format!("{flag}: expected at least 1").into());
        }
    }
    if args.plan {
        return Ok(super::flow::plan(&args.calibration, args.out.as_deref())?);
    }
    let outcome = super::flow::run_calibration(
        &args.calibration,
        &super::flow::CalibrateOptions {
            out: args.out.clone(),
            jobs: args.jobs,
            threads_per_run: args.threads_per_run,
            progress,
            control: control.clone(),
        },
        &crate::batch::runner::dem_executor,
    )
    .map_err(|e| {
        if control.interrupted() {
            RunError::BatchInterrupted(e)
        } else {
            RunError::Failed(e)
        }
    })?;
    Ok(outcome.summary)
}
