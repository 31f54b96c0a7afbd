//! The calibration file: which scenario to run, the factors (name, range, unit and the path
//! each one overrides), the targets, the design or the direct optimiser, and how replicates
//! are made to differ. [`CalibrationPlan::load`] reads and checks it completely before any run starts:
//! unknown keys are errors naming the file and the key, every factor's path is tried at its
//! low, middle and high level, and every design point is resolved.
//!
//! ```toml
//! name = "pot-soil-bbd"
//! scenario = "drop-350mm.toml"     # relative to this file
//! method = "rsm"                   # or "nelder_mead"
//!
//! [fixed]                          # settings of every run (any scenario or model key)
//! "output.frame_interval" = 0.0
//!
//! [design]
//! kind = "box_behnken"             # central_composite, factorial, latin_hypercube
//! centre_points = 5
//!
//! [[factor]]
//! name = "A"
//! label = "pot–soil restitution"
//! target = "interaction.pot/soil.restitution"
//! low = 0.26
//! mid = 0.37                       # optional: unequal spacing
//! high = 0.48
//!
//! [[target]]
//! response = "impact_force_sensor_n"
//! value = 7.87
//! tolerance = 0.4                  # default 5 % of |value|
//! ```
//!
//! ## Replicates
//! A deterministic DEM repeated at the same point returns the same numbers, which would give
//! zero pure error and no lack-of-fit test. Runs at the same design point are therefore told
//! apart by seeds: the r-th repetition of a point (r = 0, 1, …, in run order) adds r to every
//! path of `[replicates] seeds`, by default the seeds of the scenario's kind
//! ([`crate::batch::replicates`]: for a drop `drop.pot.seed`, another packing of the pot, and
//! `drop.film.seed`, another phase of the pressure film's frame clock; for a settle the
//! scenario's `seed`). A seed absent from the scenario counts as 0. Adding `drop.soil.seed`
//! also gives each replicate its own soil bed (built once per seed).

use serde::Deserialize;
use std::path::{Path, PathBuf};

use super::design::{
    box_behnken, central_composite, full_factorial, latin_hypercube, CcdAlpha, Design, Factor,
};
use super::rsm::Reduction;
use crate::batch::overrides::{BaseScenario, Override, ResolvedScenario, TargetPath};
use crate::batch::replicates::ReplicateSeeds;
use crate::batch::settings::plan_base;
pub use crate::batch::settings::BatchSpec;

/// How the study looks for the parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Design → DEM runs → response surfaces → desirability optimum → verification run.
    #[default]
    Rsm,
    /// Nelder–Mead on the DEM itself, without a surrogate.
    NelderMead,
}

/// Design families.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignKindSpec {
    /// Box–Behnken (k ≥ 3).
    #[default]
    BoxBehnken,
    /// Central composite.
    CentralComposite,
    /// Full factorial.
    Factorial,
    /// Latin hypercube.
    LatinHypercube,
}

/// Axial distance of a central composite design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AxialSpec {
    /// α = 1.
    #[default]
    FaceCentred,
    /// α = (2^k)^{1/4}.
    Rotatable,
}

/// Model reduction of the fitted surfaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReductionSpec {
    /// Keep the full quadratic.
    None,
    /// Drop every term with p > α in the full model, refit once (the study's way).
    #[default]
    OneShot,
    /// Backward elimination.
    Backward,
}

impl From<ReductionSpec> for Reduction {
    fn from(r: ReductionSpec) -> Self {
        match r {
            ReductionSpec::None => Reduction::None,
            ReductionSpec::OneShot => Reduction::OneShot,
            ReductionSpec::Backward => Reduction::Backward,
        }
    }
}

/// The `[design]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// Family.
    #[serde(default)]
    pub kind: DesignKindSpec,
    /// Centre runs of Box–Behnken and central composite designs.
    #[serde(default = "default_centres")]
    pub centre_points: usize,
    /// Axial distance of a central composite design.
    #[serde(default)]
    pub alpha: AxialSpec,
    /// Levels per factor of a full factorial.
    #[serde(default = "default_levels")]
    pub levels: usize,
    /// Runs of a Latin hypercube.
    pub runs: Option<usize>,
    /// Seed of a Latin hypercube.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_centres() -> usize {
    5
}
fn default_levels() -> usize {
    3
}
fn default_seed() -> u64 {
    1
}

impl Default for DesignSpec {
    fn default() -> Self {
        Self {
            kind: DesignKindSpec::default(),
            centre_points: default_centres(),
            alpha: AxialSpec::default(),
            levels: default_levels(),
            runs: None,
            seed: default_seed(),
        }
    }
}

/// One `[[factor]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FactorSpec {
    /// Short name (ANOVA labels such as A, AB, A²).
    pub name: String,
    /// What it is, for the report.
    #[serde(default)]
    pub label: String,
    /// The path it overrides.
    pub target: String,
    /// Further paths set to the same value (a yield stress in tension and in shear).
    #[serde(default)]
    pub also: Vec<String>,
    /// Actual value at coded −1.
    pub low: f64,
    /// Actual value at coded 0 when not the centre of the range.
    pub mid: Option<f64>,
    /// Actual value at coded +1.
    pub high: f64,
    /// Unit.
    #[serde(default)]
    pub unit: String,
}

/// One `[[target]]`: a measured value a response should reproduce.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Observable of the run summary.
    pub response: String,
    /// Measured value.
    pub value: f64,
    /// Half-width of the accepted band (desirability and feasible set); default 5 % of |value|.
    pub tolerance: Option<f64>,
    /// Importance in the desirability and weight in the direct optimiser's objective.
    #[serde(default = "default_weight")]
    pub weight: f64,
}

fn default_weight() -> f64 {
    1.0
}

impl TargetSpec {
    /// The tolerance, explicit or 5 % of |value|.
    pub fn band(&self) -> f64 {
        self.tolerance.unwrap_or(0.05 * self.value.abs())
    }

    /// The scale of relative errors: |value|, or the tolerance for a zero target.
    pub fn scale(&self) -> f64 {
        if self.value != 0.0 {
            self.value.abs()
        } else {
            self.band()
        }
    }
}

/// The `[analysis]` table (response surfaces and desirability).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Significance level of the model reduction.
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// Model reduction.
    #[serde(default)]
    pub reduction: ReductionSpec,
    /// Keep the parents of retained interactions and squares.
    #[serde(default)]
    pub hierarchical: bool,
    /// Seed of the optimiser's screen and of the feasible-set sample.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Start points of the feasible-set sample.
    #[serde(default = "default_samples")]
    pub feasible_samples: usize,
}

fn default_alpha() -> f64 {
    0.05
}
fn default_samples() -> usize {
    2000
}

impl Default for AnalysisSpec {
    fn default() -> Self {
        Self {
            alpha: default_alpha(),
            reduction: ReductionSpec::default(),
            hierarchical: false,
            seed: default_seed(),
            feasible_samples: default_samples(),
        }
    }
}

/// The `[replicates]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplicateSpec {
    /// Integer paths to which the replicate index is added (default by kind, see the module
    /// docs).
    pub seeds: Option<Vec<String>>,
}

/// The `[nelder_mead]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NelderMeadSpec {
    /// Most DEM runs.
    #[serde(default = "default_budget")]
    pub budget: usize,
    /// Start point in coded units (default the centre).
    pub start: Option<Vec<f64>>,
    /// Initial simplex edge as a fraction of the box width.
    #[serde(default = "default_step")]
    pub initial_step: f64,
    /// Stop when the simplex is smaller than this (coded units) …
    #[serde(default = "default_x_tolerance")]
    pub x_tolerance: f64,
    /// … and its objective values differ by less than this.
    #[serde(default = "default_f_tolerance")]
    pub f_tolerance: f64,
}

fn default_budget() -> usize {
    40
}
fn default_step() -> f64 {
    0.25
}
fn default_x_tolerance() -> f64 {
    0.02
}
fn default_f_tolerance() -> f64 {
    1e-4
}

impl Default for NelderMeadSpec {
    fn default() -> Self {
        Self {
            budget: default_budget(),
            start: None,
            initial_step: default_step(),
            x_tolerance: default_x_tolerance(),
            f_tolerance: default_f_tolerance(),
        }
    }
}

/// The `[verification]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerificationSpec {
    /// Run the DEM at the optimum found on the surfaces.
    #[serde(default = "default_true")]
    pub run: bool,
}

fn default_true() -> bool {
    true
}

impl Default for VerificationSpec {
    fn default() -> Self {
        Self { run: true }
    }
}

/// A calibration file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSpec {
    /// Name of the study (default: the file stem).
    pub name: Option<String>,
    /// Base scenario, relative to the calibration file.
    pub scenario: String,
    /// Surrogate (rsm) or direct (nelder_mead).
    #[serde(default)]
    pub method: Method,
    /// Settings of every run: path = value.
    #[serde(default)]
    pub fixed: toml::Table,
    /// Factors.
    #[serde(rename = "factor")]
    pub factors: Vec<FactorSpec>,
    /// Targets.
    #[serde(rename = "target")]
    pub targets: Vec<TargetSpec>,
    /// Measured values kept out of the fit: their observables are fitted and reported like
    /// any response, and predicted at the optimum and by its verification run beside the
    /// measured value (what a calibration must predict, not fit).
    #[serde(default, rename = "held_out")]
    pub held_out: Vec<TargetSpec>,
    /// Further observables to fit and report (not aimed at).
    #[serde(default)]
    pub responses: Vec<String>,
    /// The design (method = "rsm").
    #[serde(default)]
    pub design: DesignSpec,
    /// Response surfaces and desirability.
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// How replicates differ.
    #[serde(default)]
    pub replicates: ReplicateSpec,
    /// Parallel runs.
    #[serde(default)]
    pub batch: BatchSpec,
    /// The direct optimiser (method = "nelder_mead").
    #[serde(default)]
    pub nelder_mead: NelderMeadSpec,
    /// The verification run.
    #[serde(default)]
    pub verification: VerificationSpec,
}

/// A factor with the path it overrides.
#[derive(Debug, Clone)]
pub struct StudyFactor {
    /// Range and coding.
    pub factor: Factor,
    /// Description.
    pub label: String,
    /// Overridden path.
    pub path: TargetPath,
    /// Further paths given the same value.
    pub also: Vec<TargetPath>,
}

impl StudyFactor {
    /// Every path the factor sets, its own first.
    pub fn paths(&self) -> impl Iterator<Item = &TargetPath> {
        std::iter::once(&self.path).chain(&self.also)
    }

    /// The overrides that put the factor at `value`.
    pub fn overrides(&self, value: f64) -> impl Iterator<Item = Override> + '_ {
        self.paths()
            .map(move |p| Override::number(p.clone(), value))
    }

    /// Its paths as the report names them (`a` or `a` + `b`).
    pub fn paths_text(&self) -> String {
        self.paths()
            .map(|p| format!("`{p}`"))
            .collect::<Vec<_>>()
            .join(" + ")
    }
}

/// A loaded, checked calibration.
#[derive(Debug, Clone)]
pub struct CalibrationPlan {
    /// The calibration file.
    pub origin: String,
    /// Name of the study.
    pub name: String,
    /// The file as written.
    pub spec: CalibrationSpec,
    /// The base scenario with the fixed settings applied.
    pub base: BaseScenario,
    /// The base scenario's file.
    pub scenario_path: PathBuf,
    /// Factors.
    pub factors: Vec<StudyFactor>,
    /// Paths that replicates add their index to, with their base values.
    pub replicate_seeds: ReplicateSeeds,
    /// Responses fitted: the targets' first, then the extra ones.
    pub responses: Vec<String>,
}

/// One run the study asks for.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// Label in results.csv ("1", "2", …, "verify").
    pub label: String,
    /// Coded factor values.
    pub coded: Vec<f64>,
    /// Actual factor values.
    pub actual: Vec<f64>,
    /// Replicate index.
    pub replicate: usize,
    /// The overrides, for the record.
    pub overrides: Vec<Override>,
    /// The resolved scenario.
    pub resolved: ResolvedScenario,
}

impl CalibrationPlan {
    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read calibration file: {e}", path.display()))?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "calibration".into());
        Self::from_str(&text, &path.display().to_string(), &base_dir, &stem)
    }

    /// Parses calibration text; `origin` names it in messages, `base_dir` resolves the
    /// scenario path, `default_name` is used when the file has no `name`.
    pub fn from_str(
        text: &str,
        origin: &str,
        base_dir: &Path,
        default_name: &str,
    ) -> Result<Self, String> {
        let spec: CalibrationSpec = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let err = |key: &str, msg: String| format!("{origin}: key '{key}': {msg}");
        let (scenario_path, base) =
            plan_base(origin, base_dir, &spec.scenario, &spec.fixed, &spec.batch)?;

        if spec.factors.is_empty() {
            return Err(err(
                "factor",
                "no [[factor]] tables; expected at least one".into(),
            ));
        }
        if spec.targets.is_empty() {
            return Err(err(
                "target",
                "no [[target]] tables; expected at least one".into(),
            ));
        }
        let mut factors = Vec::new();
        for (k, f) in spec.factors.iter().enumerate() {
            let at = format!("factor[{k}] (\"{}\")", f.name);
            if f.name.trim().is_empty() {
                return Err(err(&format!("factor[{k}].name"), "expected a name".into()));
            }
            if spec.factors[..k].iter().any(|g| g.name == f.name) {
                return Err(err(
                    &format!("factor[{k}].name"),
                    format!("\"{}\" is used twice; expected distinct names", f.name),
                ));
            }
            let mut factor = Factor::new(f.name.clone(), f.low, f.high).with_unit(f.unit.clone());
            factor.mid = f.mid;
            factor
                .validate()
                .map_err(|e| err(&format!("factor[{k}]"), e.to_string()))?;
            let path =
                TargetPath::parse(&f.target).map_err(|e| err(&format!("factor[{k}].target"), e))?;
            let mut also = Vec::with_capacity(f.also.len());
            for (j, text) in f.also.iter().enumerate() {
                also.push(
                    TargetPath::parse(text)
                        .map_err(|e| err(&format!("factor[{k}].also[{j}]"), e))?,
                );
            }
            let mut seen: Vec<&str> = factors
                .iter()
                .flat_map(StudyFactor::paths)
                .map(TargetPath::as_str)
                .collect();
            let own = std::iter::once(("target".to_string(), &path)).chain(
                also.iter()
                    .enumerate()
                    .map(|(j, p)| (format!("also[{j}]"), p)),
            );
            for (key, p) in own {
                if seen.contains(&p.as_str()) {
                    return Err(err(
                        &format!("factor[{k}].{key}"),
                        format!("\"{p}\" is set by another factor too, or twice by this one"),
                    ));
                }
                seen.push(p.as_str());
            }
            let study_factor = StudyFactor {
                factor,
                label: f.label.clone(),
                path,
                also,
            };
            // Try the paths at each level on their own, so a bad path or range names its
            // factor.
            for (level, value) in [
                ("low", f.low),
                ("mid", study_factor.factor.centre()),
                ("high", f.high),
            ] {
                let overrides: Vec<Override> = study_factor.overrides(value).collect();
                base.resolve(&overrides).map_err(|e| {
                    format!(
                        "{origin}: {at}: target {} at its {level} level {value}: {}",
                        study_factor.paths_text(),
                        e
                    )
                })?;
            }
            factors.push(study_factor);
        }

        for (k, t) in spec.targets.iter().enumerate() {
            if t.response.trim().is_empty() || !t.value.is_finite() {
                return Err(err(
                    &format!("target[{k}]"),
                    "expected a response name and a finite value".into(),
                ));
            }
            if !(t.band() > 0.0 && t.band().is_finite()) {
                return Err(err(
                    &format!("target[{k}].tolerance"),
                    format!(
                        "found {}, expected a value > 0 (give one when the target is 0)",
                        t.band()
                    ),
                ));
            }
            if !(t.weight > 0.0 && t.weight.is_finite()) {
                return Err(err(
                    &format!("target[{k}].weight"),
                    format!("found {}, expected a value > 0", t.weight),
                ));
            }
        }
        for (k, t) in spec.held_out.iter().enumerate() {
            if t.response.trim().is_empty() || !t.value.is_finite() {
                return Err(err(
                    &format!("held_out[{k}]"),
                    "expected a response name and a finite value".into(),
                ));
            }
            if spec.targets.iter().any(|g| g.response == t.response) {
                return Err(err(
                    &format!("held_out[{k}].response"),
                    format!(
                        "\"{}\" is a target too; a held-out value must be kept out of the fit",
                        t.response
                    ),
                ));
            }
        }
        let mut responses: Vec<String> = Vec::new();
        for r in spec
            .targets
            .iter()
            .chain(&spec.held_out)
            .map(|t| &t.response)
            .chain(&spec.responses)
        {
            if !responses.contains(r) {
                responses.push(r.clone());
            }
        }
        let a = &spec.analysis;
        if !(a.alpha > 0.0 && a.alpha < 1.0) {
            return Err(err(
                "analysis.alpha",
                format!("found {}, expected a value in (0, 1)", a.alpha),
            ));
        }

        let factor_paths: Vec<&TargetPath> = factors.iter().flat_map(StudyFactor::paths).collect();
        let replicate_seeds = ReplicateSeeds::check(
            &base,
            spec.replicates.seeds.as_deref(),
            &factor_paths,
            origin,
            "replicates.seeds",
        )?;

        let nm = &spec.nelder_mead;
        if spec.method == Method::NelderMead {
            if nm.budget < factors.len() + 2 {
                return Err(err(
                    "nelder_mead.budget",
                    format!(
                        "found {}, expected at least {} (the first simplex and one step)",
                        nm.budget,
                        factors.len() + 2
                    ),
                ));
            }
            if let Some(start) = &nm.start {
                if start.len() != factors.len() || start.iter().any(|x| !(-1.0..=1.0).contains(x)) {
                    return Err(err(
                        "nelder_mead.start",
                        format!(
                            "expected {} coded values in [−1, 1], found {start:?}",
                            factors.len()
                        ),
                    ));
                }
            }
            if !(nm.initial_step > 0.0 && nm.initial_step <= 1.0) {
                return Err(err(
                    "nelder_mead.initial_step",
                    format!("found {}, expected a value in (0, 1]", nm.initial_step),
                ));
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
            replicate_seeds,
            responses,
        })
    }

    /// The bare factors (ranges and coding).
    pub fn design_factors(&self) -> Vec<Factor> {
        self.factors.iter().map(|f| f.factor.clone()).collect()
    }

    /// The design the file asks for.
    pub fn design(&self) -> Result<Design, String> {
        let factors = self.design_factors();
        let d = &self.spec.design;
        let result = match d.kind {
            DesignKindSpec::BoxBehnken => box_behnken(&factors, d.centre_points),
            DesignKindSpec::CentralComposite => central_composite(
                &factors,
                match d.alpha {
                    AxialSpec::FaceCentred => CcdAlpha::FaceCentred,
                    AxialSpec::Rotatable => CcdAlpha::Rotatable,
                },
                d.centre_points,
            ),
            DesignKindSpec::Factorial => full_factorial(&factors, &vec![d.levels; factors.len()]),
            DesignKindSpec::LatinHypercube => {
                let runs = d.runs.ok_or_else(|| {
                    format!(
                        "{}: key 'design.runs': missing; a Latin hypercube needs it",
                        self.origin
                    )
                })?;
                latin_hypercube(&factors, runs, d.seed)
            }
        };
        result.map_err(|e| format!("{}: [design]: {e}", self.origin))
    }

    /// Resolves the run at coded point `coded` with replicate index `replicate`.
    pub fn plan(&self, label: &str, coded: &[f64], replicate: usize) -> Result<PlannedRun, String> {
        let actual: Vec<f64> = coded
            .iter()
            .zip(&self.factors)
            .map(|(x, f)| f.factor.to_actual(*x))
            .collect();
        let mut overrides: Vec<Override> = self
            .factors
            .iter()
            .zip(&actual)
            .flat_map(|(f, v)| f.overrides(*v))
            .collect();
        overrides.extend(self.replicate_seeds.overrides(replicate));
        let resolved = self
            .base
            .resolve(&overrides)
            .map_err(|e| format!("{}: run {label} (coded {coded:?}): {}", self.origin, e))?;
        Ok(PlannedRun {
            label: label.to_string(),
            coded: coded.to_vec(),
            actual,
            replicate,
            overrides,
            resolved,
        })
    }

    /// Every run of the design, in run order; repeated points get replicate indices 0, 1, ….
    pub fn plan_design(&self, design: &Design) -> Result<Vec<PlannedRun>, String> {
        let mut seen: Vec<(Vec<u64>, usize)> = Vec::new();
        design
            .points
            .iter()
            .map(|p| {
                let key: Vec<u64> = p.coded.iter().map(|x| x.to_bits()).collect();
                let replicate = match seen.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, count)) => {
                        *count += 1;
                        *count - 1
                    }
                    None => {
                        seen.push((key, 1));
                        0
                    }
                };
                self.plan(&p.run.to_string(), &p.coded, replicate)
            })
            .collect()
    }

    /// The directory results go to: `out` or `out/<name>`.
    pub fn default_out_dir(&self) -> PathBuf {
        PathBuf::from("out").join(&self.name)
    }
}
