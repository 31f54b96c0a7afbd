//! Response-surface models: least-squares fit of polynomial terms in coded factors and
//! the analysis of variance that standard DOE software (Design-Expert) prints.
//!
//! Sums of squares of individual terms are partial (type III): the increase of the
//! residual sum of squares when that one term is removed from the model, computed as
//! b_j² / [(XᵀX)⁻¹]_jj. Lack of fit is tested against pure error from replicated design
//! points. Models can be reduced by backward elimination or by the one-shot reduction
//! (drop every term whose p-value in the full model exceeds α, refit once).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};
use std::collections::HashMap;
use std::fmt::{self, Write as _};

/// One polynomial term in coded factors (indices into the factor list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Term {
    /// Constant.
    Intercept,
    /// x_i.
    Linear(usize),
    /// x_i · x_j with i < j.
    Interaction(usize, usize),
    /// x_i².
    Square(usize),
}

impl Term {
    /// Value of the term at coded point `x`.
    pub fn value(&self, x: &[f64]) -> f64 {
        match *self {
            Term::Intercept => 1.0,
            Term::Linear(i) => x[i],
            Term::Interaction(i, j) => x[i] * x[j],
            Term::Square(i) => x[i] * x[i],
        }
    }

    /// Label in the style of DOE software: `A`, `AB`, `A²` for one-letter names,
    /// `name1·name2` and `name²` otherwise.
    pub fn label(&self, names: &[String]) -> String {
        let short = names.iter().all(|n| n.chars().count() == 1);
        let joiner = if short { "" } else { "·" };
        match *self {
            Term::Intercept => "Intercept".to_string(),
            Term::Linear(i) => names[i].clone(),
            Term::Interaction(i, j) => format!("{}{joiner}{}", names[i], names[j]),
            Term::Square(i) => format!("{}²", names[i]),
        }
    }

    /// The lower-order terms a hierarchical model must keep when it keeps this one.
    pub fn parents(&self) -> Vec<Term> {
        match *self {
            Term::Intercept | Term::Linear(_) => Vec::new(),
            Term::Interaction(i, j) => vec![Term::Linear(i), Term::Linear(j)],
            Term::Square(i) => vec![Term::Linear(i)],
        }
    }

    /// Position in the standard order: intercept, linear, interactions, squares.
    fn sort_key(&self, k: usize) -> (usize, usize, usize) {
        match *self {
            Term::Intercept => (0, 0, 0),
            Term::Linear(i) => (1, i, 0),
            Term::Interaction(i, j) => (2, i, j),
            Term::Square(i) => (3 + k, i, 0),
        }
    }
}

/// The full quadratic model in k factors: 1 + k + k(k−1)/2 + k terms, in the order
/// intercept, A, B, …, AB, AC, …, A², B², ….
pub fn full_quadratic_terms(k: usize) -> Vec<Term> {
    let mut terms = vec![Term::Intercept];
    terms.extend((0..k).map(Term::Linear));
    for i in 0..k {
        for j in i + 1..k {
            terms.push(Term::Interaction(i, j));
        }
    }
    terms.extend((0..k).map(Term::Square));
    terms
}

/// Errors from fitting a response surface.
#[derive(Debug, Clone, PartialEq)]
pub enum RsmError {
    /// Inputs of inconsistent sizes or non-finite values.
    InvalidInput(String),
    /// Fewer runs than model terms.
    TooFewRuns {
        /// Runs available.
        runs: usize,
        /// Terms in the model.
        terms: usize,
    },
    /// A term is a linear combination of earlier terms in this design.
    Aliased(String),
}

impl fmt::Display for RsmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RsmError::InvalidInput(message) => write!(f, "{message}"),
            RsmError::TooFewRuns { runs, terms } => {
                write!(f, "{runs} runs cannot estimate a model with {terms} terms")
            }
            RsmError::Aliased(term) => write!(
                f,
                "term {term} is aliased with other terms: the design cannot estimate it"
            ),
        }
    }
}

impl std::error::Error for RsmError {}

/// One line of the ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnovaRow {
    /// Source of variation (term label, "Model", "Residual", …).
    pub source: String,
    /// Sum of squares.
    pub sum_of_squares: f64,
    /// Degrees of freedom.
    pub df: usize,
    /// Mean square, SS / df (0 when df = 0).
    pub mean_square: f64,
    /// F-value, when it is defined.
    pub f_value: Option<f64>,
    /// p-value Pr(F_{df, df_den} > F), when it is defined.
    pub p_value: Option<f64>,
}

impl AnovaRow {
    fn new(source: &str, sum_of_squares: f64, df: usize) -> Self {
        Self {
            source: source.to_string(),
            sum_of_squares,
            df,
            mean_square: if df > 0 {
                sum_of_squares / df as f64
            } else {
                0.0
            },
            f_value: None,
            p_value: None,
        }
    }

    /// Fills F and p against a denominator mean square with `df_den` degrees of freedom.
    fn test_against(mut self, denominator_ms: f64, df_den: usize) -> Self {
        if self.df > 0 && df_den > 0 && denominator_ms > 0.0 {
            let f_value = self.mean_square / denominator_ms;
            self.f_value = Some(f_value);
            self.p_value = f_upper_tail(f_value, self.df as f64, df_den as f64);
        }
        self
    }
}

/// Pr(F > f) for the F distribution with (d1, d2) degrees of freedom.
pub fn f_upper_tail(f_value: f64, d1: f64, d2: f64) -> Option<f64> {
    let distribution = FisherSnedecor::new(d1, d2).ok()?;
    if f_value.is_nan() {
        return None;
    }
    Some(distribution.sf(f_value.max(0.0)).clamp(0.0, 1.0))
}

/// The ANOVA table of a fitted model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Anova {
    /// Whole model (all terms except the intercept) against the residual.
    pub model: AnovaRow,
    /// Each term's partial (type III) sum of squares against the residual.
    pub terms: Vec<AnovaRow>,
    /// Residual.
    pub residual: AnovaRow,
    /// Lack of fit against pure error; absent without replicates or spare distinct points.
    pub lack_of_fit: Option<AnovaRow>,
    /// Pure error from replicated design points; absent without replicates.
    pub pure_error: Option<AnovaRow>,
    /// Total sum of squares corrected for the mean.
    pub cor_total: AnovaRow,
}

/// Fit statistics printed under the ANOVA table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitSummary {
    /// Runs.
    pub runs: usize,
    /// Distinct design points.
    pub distinct_points: usize,
    /// √MS_residual.
    pub std_dev: f64,
    /// Mean of the response.
    pub mean: f64,
    /// Coefficient of variation, 100 · std dev / mean.
    pub cv_percent: f64,
    /// R² = 1 − SS_res / SS_tot.
    pub r_squared: f64,
    /// Adjusted R² = 1 − [SS_res/(n−p)] / [SS_tot/(n−1)].
    pub adj_r_squared: Option<f64>,
    /// Predicted R² = 1 − PRESS / SS_tot.
    pub pred_r_squared: Option<f64>,
    /// PRESS = Σ (e_i / (1 − h_ii))².
    pub press: Option<f64>,
    /// Adequate precision (max ŷ − min ŷ) / √(p · MS_res / n); above 4 is wanted.
    pub adeq_precision: Option<f64>,
}

/// One coefficient in coded units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coefficient {
    /// The term.
    pub term: Term,
    /// Its label.
    pub label: String,
    /// Estimate.
    pub estimate: f64,
    /// Standard error √(MS_res · [(XᵀX)⁻¹]_jj).
    pub std_error: Option<f64>,
    /// Lower end of the 95 % confidence interval.
    pub ci_low: Option<f64>,
    /// Upper end of the 95 % confidence interval.
    pub ci_high: Option<f64>,
    /// Variance inflation factor (absent for the intercept).
    pub vif: Option<f64>,
}

/// A coefficient of the model expanded into actual factor units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActualCoefficient {
    /// The term, now a monomial in actual values.
    pub term: Term,
    /// Its label.
    pub label: String,
    /// Coefficient.
    pub value: f64,
}

/// A fitted response surface with its ANOVA.
#[derive(Debug, Clone, Serialize)]
pub struct RsmFit {
    /// Response name.
    pub response: String,
    /// Factor names in column order.
    pub factor_names: Vec<String>,
    /// Coefficients in coded units, intercept first.
    pub coefficients: Vec<Coefficient>,
    /// Analysis of variance.
    pub anova: Anova,
    /// Fit statistics.
    pub summary: FitSummary,
    /// Fitted values ŷ.
    pub fitted: Vec<f64>,
    /// Residuals y − ŷ.
    pub residuals: Vec<f64>,
    /// Leverages h_ii (diagonal of the hat matrix).
    pub leverage: Vec<f64>,
    #[serde(skip)]
    coded_x: Vec<Vec<f64>>,
    #[serde(skip)]
    observed: Vec<f64>,
}

/// How to reduce a full model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Reduction {
    /// Keep every term.
    None,
    /// Drop every term with p > α in the full model, refit once.
    OneShot,
    /// Remove the least significant term, refit, repeat while some p > α.
    Backward,
}

/// One step of backward elimination.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EliminationStep {
    /// Label of the removed term.
    pub removed: String,
    /// Its p-value in the model it was removed from.
    pub p_value: f64,
}

/// Fits `terms` (the intercept is added first if missing) to responses `y` at coded
/// points `x` (one row per run).
pub fn fit(
    response: &str,
    factor_names: &[String],
    x: &[Vec<f64>],
    y: &[f64],
    terms: &[Term],
) -> Result<RsmFit, RsmError> {
    let k = factor_names.len();
    validate_inputs(k, x, y, terms)?;
    let mut model_terms = vec![Term::Intercept];
    for term in terms {
        if !model_terms.contains(term) {
            model_terms.push(*term);
        }
    }
    model_terms.sort_by_key(|t| t.sort_key(k));

    let n = y.len();
    let p = model_terms.len();
    if n < p {
        return Err(RsmError::TooFewRuns { runs: n, terms: p });
    }
    let design = DMatrix::from_fn(n, p, |row, col| model_terms[col].value(&x[row]));
    let observations = DVector::from_column_slice(y);

    let qr = design.clone().qr();
    let r = qr.r();
    let q = qr.q();
    // A (near-)zero pivot means the column lies in the span of the earlier ones.
    for col in 0..p {
        let column_norm = design.column(col).norm();
        if r[(col, col)].abs() <= 1e-9 * column_norm.max(1.0) {
            return Err(RsmError::Aliased(model_terms[col].label(factor_names)));
        }
    }
    let r_inverse = r
        .clone()
        .try_inverse()
        .ok_or_else(|| RsmError::Aliased("(singular design)".to_string()))?;
    let beta = &r_inverse * (q.transpose() * &observations);
    let covariance_unscaled = &r_inverse * r_inverse.transpose();

    let fitted = &design * &beta;
    let residuals = &observations - &fitted;
    let leverage: Vec<f64> = (0..n).map(|i| q.row(i).norm_squared()).collect();

    let mean = y.iter().sum::<f64>() / n as f64;
    let ss_total: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    let ss_residual = residuals.norm_squared();
    let df_residual = n - p;
    let ms_residual = if df_residual > 0 {
        ss_residual / df_residual as f64
    } else {
        0.0
    };

    let term_rows: Vec<AnovaRow> = (1..p)
        .map(|j| {
            let partial_ss = beta[j].powi(2) / covariance_unscaled[(j, j)];
            AnovaRow::new(&model_terms[j].label(factor_names), partial_ss, 1)
                .test_against(ms_residual, df_residual)
        })
        .collect();
    let model_row = AnovaRow::new("Model", (ss_total - ss_residual).max(0.0), p - 1)
        .test_against(ms_residual, df_residual);
    let residual_row = AnovaRow::new("Residual", ss_residual, df_residual);

    let groups = replicate_groups(x);
    let distinct_points = groups.len();
    let ss_pure_error: f64 = groups
        .iter()
        .map(|members| {
            let group_mean = members.iter().map(|&i| y[i]).sum::<f64>() / members.len() as f64;
            members
                .iter()
                .map(|&i| (y[i] - group_mean).powi(2))
                .sum::<f64>()
        })
        .sum();
    let df_pure_error = n - distinct_points;
    let (lack_of_fit, pure_error) = if df_pure_error > 0 {
        let pure_error = AnovaRow::new("Pure Error", ss_pure_error, df_pure_error);
        let df_lack = df_residual.saturating_sub(df_pure_error);
        let lack = (df_lack > 0).then(|| {
            AnovaRow::new(
                "Lack of Fit",
                (ss_residual - ss_pure_error).max(0.0),
                df_lack,
            )
            .test_against(pure_error.mean_square, df_pure_error)
        });
        (lack, Some(pure_error))
    } else {
        (None, None)
    };
    let cor_total = AnovaRow::new("Cor Total", ss_total, n - 1);

    let t_quantile = if df_residual > 0 {
        StudentsT::new(0.0, 1.0, df_residual as f64)
            .ok()
            .map(|t| t.inverse_cdf(0.975))
    } else {
        None
    };
    let coefficients = (0..p)
        .map(|j| {
            let std_error =
                (df_residual > 0).then(|| (ms_residual * covariance_unscaled[(j, j)]).sqrt());
            let half_width = std_error.zip(t_quantile).map(|(se, t)| se * t);
            let vif = (j > 0).then(|| {
                let column = design.column(j);
                let column_mean = column.mean();
                let spread: f64 = column.iter().map(|v| (v - column_mean).powi(2)).sum();
                covariance_unscaled[(j, j)] * spread
            });
            Coefficient {
                term: model_terms[j],
                label: model_terms[j].label(factor_names),
                estimate: beta[j],
                std_error,
                ci_low: half_width.map(|h| beta[j] - h),
                ci_high: half_width.map(|h| beta[j] + h),
                vif,
            }
        })
        .collect();

    let summary = summarise(SummaryInputs {
        n,
        p,
        distinct_points,
        mean,
        ss_total,
        ss_residual,
        ms_residual,
        fitted: fitted.as_slice(),
        residuals: residuals.as_slice(),
        leverage: &leverage,
    });

    Ok(RsmFit {
        response: response.to_string(),
        factor_names: factor_names.to_vec(),
        coefficients,
        anova: Anova {
            model: model_row,
            terms: term_rows,
            residual: residual_row,
            lack_of_fit,
            pure_error,
            cor_total,
        },
        summary,
        fitted: fitted.as_slice().to_vec(),
        residuals: residuals.as_slice().to_vec(),
        leverage,
        coded_x: x.to_vec(),
        observed: y.to_vec(),
    })
}

/// Fits the full quadratic model.
pub fn fit_full_quadratic(
    response: &str,
    factor_names: &[String],
    x: &[Vec<f64>],
    y: &[f64],
) -> Result<RsmFit, RsmError> {
    fit(
        response,
        factor_names,
        x,
        y,
        &full_quadratic_terms(factor_names.len()),
    )
}

fn validate_inputs(k: usize, x: &[Vec<f64>], y: &[f64], terms: &[Term]) -> Result<(), RsmError> {
    if x.len() != y.len() {
        return Err(RsmError::InvalidInput(format!(
            "{} design rows but {} responses",
            x.len(),
            y.len()
        )));
    }
    if let Some(row) = x.iter().position(|r| r.len() != k) {
        return Err(RsmError::InvalidInput(format!(
            "design row {} has {} values, expected {k}",
            row + 1,
            x[row].len()
        )));
    }
    if x.iter().flatten().chain(y).any(|v| !v.is_finite()) {
        return Err(RsmError::InvalidInput(
            "design and responses must be finite numbers".to_string(),
        ));
    }
    let in_range = |i: usize| i < k;
    for term in terms {
        let valid = match *term {
            Term::Intercept => true,
            Term::Linear(i) | Term::Square(i) => in_range(i),
            Term::Interaction(i, j) => i < j && in_range(j),
        };
        if !valid {
            return Err(RsmError::InvalidInput(format!(
                "term {term:?} does not fit {k} factors"
            )));
        }
    }
    Ok(())
}

/// Groups run indices by identical design point (coded values equal to 1e-9).
fn replicate_groups(x: &[Vec<f64>]) -> Vec<Vec<usize>> {
    let mut index_of: HashMap<Vec<i64>, usize> = HashMap::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (run, row) in x.iter().enumerate() {
        let key: Vec<i64> = row.iter().map(|v| (v * 1e9).round() as i64).collect();
        let group = *index_of.entry(key).or_insert_with(|| {
            groups.push(Vec::new());
            groups.len() - 1
        });
        groups[group].push(run);
    }
    groups
}

struct SummaryInputs<'a> {
    n: usize,
    p: usize,
    distinct_points: usize,
    mean: f64,
    ss_total: f64,
    ss_residual: f64,
    ms_residual: f64,
    fitted: &'a [f64],
    residuals: &'a [f64],
    leverage: &'a [f64],
}

fn summarise(inputs: SummaryInputs<'_>) -> FitSummary {
    let SummaryInputs {
        n,
        p,
        distinct_points,
        mean,
        ss_total,
        ss_residual,
        ms_residual,
        fitted,
        residuals,
        leverage,
    } = inputs;
    let df_residual = n - p;
    let std_dev = ms_residual.sqrt();
    let r_squared = if ss_total > 0.0 {
        1.0 - ss_residual / ss_total
    } else {
        1.0
    };
    let adj_r_squared = (df_residual > 0 && ss_total > 0.0 && n > 1)
        .then(|| 1.0 - ms_residual / (ss_total / (n - 1) as f64));
    // PRESS needs every leave-one-out prediction; a leverage of 1 makes one undefined.
    let press = (df_residual > 0 && leverage.iter().all(|h| *h < 1.0 - 1e-10)).then(|| {
        residuals
            .iter()
            .zip(leverage)
            .map(|(e, h)| (e / (1.0 - h)).powi(2))
            .sum::<f64>()
    });
    let pred_r_squared = press
        .filter(|_| ss_total > 0.0)
        .map(|press| 1.0 - press / ss_total);
    let adeq_precision = (df_residual > 0 && ms_residual > 0.0).then(|| {
        let max = fitted.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let min = fitted.iter().cloned().fold(f64::INFINITY, f64::min);
        (max - min) / (p as f64 * ms_residual / n as f64).sqrt()
    });
    FitSummary {
        runs: n,
        distinct_points,
        std_dev,
        mean,
        cv_percent: if mean != 0.0 {
            100.0 * std_dev / mean.abs()
        } else {
            f64::NAN
        },
        r_squared,
        adj_r_squared,
        pred_r_squared,
        press,
        adeq_precision,
    }
}

impl RsmFit {
    /// Model terms, intercept first.
    pub fn terms(&self) -> Vec<Term> {
        self.coefficients.iter().map(|c| c.term).collect()
    }

    /// Coefficient of `term` in coded units (0 when the term is not in the model).
    pub fn coefficient(&self, term: Term) -> f64 {
        self.coefficients
            .iter()
            .find(|c| c.term == term)
            .map_or(0.0, |c| c.estimate)
    }

    /// ANOVA row of `term`, if the term is in the model.
    pub fn term_row(&self, term: Term) -> Option<&AnovaRow> {
        let position = self
            .coefficients
            .iter()
            .skip(1)
            .position(|c| c.term == term)?;
        self.anova.terms.get(position)
    }

    /// Prediction at a coded point.
    pub fn predict(&self, coded: &[f64]) -> f64 {
        self.coefficients
            .iter()
            .map(|c| c.estimate * c.term.value(coded))
            .sum()
    }

    /// Refits the same data with another set of terms.
    pub fn refit(&self, terms: &[Term]) -> Result<RsmFit, RsmError> {
        fit(
            &self.response,
            &self.factor_names,
            &self.coded_x,
            &self.observed,
            terms,
        )
    }

    /// Applies `reduction` at significance level `alpha`. With `hierarchical`, terms
    /// needed by a kept interaction or square are kept too.
    pub fn reduce(
        &self,
        reduction: Reduction,
        alpha: f64,
        hierarchical: bool,
    ) -> Result<(RsmFit, Vec<EliminationStep>), RsmError> {
        match reduction {
            Reduction::None => Ok((self.clone(), Vec::new())),
            Reduction::OneShot => {
                let removed: Vec<EliminationStep> = self
                    .coefficients
                    .iter()
                    .skip(1)
                    .zip(&self.anova.terms)
                    .filter_map(|(c, row)| {
                        row.p_value.filter(|p| *p > alpha).map(|p| EliminationStep {
                            removed: c.label.clone(),
                            p_value: p,
                        })
                    })
                    .collect();
                let mut kept: Vec<Term> = self
                    .coefficients
                    .iter()
                    .skip(1)
                    .zip(&self.anova.terms)
                    .filter(|(_, row)| row.p_value.is_none_or(|p| p <= alpha))
                    .map(|(c, _)| c.term)
                    .collect();
                if hierarchical {
                    kept = with_parents(&kept);
                }
                let reduced = self.refit(&kept)?;
                let removed = removed
                    .into_iter()
                    .filter(|step| reduced.coefficients.iter().all(|c| c.label != step.removed))
                    .collect();
                Ok((reduced, removed))
            }
            Reduction::Backward => self.backward_elimination(alpha, hierarchical),
        }
    }

    fn backward_elimination(
        &self,
        alpha: f64,
        hierarchical: bool,
    ) -> Result<(RsmFit, Vec<EliminationStep>), RsmError> {
        let mut current = self.clone();
        let mut steps = Vec::new();
        loop {
            let terms = current.terms();
            let candidate = current
                .coefficients
                .iter()
                .skip(1)
                .zip(&current.anova.terms)
                .filter(|(c, _)| {
                    !hierarchical || !terms.iter().any(|other| other.parents().contains(&c.term))
                })
                .filter_map(|(c, row)| row.p_value.map(|p| (c, p)))
                .filter(|(_, p)| *p > alpha)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((coefficient, p_value)) = candidate else {
                return Ok((current, steps));
            };
            steps.push(EliminationStep {
                removed: coefficient.label.clone(),
                p_value,
            });
            let removed = coefficient.term;
            let remaining: Vec<Term> = terms.into_iter().filter(|t| *t != removed).collect();
            current = current.refit(&remaining)?;
        }
    }

    /// Coefficients of the same polynomial in actual factor values, given each factor's
    /// linear coding (centre c_i, half range h_i) with x_i = (X_i − c_i) / h_i
    /// (see [`super::design::Factor::linear_coding`]). Terms come out in standard order;
    /// lower-order terms produced by the expansion are included.
    pub fn actual_coefficients(&self, codings: &[(f64, f64)]) -> Vec<ActualCoefficient> {
        let k = self.factor_names.len();
        let mut totals: HashMap<Term, f64> = HashMap::new();
        let mut add = |term: Term, value: f64| *totals.entry(term).or_insert(0.0) += value;
        // x_i = a_i X_i + d_i with a_i = 1/h_i and d_i = −c_i/h_i.
        let slope = |i: usize| 1.0 / codings[i].1;
        let offset = |i: usize| -codings[i].0 / codings[i].1;
        for c in &self.coefficients {
            let b = c.estimate;
            match c.term {
                Term::Intercept => add(Term::Intercept, b),
                Term::Linear(i) => {
                    add(Term::Linear(i), b * slope(i));
                    add(Term::Intercept, b * offset(i));
                }
                Term::Interaction(i, j) => {
                    add(Term::Interaction(i, j), b * slope(i) * slope(j));
                    add(Term::Linear(i), b * slope(i) * offset(j));
                    add(Term::Linear(j), b * offset(i) * slope(j));
                    add(Term::Intercept, b * offset(i) * offset(j));
                }
                Term::Square(i) => {
                    add(Term::Square(i), b * slope(i).powi(2));
                    add(Term::Linear(i), 2.0 * b * slope(i) * offset(i));
                    add(Term::Intercept, b * offset(i).powi(2));
                }
            }
        }
        let mut result: Vec<ActualCoefficient> = totals
            .into_iter()
            .map(|(term, value)| ActualCoefficient {
                term,
                label: term.label(&self.factor_names),
                value,
            })
            .collect();
        result.sort_by_key(|c| c.term.sort_key(k));
        result
    }

    /// The ANOVA table and fit statistics as text.
    pub fn anova_text(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "ANOVA for {} ({} terms, partial sums of squares, type III)",
            self.response,
            self.coefficients.len()
        );
        let _ = writeln!(
            out,
            "{:<16}{:>14}{:>5}{:>14}{:>10}{:>11}",
            "Source", "Sum of Sq.", "df", "Mean Square", "F-value", "p-value"
        );
        let significance = |p: Option<f64>| match p {
            Some(p) if p < 0.01 => " **",
            Some(p) if p < 0.05 => " *",
            _ => "",
        };
        let mut line = |row: &AnovaRow, indent: &str, flag: &str| {
            let f_text = row.f_value.map_or(String::new(), |f| format!("{f:.2}"));
            let _ = writeln!(
                out,
                "{:<16}{:>14.4}{:>5}{:>14.4}{:>10}{:>11}{}",
                format!("{indent}{}", row.source),
                row.sum_of_squares,
                row.df,
                row.mean_square,
                f_text,
                format_p(row.p_value),
                flag
            );
        };
        line(
            &self.anova.model,
            "",
            significance(self.anova.model.p_value),
        );
        for row in &self.anova.terms {
            line(row, "  ", significance(row.p_value));
        }
        line(&self.anova.residual, "", "");
        if let Some(row) = &self.anova.lack_of_fit {
            let verdict = match row.p_value {
                Some(p) if p < 0.05 => " significant",
                Some(_) => " not significant",
                None => "",
            };
            line(row, "  ", verdict);
        }
        if let Some(row) = &self.anova.pure_error {
            line(row, "  ", "");
        }
        line(&self.anova.cor_total, "", "");
        let s = &self.summary;
        let optional = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
        let _ = writeln!(out, "(* p < 0.05, ** p < 0.01)");
        let _ = writeln!(
            out,
            "Std. Dev. {:>10.4}    R²             {:.4}",
            s.std_dev, s.r_squared
        );
        let _ = writeln!(
            out,
            "Mean      {:>10.4}    Adjusted R²    {}",
            s.mean,
            optional(s.adj_r_squared)
        );
        let _ = writeln!(
            out,
            "C.V. %    {:>10.2}    Predicted R²   {}",
            s.cv_percent,
            optional(s.pred_r_squared)
        );
        let _ = writeln!(
            out,
            "PRESS     {:>10}    Adeq Precision {}",
            optional(s.press),
            optional(s.adeq_precision)
        );
        if self.anova.pure_error.is_none() {
            let _ = writeln!(
                out,
                "No replicated design points: no pure error and no lack-of-fit test."
            );
        }
        out
    }

    /// Coefficient table in coded units and, when `codings` are given, the equation in
    /// actual units.
    pub fn coefficients_text(&self, codings: Option<&[(f64, f64)]>) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "Coefficients of {} in coded factors", self.response);
        let _ = writeln!(
            out,
            "{:<14}{:>12}{:>11}{:>11}{:>11}{:>8}",
            "Term", "Estimate", "Std Err", "95% low", "95% high", "VIF"
        );
        let optional = |v: Option<f64>, decimals: usize| {
            v.map_or("".to_string(), |v| format!("{v:.decimals$}"))
        };
        for c in &self.coefficients {
            let _ = writeln!(
                out,
                "{:<14}{:>12.4}{:>11}{:>11}{:>11}{:>8}",
                c.label,
                c.estimate,
                optional(c.std_error, 4),
                optional(c.ci_low, 4),
                optional(c.ci_high, 4),
                optional(c.vif, 2)
            );
        }
        let _ = writeln!(
            out,
            "{} = {}",
            self.response,
            equation(
                self.coefficients
                    .iter()
                    .map(|c| (c.label.as_str(), c.estimate))
            )
        );
        if let Some(codings) = codings {
            let actual = self.actual_coefficients(codings);
            let _ = writeln!(out, "In actual factors:");
            let _ = writeln!(
                out,
                "{} = {}",
                self.response,
                equation(actual.iter().map(|c| (c.label.as_str(), c.value)))
            );
        }
        out
    }
}

fn equation<'a>(terms: impl Iterator<Item = (&'a str, f64)>) -> String {
    let mut text = String::new();
    for (index, (label, value)) in terms.enumerate() {
        let magnitude = format_significant(value.abs());
        let sign = if value < 0.0 { "−" } else { "+" };
        let body = if label == "Intercept" {
            magnitude
        } else {
            format!("{magnitude}·{label}")
        };
        if index == 0 {
            text.push_str(&if value < 0.0 {
                format!("−{body}")
            } else {
                body
            });
        } else {
            let _ = write!(text, " {sign} {body}");
        }
    }
    text
}

/// Six significant digits, without exponent for ordinary magnitudes.
fn format_significant(value: f64) -> String {
    if value == 0.0 {
        return "0".to_string();
    }
    let digits = (5 - value.abs().log10().floor() as i32).clamp(0, 12) as usize;
    format!("{value:.digits$}")
}

/// p-value as DOE software prints it.
pub fn format_p(p: Option<f64>) -> String {
    match p {
        None => String::new(),
        Some(p) if p < 1e-4 => "< 0.0001".to_string(),
        Some(p) => format!("{p:.4}"),
    }
}

/// Terms plus every parent they need, in standard order.
fn with_parents(terms: &[Term]) -> Vec<Term> {
    let mut all: Vec<Term> = terms.to_vec();
    for term in terms {
        for parent in term.parents() {
            if !all.contains(&parent) {
                all.push(parent);
            }
        }
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_quadratic_is_recovered() {
        let names: Vec<String> = vec!["A".into(), "B".into()];
        let mut x = Vec::new();
        let mut y = Vec::new();
        for a in [-1.0, 0.0, 1.0] {
            for b in [-1.0, 0.0, 1.0] {
                x.push(vec![a, b]);
                y.push(1.0 + 2.0 * a - 3.0 * b + 0.5 * a * b + 0.25 * a * a - b * b);
            }
        }
        let model = fit_full_quadratic("y", &names, &x, &y).unwrap();
        assert!((model.coefficient(Term::Linear(1)) + 3.0).abs() < 1e-10);
        assert!((model.coefficient(Term::Square(0)) - 0.25).abs() < 1e-10);
        assert!((model.summary.r_squared - 1.0).abs() < 1e-12);
    }

    #[test]
    fn actual_expansion_matches_coded_prediction() {
        let names: Vec<String> = vec!["A".into(), "B".into()];
        let x: Vec<Vec<f64>> = (0..9)
            .map(|i| vec![(i % 3) as f64 - 1.0, (i / 3) as f64 - 1.0])
            .collect();
        let y: Vec<f64> = x
            .iter()
            .map(|r| 3.0 + r[0] - 2.0 * r[1] + 0.7 * r[0] * r[1] + r[1] * r[1])
            .collect();
        let model = fit_full_quadratic("y", &names, &x, &y).unwrap();
        let codings = [(10.0, 2.0), (0.5, 0.25)];
        let actual = model.actual_coefficients(&codings);
        let point = [11.0, 0.3];
        let coded = [(11.0 - 10.0) / 2.0, (0.3 - 0.5) / 0.25];
        let from_actual: f64 = actual.iter().map(|c| c.value * c.term.value(&point)).sum();
        assert!((from_actual - model.predict(&coded)).abs() < 1e-10);
    }

    #[test]
    fn aliased_term_is_named() {
        let names: Vec<String> = vec!["A".into()];
        let x = vec![vec![-1.0], vec![1.0], vec![-1.0], vec![1.0]];
        let y = vec![1.0, 2.0, 1.1, 2.1];
        let error = fit_full_quadratic("y", &names, &x, &y).unwrap_err();
        assert_eq!(error, RsmError::Aliased("A²".to_string()));
    }
}
