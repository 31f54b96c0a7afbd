//! `dibble diagnose MODEL.toml MEASUREMENTS.csv`: which physical effect the model is
//! missing, if any.
//!
//! With y the measured values, σ their combined uncertainties and f the model's predictions
//! (rows in file order), weighted by W = diag(1/σ²):
//! 1. **Sensitivities.** The model's own parameters θ (normalised to their bounds) by forward
//!    differences, J; each candidate effect k (every registered effect the model does not
//!    have on) by the secant from absent to its typical strength (amplitude 1),
//!    s_k = f(effect at 1) − f. One batch of runs: the model over its replicates, and the
//!    p + K variants on its first replicate only, each read against the model's run of the
//!    same seed (common random numbers: the packing's scatter cancels from the difference).
//! 2. **Re-calibration alone.** The linearised refit of θ: χ²_θ = min_δ |W^½ (y − f − J δ)|².
//!    When χ² is already consistent with the noise (p > 0.05 for n values), nothing is
//!    missing; when χ²_θ is (for n − p values), re-calibrating explains the data and no effect
//!    is proposed.
//! 3. **Score statistic.** With P the W-projection off the span of J (what θ cannot do) and
//!    r = y − f, the effect's score is T_k = (s̃ᵀ W r̃)² / (s̃ᵀ W s̃), s̃ = P s_k, r̃ = P r: the
//!    χ² the effect removes at its best amplitude a* = s̃ᵀ W r̃ / s̃ᵀ W s̃ after θ is re-fitted,
//!    χ²₁-distributed when the effect is absent (Rao's score test). The error that would
//!    remain is χ²_θ − T_k; an amplitude on the wrong side of absent (a drag < 0) scores 0.
//! 4. **Identifiability.** ι_k = |s̃|_W / |s_k|_W: 1 when θ cannot mimic the effect on these
//!    data, 0 when it can. Two effects whose s̃ are parallel (|cos| > 0.95) cannot be told
//!    apart; the unmeasured observable at a measured condition on which their fitted changes
//!    differ most is the experiment that would separate them.
//! 5. **Confirmation.** The top candidates (significant scores, p < 0.01) are re-calibrated
//!    for real: Levenberg–Marquardt on (θ, amplitude) with DEM runs, against the same refit of
//!    θ alone, its Jacobian [J s_k] from step 1 updated by each trial point (Broyden), so
//!    each iteration is one variant's runs; a nested F-test and AICc decide whether the effect
//!    earns its parameter. With measurements held out of the fit
//!    ([`DiagnoseOptions::held_out`]), both refits predict
//!    them, and the effect must lower the held-out χ² instead of the AICc: it has to
//!    predict, not only fit (with few values AICc's small-sample term alone can refuse a
//!    parameter the held-out values show to be real).
//!
//! Every sensitivity is a secant over DEM runs, so a chaotic observable needs replicates
//! (`[compare] replicates`) for its scatter to enter σ. That scatter is pooled over every
//! variant the diagnosis runs replicated ([`ScatterPool`]): two replicates of a matrix loss
//! may agree by chance, and a refit that trusted their own SD would chase the point where
//! they do; the re-calibrations and their tests all read χ² against the pooled σ. The runs of a diagnosis: the model's
//! R replicates and p + K single runs at each of the C measured conditions (more for a
//! candidate probed again at its best amplitude), then R runs per condition for each point a
//! re-calibration tries: C (R + p + K) + C R (I + m (I + 1)) for m confirmations of I
//! iterations (the θ-only refit starts at the model, already run), and R runs per held-out
//! condition for each of the 1 + m refits — linear in conditions and in effects.

use super::compare::{point_of, points_of, Comparison};
use super::engine::{Engine, Point, PointPrediction, Prediction, ScatterPool};
use super::measurements::Measurements;
use super::model_file::{ComparisonModel, Variant};
use crate::effects::{effects, EffectSetting};
use crate::io::numbers::significant;
use crate::run::RunError;
use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};
use std::cell::RefCell;
use std::fmt::Write as _;

/// Settings of a diagnosis.
#[derive(Debug, Clone)]
pub struct DiagnoseOptions {
    /// Effects to try (default: every registered effect the model does not have on).
    pub candidates: Option<Vec<String>>,
    /// How many significant candidates to confirm by re-calibration.
    pub confirm: usize,
    /// Levenberg–Marquardt iterations of each re-calibration (one variant's runs each).
    pub iterations: usize,
    /// Significance of a score to be a candidate.
    pub alpha: f64,
    /// Measurements kept out of every fit: the re-calibrations are judged on them too, and
    /// a confirmed effect must also lower their χ² (a prediction, not a fit).
    pub held_out: Option<Measurements>,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        Self {
            candidates: None,
            confirm: 2,
            iterations: 5,
            alpha: 0.01,
            held_out: None,
        }
    }
}

/// One candidate effect, scored.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// The effect at its typical strength (amplitude 1).
    pub effect: EffectSetting,
    /// Rao's score statistic T.
    pub score: f64,
    /// Its p-value (χ²₁).
    pub p_value: f64,
    /// The best amplitude (linearised).
    pub amplitude: f64,
    /// χ² that would remain (linearised, after re-fitting θ).
    pub remaining_chi2: f64,
    /// ι: the share of the effect's signature the parameters cannot mimic.
    pub identifiability: f64,
    /// Signed cosine between its projected signature and the projected residual.
    pub match_cosine: f64,
    /// A plain-language reason.
    pub reason: String,
}

/// A real re-calibration.
#[derive(Debug, Clone)]
pub struct Refit {
    /// The variant it ended at.
    pub variant: Variant,
    /// Its comparison (the simulation's scatter pooled: [`ScatterPool`]).
    pub comparison: Comparison,
    /// Its predictions at the measured points, SDs its own.
    pub predictions: Vec<PointPrediction>,
    /// Parameters fitted (θ and the amplitude if any).
    pub fitted: usize,
    /// Its predictions of the held-out measurements, if any were held out.
    pub held_out: Option<Comparison>,
}

impl Refit {
    /// AICc = χ² + 2k + 2k(k+1)/(n − k − 1).
    pub fn aicc(&self) -> f64 {
        let n = self.comparison.residuals.len() as f64;
        let k = self.fitted as f64;
        let correction = if n - k - 1.0 > 0.0 {
            2.0 * k * (k + 1.0) / (n - k - 1.0)
        } else {
            f64::INFINITY
        };
        self.comparison.chi2() + 2.0 * k + correction
    }
}

/// A confirmed (or refuted) candidate.
#[derive(Debug, Clone)]
pub struct Confirmation {
    /// Which effect.
    pub effect: String,
    /// The re-calibration with it.
    pub with_effect: Refit,
    /// F statistic of the nested test against the refit of θ alone.
    pub f_statistic: f64,
    /// Its p-value.
    pub p_value: f64,
    /// Whether the effect earns its place: p < 0.05 and, with held-out measurements, a
    /// lower χ² on them than the refit of θ alone predicts; without, a lower AICc.
    pub confirmed: bool,
}

/// What the diagnosis concludes.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// The model is consistent with the data.
    NothingMissing,
    /// Re-fitting the model's own parameters explains the data.
    Recalibrate,
    /// An effect is missing: the confirmed one.
    AddEffect(String),
    /// The model fails, and no candidate explains it.
    Unexplained,
}

/// A whole diagnosis.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    /// The model as it stands.
    pub baseline: Comparison,
    /// χ² after the linearised refit of θ.
    pub chi2_recalibrated_linear: f64,
    /// The candidates, best first.
    pub candidates: Vec<Candidate>,
    /// Pairs of candidates these data cannot tell apart, and what would.
    pub confusable: Vec<String>,
    /// The real refit of θ alone (when the model fails).
    pub recalibrated: Option<Refit>,
    /// The confirmations.
    pub confirmations: Vec<Confirmation>,
    /// The conclusion.
    pub verdict: Verdict,
    /// Its sentence.
    pub verdict_text: String,
    /// DEM runs executed (not from the cache).
    pub runs_executed: usize,
}

/// p-value of χ² with `dof` degrees of freedom.
fn chi2_p(chi2: f64, dof: usize) -> f64 {
    if dof == 0 {
        return if chi2 > 0.0 { 0.0 } else { 1.0 };
    }
    ChiSquared::new(dof as f64).map_or(f64::NAN, |d| 1.0 - d.cdf(chi2.max(0.0)))
}

/// The rows' predictions of one variant.
fn row_vector(c: &Comparison, predictions: &[PointPrediction]) -> DVector<f64> {
    DVector::from_iterator(
        c.residuals.len(),
        c.residuals
            .iter()
            .map(|r| predictions[r.point][&r.measured.observable].mean),
    )
}

/// Least squares min |A x − b| via SVD (rank-deficient columns get no weight).
fn least_squares(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    if a.ncols() == 0 {
        return DVector::zeros(0);
    }
    let svd = a.clone().svd(true, true);
    let tol = 1e-10 * svd.singular_values.max().max(1e-300);
    svd.solve(b, tol)
        .unwrap_or_else(|_| DVector::zeros(a.ncols()))
}

/// `v` minus its projection on the columns of `a`.
fn project_off(a: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    if a.ncols() == 0 {
        return v.clone();
    }
    v - a * least_squares(a, v)
}

/// The normalised position of each parameter in its bounds.
fn normalised(model: &ComparisonModel, values: &[f64]) -> Vec<f64> {
    model
        .parameters
        .iter()
        .zip(values)
        .map(|(p, v)| (v - p.low) / (p.high - p.low))
        .collect()
}

fn actual(model: &ComparisonModel, u: &[f64]) -> Vec<f64> {
    model
        .parameters
        .iter()
        .zip(u)
        .map(|(p, x)| p.low + x.clamp(0.0, 1.0) * (p.high - p.low))
        .collect()
}

/// Forward-difference step in normalised units, pointing inward from a bound.
fn step_for(u: f64) -> f64 {
    const H: f64 = 0.1;
    if u + H <= 1.0 {
        H
    } else {
        -H
    }
}

fn with_effect(base: &Variant, effect: &EffectSetting, amplitude: f64, label: &str) -> Variant {
    let mut v = base.clone();
    v.effects.push(effect.at_amplitude(amplitude));
    v.label = label.to_string();
    v
}

/// Runs the diagnosis (see the module docs).
pub fn diagnose(
    engine: &Engine<'_>,
    measurements: &Measurements,
    options: &DiagnoseOptions,
) -> Result<Diagnosis, RunError> {
    let model = engine.model;
    measurements
        .check_names(
            &model.experiment_names(),
            &|e| model.observable_names(e),
            &model.origin,
        )
        .map_err(RunError::Failed)?;
    let points = points_of(measurements);
    let baseline = model.baseline();
    let candidates: Vec<EffectSetting> = match &options.candidates {
        Some(names) => names
            .iter()
            .map(|n| {
                EffectSetting::typical(n).map_err(|e| RunError::Failed(format!("--effects: {e}")))
            })
            .collect::<Result<_, _>>()?,
        None => effects()
            .into_iter()
            .filter(|e| !baseline.effects.iter().any(|b| b.schema.name == e.name))
            .map(|e| EffectSetting::typical(e.name).expect("registered"))
            .collect(),
    };
    // 1. One batch: the model over its replicates and, on its first replicate only, each
    // parameter stepped and each candidate at amplitude 1. A change is read against the
    // model's run of the same seed (common random numbers): the packing's scatter, which
    // the replicates are there to show, cancels from the difference, so one replicate
    // senses as well as all of them at a fraction of the runs.
    let u0 = normalised(model, &baseline.values);
    let steps: Vec<f64> = u0.iter().map(|&u| step_for(u)).collect();
    let mut variants = Vec::new();
    for (j, p) in model.parameters.iter().enumerate() {
        let mut u = u0.clone();
        u[j] += steps[j];
        variants.push(Variant {
            label: format!("{} stepped", p.name),
            values: actual(model, &u),
            effects: baseline.effects.clone(),
        });
    }
    for c in &candidates {
        variants.push(with_effect(
            &baseline,
            c,
            1.0,
            &format!("+ {}", c.schema.name),
        ));
    }
    let (model_prediction, sensed) = sense_paired(engine, &baseline, &variants, &points)?;
    let each: Vec<Result<Vec<PointPrediction>, String>> = std::iter::once(Ok(model_prediction))
        .chain(sensed)
        .collect();
    variants.insert(0, baseline.clone());
    // The model and its parameter steps must run; a candidate whose runs fail is reported.
    for (k, r) in each.iter().enumerate().take(1 + model.parameters.len()) {
        if let Err(e) = r {
            return Err(RunError::Failed(format!("{}: {e}", variants[k].label)));
        }
    }
    let failures: Vec<Option<String>> = each.iter().map(|r| r.as_ref().err().cloned()).collect();
    let predictions: Vec<Vec<PointPrediction>> =
        each.into_iter().map(|r| r.unwrap_or_default()).collect();
    let unreported = model.settings.unreported_uncertainty;
    let comparison = Comparison::of(measurements, &points, &predictions[0], unreported);
    let pool = RefCell::new(ScatterPool::default());
    pool.borrow_mut().add(&baseline, &points, &predictions[0]);
    let n = comparison.residuals.len();
    let p = model.parameters.len();
    let sqrt_w = DVector::from_iterator(n, comparison.residuals.iter().map(|r| 1.0 / r.sigma));
    let f0 = row_vector(&comparison, &predictions[0]);
    let y = DVector::from_iterator(n, comparison.residuals.iter().map(|r| r.measured.value));
    let b = (&y - &f0).component_mul(&sqrt_w);
    // The rows' change per unit of each normalised parameter, and weighted.
    let mut a_rows = DMatrix::zeros(n, p);
    let mut a = DMatrix::zeros(n, p);
    for j in 0..p {
        let fj = row_vector(&comparison, &predictions[1 + j]);
        let column = (fj - &f0) / steps[j];
        a.set_column(j, &column.component_mul(&sqrt_w));
        a_rows.set_column(j, &column);
    }
    let chi2 = b.norm_squared();
    let b_off = project_off(&a, &b);
    let chi2_theta = b_off.norm_squared();
    // 3–4. Scores, each candidate probed again at its best amplitude while that lies far
    // from the probe (a secant over a change much smaller than the DEM's own noise misleads).
    let sense = Sensing {
        comparison: &comparison,
        f0: &f0,
        sqrt_w: &sqrt_w,
        a: &a,
        b_off: &b_off,
        chi2_theta,
    };
    let mut probes = vec![1.0; candidates.len()];
    let mut at_probe: Vec<Option<Vec<PointPrediction>>> = (0..candidates.len())
        .map(|k| {
            failures[1 + p + k]
                .is_none()
                .then(|| predictions[1 + p + k].clone())
        })
        .collect();
    let mut failure: Vec<Option<String>> = (0..candidates.len())
        .map(|k| failures[1 + p + k].clone())
        .collect();
    let mut scored: Vec<Candidate> = Vec::new();
    let mut projected: Vec<DVector<f64>> = Vec::new();
    for round in 0..=2 {
        scored.clear();
        projected.clear();
        for (k, c) in candidates.iter().enumerate() {
            let (cand, s_off) = match (&at_probe[k], &failure[k]) {
                (Some(pred), _) => sense.score(c, &row_vector(&comparison, pred), probes[k]),
                (None, e) => (
                    unevaluated(c, e.as_deref().unwrap_or("")),
                    DVector::zeros(n),
                ),
            };
            scored.push(cand);
            projected.push(s_off);
        }
        if round == 2 {
            break;
        }
        let again: Vec<(usize, f64)> = scored
            .iter()
            .enumerate()
            .filter(|(k, c)| at_probe[*k].is_some() && c.p_value < 0.05 && c.amplitude.abs() > 1e-9)
            .filter(|(k, c)| {
                let ratio = c.amplitude / probes[*k];
                !(0.5..=2.0).contains(&ratio)
            })
            .map(|(k, c)| (k, c.amplitude))
            .collect();
        if again.is_empty() {
            break;
        }
        let variants: Vec<Variant> = again
            .iter()
            .map(|&(k, amp)| {
                with_effect(
                    &baseline,
                    &candidates[k],
                    amp,
                    &format!("+ {} probe", candidates[k].schema.name),
                )
            })
            .collect();
        let (_, each) = sense_paired(engine, &baseline, &variants, &points)?;
        for ((k, amp), result) in again.into_iter().zip(each) {
            match result {
                Ok(pred) => {
                    probes[k] = amp;
                    at_probe[k] = Some(pred);
                }
                // Too strong to run: keep the smaller probe, say why it was not raised.
                Err(e) => failure[k] = Some(e),
            }
        }
    }
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&i, &j| {
        scored[i]
            .remaining_chi2
            .partial_cmp(&scored[j].remaining_chi2)
            .unwrap()
            .then(
                scored[j]
                    .identifiability
                    .partial_cmp(&scored[i].identifiability)
                    .unwrap(),
            )
    });
    let strong: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&i| scored[i].p_value < options.alpha && scored[i].identifiability > 0.05)
        .filter(|&i| at_probe[i].is_some())
        .collect();
    // Confusable pairs among the significant candidates.
    let mut confusable = Vec::new();
    for (x, &i) in strong.iter().enumerate() {
        for &j in &strong[x + 1..] {
            let (si, sj) = (&projected[i], &projected[j]);
            let cos = si.dot(sj) / (si.norm() * sj.norm()).max(1e-300);
            if cos.abs() > 0.95 {
                confusable.push(separating(
                    &scored[i],
                    &scored[j],
                    cos,
                    &points,
                    measurements,
                    &predictions[0],
                    (at_probe[i].as_deref().unwrap_or_default(), probes[i]),
                    (at_probe[j].as_deref().unwrap_or_default(), probes[j]),
                ));
            }
        }
    }
    let ordered: Vec<Candidate> = order.iter().map(|&i| scored[i].clone()).collect();
    // 2. Verdict before confirmation.
    let p_model = chi2_p(chi2, n);
    let mut diagnosis = Diagnosis {
        baseline: comparison.clone(),
        chi2_recalibrated_linear: chi2_theta,
        candidates: ordered,
        confusable,
        recalibrated: None,
        confirmations: Vec::new(),
        verdict: Verdict::Unexplained,
        verdict_text: String::new(),
        runs_executed: 0,
    };
    if p_model > 0.05 {
        diagnosis.verdict = Verdict::NothingMissing;
        diagnosis.verdict_text = format!(
            "Nothing is missing: the model is consistent with the data (χ² = {} for {n} values, p = {}).",
            significant(chi2, 3),
            significant(p_model, 2)
        );
        diagnosis.runs_executed = engine.executed.get();
        return Ok(diagnosis);
    }
    // 5. Real re-calibrations: θ alone, then θ with each top candidate.
    let target = FitTarget {
        measurements,
        points: &points,
        pool: &pool,
    };
    let theta_only = refit(
        engine,
        &target,
        &baseline,
        None,
        a_rows.clone(),
        options.iterations,
    )?;
    let chi2_refit = theta_only.comparison.chi2();
    let dof_theta = n.saturating_sub(p);
    let p_theta = chi2_p(chi2_refit, dof_theta);
    diagnosis.recalibrated = Some(theta_only.clone());
    let confirmations = strong.iter().take(options.confirm).count();
    if p > 0 && p_theta > 0.05 && confirmations == 0 {
        if let Some(held) = &options.held_out {
            judge_held_out(engine, held, &mut diagnosis, &pool)?;
        }
        diagnosis.verdict = Verdict::Recalibrate;
        diagnosis.verdict_text = format!(
            "Re-calibrate, no new physics: re-fitting the model's own parameters ({}) brings χ² from {} to {} for {n} values (p = {}); {}.",
            model.parameters.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", "),
            significant(chi2, 3),
            significant(chi2_refit, 3),
            significant(p_theta, 2),
            super::compare::describe_variant(model, &theta_only.variant).replace("  \n", "; ")
        );
        diagnosis.runs_executed = engine.executed.get();
        return Ok(diagnosis);
    }
    let mut confirmed_refits = Vec::new();
    for &i in order
        .iter()
        .filter(|i| strong.contains(i))
        .take(options.confirm)
    {
        let c = &scored[i];
        let start = c.amplitude.max(if c.effect.schema.parameters[0].two_sided {
            f64::NEG_INFINITY
        } else {
            0.05
        });
        // The effect's column: its sensed change per unit amplitude.
        let sensed = at_probe[i]
            .as_deref()
            .expect("a strong candidate was sensed");
        let column = (row_vector(&comparison, sensed) - &f0) / probes[i];
        let jacobian = DMatrix::from_fn(
            n,
            p + 1,
            |r, j| {
                if j < p {
                    a_rows[(r, j)]
                } else {
                    column[r]
                }
            },
        );
        let with = refit(
            engine,
            &target,
            &baseline,
            Some((&c.effect, start)),
            jacobian,
            options.iterations,
        )?;
        confirmed_refits.push((c.effect.schema.name.to_string(), with));
    }
    // Every refit judged again with the scatter pooled over all of them, so that the F-tests
    // compare χ² read against the same σ.
    let rejudge = |r: &mut Refit| {
        let pooled = pool.borrow().pooled(&points, &r.predictions);
        r.comparison = Comparison::of(measurements, &points, &pooled, unreported);
    };
    let mut theta_only = theta_only;
    rejudge(&mut theta_only);
    let chi2_refit = theta_only.comparison.chi2();
    let p_theta = chi2_p(chi2_refit, dof_theta);
    diagnosis.recalibrated = Some(theta_only.clone());
    for (effect, mut with) in confirmed_refits {
        rejudge(&mut with);
        let chi2_with = with.comparison.chi2();
        let dof = n.saturating_sub(p + 1);
        let (f_statistic, p_value) = if dof > 0 && chi2_with > 0.0 {
            let f = (chi2_refit - chi2_with) / (chi2_with / dof as f64);
            let pv =
                FisherSnedecor::new(1.0, dof as f64).map_or(f64::NAN, |d| 1.0 - d.cdf(f.max(0.0)));
            (f, pv)
        } else {
            (f64::NAN, f64::NAN)
        };
        // With held-out measurements the prediction of them replaces AICc as the price of
        // the extra parameter (judged below, once all refits are done).
        let confirmed =
            p_value < 0.05 && (options.held_out.is_some() || with.aicc() < theta_only.aicc());
        diagnosis.confirmations.push(Confirmation {
            effect,
            with_effect: with,
            f_statistic,
            p_value,
            confirmed,
        });
    }
    if let Some(held) = &options.held_out {
        judge_held_out(engine, held, &mut diagnosis, &pool)?;
    }
    let best = diagnosis
        .confirmations
        .iter()
        .filter(|c| c.confirmed)
        .min_by(|a, b| {
            a.with_effect
                .aicc()
                .partial_cmp(&b.with_effect.aicc())
                .unwrap()
        });
    if let Some(best) = best {
        diagnosis.verdict = Verdict::AddEffect(best.effect.clone());
        diagnosis.verdict_text = format!(
            "Add {}: with it and the parameters re-fitted χ² falls from {} to {} for {n} values (re-fitting alone: {}; F = {}, p = {}; AICc {} against {}){}. {}",
            best.effect,
            significant(chi2, 3),
            significant(best.with_effect.comparison.chi2(), 3),
            significant(chi2_refit, 3),
            significant(best.f_statistic, 3),
            significant(best.p_value, 2),
            significant(best.with_effect.aicc(), 3),
            significant(theta_only.aicc(), 3),
            match (&best.with_effect.held_out, diagnosis.recalibrated.as_ref().and_then(|r| r.held_out.as_ref())) {
                (Some(with), Some(without)) => format!(
                    "; it predicts the {} held-out values with χ² {} against {} without it",
                    with.residuals.len(),
                    significant(with.chi2(), 3),
                    significant(without.chi2(), 3)
                ),
                _ => String::new(),
            },
            super::compare::describe_variant(model, &best.with_effect.variant).replace("  \n", "; ")
        );
    } else if p > 0 && p_theta > 0.05 {
        diagnosis.verdict = Verdict::Recalibrate;
        diagnosis.verdict_text = format!(
            "Re-calibrate, no new physics: re-fitting the model's own parameters brings χ² from {} to {} for {n} values (p = {}), and no candidate effect improves on that significantly once re-calibrated; {}.",
            significant(chi2, 3),
            significant(chi2_refit, 3),
            significant(p_theta, 2),
            super::compare::describe_variant(model, &theta_only.variant).replace("  \n", "; ")
        );
    } else {
        diagnosis.verdict = Verdict::Unexplained;
        diagnosis.verdict_text = format!(
            "The model fails (χ² = {} for {n} values; {} after re-fitting its parameters) and no candidate effect explains it{}.",
            significant(chi2, 3),
            significant(chi2_refit, 3),
            if strong.is_empty() { " (none scores significantly)" } else { " once re-calibrated for real" }
        );
    }
    diagnosis.runs_executed = engine.executed.get();
    Ok(diagnosis)
}

/// What scoring a candidate needs: the model's predictions and weights, the parameters'
/// sensitivities and the residual net of them.
struct Sensing<'a> {
    comparison: &'a Comparison,
    f0: &'a DVector<f64>,
    sqrt_w: &'a DVector<f64>,
    a: &'a DMatrix<f64>,
    b_off: &'a DVector<f64>,
    chi2_theta: f64,
}

impl Sensing<'_> {
    /// Scores `effect` from its predictions `g` at amplitude `probe`; returns the candidate
    /// and its weighted signature net of the parameters (per unit amplitude).
    fn score(
        &self,
        effect: &EffectSetting,
        g: &DVector<f64>,
        probe: f64,
    ) -> (Candidate, DVector<f64>) {
        let change = g - self.f0;
        let s = (&change / probe).component_mul(self.sqrt_w);
        let s_off = project_off(self.a, &s);
        let ss = s_off.norm_squared();
        let sb = s_off.dot(self.b_off);
        let (lo, hi) = effect.amplitude_range();
        let amplitude = if ss > 0.0 {
            (sb / ss).clamp(lo, hi)
        } else {
            0.0
        };
        // The χ² removed at that amplitude: |b̃|² − |b̃ − a s̃|².
        let score = (2.0 * amplitude * sb - amplitude * amplitude * ss).max(0.0);
        let identifiability = if s.norm() > 0.0 {
            s_off.norm() / s.norm()
        } else {
            0.0
        };
        let match_cosine = if ss > 0.0 && self.b_off.norm() > 0.0 {
            sb / (s_off.norm() * self.b_off.norm())
        } else {
            0.0
        };
        // Described at the fitted strength, or at the typical one when it cannot help.
        let shown = if amplitude != 0.0 { amplitude } else { 1.0 };
        let mut reason = reason_for(
            effect,
            self.comparison,
            &(&change * (shown / probe)),
            shown,
            match_cosine,
            s.norm(),
        );
        if amplitude == 0.0 && s.norm() > 0.0 {
            reason = format!("it would have to act the other way: {reason}");
        }
        (
            Candidate {
                effect: effect.clone(),
                score,
                p_value: chi2_p(score, 1),
                amplitude,
                remaining_chi2: (self.chi2_theta - score).max(0.0),
                identifiability,
                match_cosine,
                reason,
            },
            s_off,
        )
    }
}

/// Predictions of `variants` for sensing, each run on the first replicate only and read
/// against the model's run of the same seed: a variant's prediction is the model's (over
/// all its replicates) plus the paired change, its own first replicate minus the model's.
/// With one replicate the pairing is the plain prediction. Returns the model's own
/// prediction too.
type Sensed = (
    Vec<PointPrediction>,
    Vec<Result<Vec<PointPrediction>, String>>,
);
fn sense_paired(
    engine: &Engine<'_>,
    model: &Variant,
    variants: &[Variant],
    points: &[Point],
) -> Result<Sensed, RunError> {
    let all = engine.model.settings.replicates;
    let mut batch = vec![model.clone(), model.clone()];
    batch.extend(variants.iter().cloned());
    let mut replicates = vec![all, 1];
    replicates.extend(std::iter::repeat_n(1, variants.len()));
    let mut each = engine.predict_replicates(&batch, &replicates, points)?;
    let sensed = each.split_off(2);
    let first = each.pop().expect("two model predictions");
    let full = each.pop().expect("two model predictions");
    let (full, first) = match (full, first) {
        (Ok(full), Ok(first)) => (full, first),
        (Err(e), _) | (_, Err(e)) => {
            return Err(RunError::Failed(format!("{}: {e}", model.label)));
        }
    };
    let sensed = sensed
        .into_iter()
        .map(|r| {
            r.map(|own| {
                own.iter()
                    .zip(&first)
                    .zip(&full)
                    .map(|((own, first), full)| {
                        own.iter()
                            .map(|(name, x)| {
                                let (f, m) = (&first[name], &full[name]);
                                let paired = Prediction {
                                    mean: m.mean + (x.mean - f.mean),
                                    sd: m.sd,
                                    n: x.n,
                                };
                                (name.clone(), paired)
                            })
                            .collect()
                    })
                    .collect()
            })
        })
        .collect();
    Ok((full, sensed))
}

/// A candidate whose runs failed.
fn unevaluated(effect: &EffectSetting, error: &str) -> Candidate {
    let first = error.lines().nth(1).unwrap_or(error).trim().to_string();
    Candidate {
        effect: effect.clone(),
        score: f64::NAN,
        p_value: f64::NAN,
        amplitude: f64::NAN,
        remaining_chi2: f64::INFINITY,
        identifiability: 0.0,
        match_cosine: 0.0,
        reason: format!("not evaluated: {first}"),
    }
}

/// A plain-language reason: how the residual and the effect's change run over the
/// condition that varies most among the rows where the effect acts.
fn reason_for(
    effect: &EffectSetting,
    c: &Comparison,
    change: &DVector<f64>,
    amplitude: f64,
    cosine: f64,
    signature: f64,
) -> String {
    let name = effect.schema.name.replace('_', " ");
    if signature == 0.0 {
        return format!("{name} changes nothing these data measure");
    }
    // The observable (with its experiment) where the effect's relative change is largest.
    let mut best: Option<(usize, f64)> = None;
    for (k, r) in c.residuals.iter().enumerate() {
        let rel = (change[k] / r.measured.value).abs();
        if best.is_none_or(|(_, b)| rel > b) {
            best = Some((k, rel));
        }
    }
    let (k, _) = best.expect("rows exist");
    let key = (
        &c.residuals[k].measured.experiment,
        &c.residuals[k].measured.observable,
    );
    let rows: Vec<usize> = (0..c.residuals.len())
        .filter(|&i| {
            (
                &c.residuals[i].measured.experiment,
                &c.residuals[i].measured.observable,
            ) == key
        })
        .collect();
    let pct = |x: f64| format!("{} %", significant(100.0 * x, 2));
    let verb = |x: f64| if x >= 0.0 { "raises" } else { "lowers" };
    let short = |x: f64| if x >= 0.0 { "over" } else { "short of" };
    let fit = if cosine > 0.9 {
        "the same pattern"
    } else if cosine > 0.5 {
        "part of the pattern"
    } else if cosine > 0.0 {
        "little of the pattern"
    } else {
        "against the pattern"
    };
    // A numeric condition that varies over these rows.
    let column = c.residuals[rows[0]]
        .measured
        .conditions
        .keys()
        .find(|col| {
            let vals: Vec<f64> = rows
                .iter()
                .filter_map(|&i| c.residuals[i].measured.conditions.get(*col)?.parse().ok())
                .collect();
            vals.len() == rows.len() && vals.iter().any(|v| *v != vals[0])
        })
        .cloned();
    let (obs, exp) = (key.1, key.0);
    match column {
        Some(col) => {
            let value =
                |i: usize| -> f64 { c.residuals[i].measured.conditions[&col].parse().unwrap() };
            let lo = *rows
                .iter()
                .min_by(|&&a, &&b| value(a).partial_cmp(&value(b)).unwrap())
                .unwrap();
            let hi = *rows
                .iter()
                .max_by(|&&a, &&b| value(a).partial_cmp(&value(b)).unwrap())
                .unwrap();
            let resid = |i: usize| -(c.residuals[i].residual) / c.residuals[i].measured.value;
            let eff = |i: usize| change[i] / c.residuals[i].measured.value;
            format!(
                "the model is {} the measured {exp} {obs} by {} at {col} {} and {} at {}; {name} {} it by {} and {} there (at amplitude {} it fits {}, match {})",
                short(-resid(lo)),
                pct(resid(lo).abs()),
                c.residuals[lo].measured.conditions[&col],
                pct(resid(hi).abs()),
                c.residuals[hi].measured.conditions[&col],
                verb(eff(hi)),
                pct(eff(lo).abs()),
                pct(eff(hi).abs()),
                significant(amplitude, 2),
                fit,
                significant(cosine, 2)
            )
        }
        None => {
            let resid = -(c.residuals[k].residual) / c.residuals[k].measured.value;
            format!(
                "the model's {exp} {obs} is {} the measured by {}; {name} {} it by {} (at amplitude {} it fits {}, match {})",
                short(-resid),
                pct(resid.abs()),
                verb(change[k]),
                pct((change[k] / c.residuals[k].measured.value).abs()),
                significant(amplitude, 2),
                fit,
                significant(cosine, 2)
            )
        }
    }
}

/// Which unmeasured observable, at a measured condition, separates two candidates.
#[allow(clippy::too_many_arguments)]
fn separating(
    a: &Candidate,
    b: &Candidate,
    cosine: f64,
    points: &[Point],
    measurements: &Measurements,
    model: &[PointPrediction],
    (with_a, probe_a): (&[PointPrediction], f64),
    (with_b, probe_b): (&[PointPrediction], f64),
) -> String {
    let (na, nb) = (a.effect.schema.name, b.effect.schema.name);
    let mut best: Option<(f64, String)> = None;
    for (k, point) in points.iter().enumerate() {
        for (obs, base) in &model[k] {
            let measured = measurements
                .rows
                .iter()
                .any(|r| point_of(points, r) == k && &r.observable == obs);
            if measured || base.mean == 0.0 {
                continue;
            }
            let da = a.amplitude / probe_a * (with_a[k][obs].mean - base.mean) / base.mean;
            let db = b.amplitude / probe_b * (with_b[k][obs].mean - base.mean) / base.mean;
            let gap = (da - db).abs();
            if best.as_ref().is_none_or(|(g, _)| gap > *g) {
                best = Some((
                    gap,
                    format!(
                        "measuring {obs} at {} would separate them: at their fitted strengths {na} moves it by {} % and {nb} by {} %",
                        point.label(),
                        significant(100.0 * da, 2),
                        significant(100.0 * db, 2)
                    ),
                ));
            }
        }
    }
    format!(
        "these data cannot tell {na} and {nb} apart (their signatures, net of the parameters, are parallel: cos {}); {}",
        significant(cosine, 3),
        best.map_or_else(
            || "no unmeasured observable of these experiments separates them: measure at other conditions".to_string(),
            |(_, s)| s
        )
    )
}

/// A real re-calibration by Levenberg–Marquardt: θ (and the effect's amplitude, started at
/// `effect.1`) moved to lower χ², each trial point run over all replicates. The Jacobian
/// is not re-differenced at every iteration: it starts from the sensed one (`jacobian`, the
/// rows' change per unit of each normalised parameter and of the amplitude, found in the
/// sensing round) and each trial point updates it (Broyden's rank-one secant), so an
/// iteration costs one variant's runs, not one per fitted dimension plus one.
/// What every re-calibration of a diagnosis fits to: the measurements (held-out rows
/// removed), their points, and the scatter pooled over all runs so far.
struct FitTarget<'a> {
    measurements: &'a Measurements,
    points: &'a [Point],
    pool: &'a RefCell<ScatterPool>,
}

fn refit(
    engine: &Engine<'_>,
    target: &FitTarget<'_>,
    baseline: &Variant,
    effect: Option<(&EffectSetting, f64)>,
    jacobian: DMatrix<f64>,
    iterations: usize,
) -> Result<Refit, RunError> {
    let FitTarget {
        measurements,
        points,
        pool,
    } = *target;
    let model = engine.model;
    let unreported = model.settings.unreported_uncertainty;
    let p = model.parameters.len();
    let dims = p + usize::from(effect.is_some());
    assert_eq!(jacobian.ncols(), dims, "one column per fitted dimension");
    let make = |x: &[f64], label: &str| -> Variant {
        let mut v = Variant {
            label: label.to_string(),
            values: actual(model, &x[..p]),
            effects: baseline.effects.clone(),
        };
        if let Some((e, _)) = effect {
            v.effects.push(e.at_amplitude(x[p]));
        }
        v
    };
    let amplitudes = effect.map(|(e, _)| e.amplitude_range());
    let clamp = |x: &mut [f64]| {
        for u in x[..p].iter_mut() {
            *u = u.clamp(0.0, 1.0);
        }
        if let Some((lo, hi)) = amplitudes {
            x[p] = x[p].clamp(lo, hi);
        }
    };
    let tag = effect.map_or("refit".to_string(), |(e, _)| {
        format!("refit + {}", e.schema.name)
    });
    // Every comparison is read with the scatter pooled so far, the best point's again before
    // each trial is judged against it, so both face the same σ.
    let judge = |pred: &[PointPrediction]| {
        Comparison::of(
            measurements,
            points,
            &pool.borrow().pooled(points, pred),
            unreported,
        )
    };
    type Evaluated = (Vec<PointPrediction>, DVector<f64>);
    let evaluate = |x: &[f64], label: &str| -> Result<Result<Evaluated, String>, RunError> {
        let variant = make(x, label);
        let mut each = engine.predict_each(std::slice::from_ref(&variant), points)?;
        Ok(each.remove(0).map(|pred| {
            pool.borrow_mut().add(&variant, points, &pred);
            let f = row_vector(&judge(&pred), &pred);
            (pred, f)
        }))
    };
    let mut x: Vec<f64> = normalised(model, &baseline.values);
    if let Some((_, a0)) = effect {
        x.push(if a0.is_finite() { a0 } else { 1.0 });
    }
    clamp(&mut x);
    // The start; one the solver cannot run (an effect too strong for the time step) has its
    // amplitude halved, a few times.
    let mut start_tries = 0;
    let (mut best_pred, mut best_f) = loop {
        match evaluate(&x, &format!("{tag} 0"))? {
            Ok(found) => break found,
            Err(_) if effect.is_some() && start_tries < 4 => {
                start_tries += 1;
                x[p] *= 0.5;
            }
            Err(e) => {
                return Err(RunError::Failed(format!(
                    "{tag}: the starting point fails: {e}"
                )))
            }
        }
    };
    let mut best_x = x;
    let mut jac = jacobian;
    let debug = std::env::var_os("DIBBLE_DEBUG_REFIT").is_some();
    if debug {
        eprintln!("{tag} 0: x {best_x:?} chi2 {}", judge(&best_pred).chi2());
    }
    if let Some((_, hi)) = amplitudes {
        // An effect's response is far from linear in its strength (a yield pressure
        // saturates): its column is differenced here, at the start, not taken from the
        // secant through absent; θ's columns from the sensing round serve.
        let h = 0.1 * best_x[p].abs().max(0.5);
        let h = if best_x[p] + h > hi { -h } else { h };
        let mut stepped = best_x.clone();
        stepped[p] += h;
        if let Ok((_, f)) = evaluate(&stepped, &format!("{tag} 0 d{p}"))? {
            jac.set_column(p, &((f - &best_f) / h));
        }
    }
    let mut lambda: f64 = 1e-2;
    // How far a step may go, as a share of the trust box (0.25 of θ's range; the effect's
    // amplitude by its own size): halved by a step that fails or does not improve.
    let mut reach = 1.0;
    for it in 1..=iterations {
        if dims == 0 {
            break;
        }
        // The damped Gauss–Newton step from the best point, in the rows' own weights.
        let best_c = judge(&best_pred);
        let n = best_c.residuals.len();
        let sqrt_w = DVector::from_iterator(n, best_c.residuals.iter().map(|r| 1.0 / r.sigma));
        let y = DVector::from_iterator(n, best_c.residuals.iter().map(|r| r.measured.value));
        let b = (&y - &best_f).component_mul(&sqrt_w);
        let mut jw = jac.clone();
        for j in 0..dims {
            let col = jac.column(j).component_mul(&sqrt_w);
            jw.set_column(j, &col);
        }
        let jtj = jw.transpose() * &jw;
        let damped = &jtj + DMatrix::from_diagonal(&jtj.diagonal().map(|d| lambda * d.max(1e-12)));
        let rhs = jw.transpose() * &b;
        let delta = damped
            .clone()
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| least_squares(&damped, &rhs));
        let limits: Vec<f64> = (0..dims)
            .map(|j| {
                reach
                    * if j < p {
                        0.25
                    } else {
                        best_x[p].abs().max(0.5)
                    }
            })
            .collect();
        let shrink = delta
            .iter()
            .zip(&limits)
            .map(|(d, l)| if d.abs() > *l { l / d.abs() } else { 1.0 })
            .fold(1.0, f64::min);
        let mut trial: Vec<f64> = best_x
            .iter()
            .zip(delta.iter())
            .map(|(u, d)| u + shrink * d)
            .collect();
        clamp(&mut trial);
        let dx = DVector::from_iterator(dims, trial.iter().zip(&best_x).map(|(t, b)| t - b));
        if dx.norm() < 1e-9 {
            if debug {
                eprintln!("{tag} {it}: no step from {best_x:?}");
            }
            // Against the bounds, or at the minimum of the secant model: nowhere to go.
            break;
        }
        match evaluate(&trial, &format!("{tag} {it}"))? {
            Ok((pred, f)) => {
                let (c, best_c) = (judge(&pred), judge(&best_pred));
                // Broyden: the secant through the best point and the trial one.
                let predicted = &jac * &dx;
                let correction = (&f - &best_f - predicted) * dx.transpose() / dx.norm_squared();
                jac += correction;
                let improved = c.chi2() < best_c.chi2();
                if debug {
                    eprintln!(
                        "{tag} {it}: x {trial:?} chi2 {} improved {improved}",
                        c.chi2()
                    );
                }
                if improved {
                    best_x = trial;
                    best_pred = pred;
                    best_f = f;
                    lambda = (lambda * 0.3).max(1e-6);
                    reach = (2.0 * reach).min(1.0);
                } else {
                    lambda *= 10.0;
                    reach *= 0.5;
                }
            }
            // A point the solver cannot run is no better than the best: a shorter step.
            Err(e) => {
                if debug {
                    eprintln!("{tag} {it}: x {trial:?} fails: {e}");
                }
                lambda *= 10.0;
                reach *= 0.5;
            }
        }
    }
    Ok(Refit {
        variant: make(&best_x, &tag),
        comparison: judge(&best_pred),
        predictions: best_pred,
        fitted: dims,
        held_out: None,
    })
}

/// Predicts the held-out measurements with the refit of θ alone and with each confirmation's
/// refit (one batch), and withdraws a confirmation whose effect does not lower their χ².
fn judge_held_out(
    engine: &Engine<'_>,
    held: &Measurements,
    diagnosis: &mut Diagnosis,
    pool: &RefCell<ScatterPool>,
) -> Result<(), RunError> {
    let Some(theta_only) = diagnosis.recalibrated.as_mut() else {
        return Ok(());
    };
    let points = points_of(held);
    let mut variants = vec![theta_only.variant.clone()];
    variants.extend(
        diagnosis
            .confirmations
            .iter()
            .map(|c| c.with_effect.variant.clone()),
    );
    let predictions = engine.predict_each(&variants, &points)?;
    for (v, p) in variants.iter().zip(&predictions) {
        if let Ok(p) = p {
            pool.borrow_mut().add(v, &points, p);
        }
    }
    let unreported = engine.model.settings.unreported_uncertainty;
    let pool = pool.borrow();
    let mut judged = predictions.into_iter().map(|r| {
        r.map(|p| Comparison::of(held, &points, &pool.pooled(&points, &p), unreported))
            .map_err(RunError::Failed)
    });
    let theta_held = judged.next().expect("θ alone first")?;
    let theta_chi2 = theta_held.chi2();
    theta_only.held_out = Some(theta_held);
    for (c, comparison) in diagnosis.confirmations.iter_mut().zip(judged) {
        let comparison = comparison?;
        c.confirmed &= comparison.chi2() < theta_chi2;
        c.with_effect.held_out = Some(comparison);
    }
    Ok(())
}

/// ", predicting the k held-out values with χ² X" when some were held out.
fn held_out_text(r: &Refit) -> String {
    r.held_out.as_ref().map_or(String::new(), |h| {
        format!(
            ", predicting the {} held-out values with χ² {}",
            h.residuals.len(),
            significant(h.chi2(), 3)
        )
    })
}

/// The Markdown report of a diagnosis.
pub fn report(model: &ComparisonModel, m: &Measurements, d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Diagnosis of {} against {}\n", model.name, m.file);
    let _ = writeln!(s, "**{}**\n", d.verdict_text);
    let _ = writeln!(
        s,
        "The model as it stands: {}. Re-fitting its parameters (linearised): χ² {}.\n",
        super::compare::summary_line(&d.baseline),
        significant(d.chi2_recalibrated_linear, 3)
    );
    let _ = writeln!(
        s,
        "| rank | effect | score T | p | χ² left | amplitude | identifiability | why |\n|---|---|---|---|---|---|---|---|"
    );
    for (k, c) in d.candidates.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            k + 1,
            c.effect.schema.name,
            significant(c.score, 3),
            significant(c.p_value, 2),
            significant(c.remaining_chi2, 3),
            significant(c.amplitude, 3),
            significant(c.identifiability, 2),
            c.reason
        );
    }
    if !d.confusable.is_empty() {
        let _ = writeln!(s, "\nEffects these data cannot tell apart:\n");
        for line in &d.confusable {
            let _ = writeln!(s, "- {line}");
        }
    }
    if let Some(r) = &d.recalibrated {
        let _ = writeln!(
            s,
            "\nRe-calibrated without a new effect (DEM runs): χ² {}{} — {}.",
            significant(r.comparison.chi2(), 3),
            held_out_text(r),
            super::compare::describe_variant(model, &r.variant).replace("  \n", "; ")
        );
    }
    for c in &d.confirmations {
        let _ = writeln!(
            s,
            "\nConfirmation of {}: re-calibrated with it, χ² {} (AICc {}){}, F = {}, p = {} → {}. {}.",
            c.effect,
            significant(c.with_effect.comparison.chi2(), 3),
            significant(c.with_effect.aicc(), 3),
            held_out_text(&c.with_effect),
            significant(c.f_statistic, 3),
            significant(c.p_value, 2),
            if c.confirmed { "confirmed" } else { "not confirmed" },
            super::compare::describe_variant(model, &c.with_effect.variant).replace("  \n", "; ")
        );
    }
    let _ = writeln!(
        s,
        "\nScore T: the χ² an effect removes at its best amplitude once the model's own parameters are re-fitted (linearised; χ²₁ when the effect is absent). χ² left: what would remain. Identifiability: the share of the effect's signature the parameters cannot mimic (1: none of it). Amplitude: 0 absent, 1 the effect's typical strength."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_leaves_what_the_columns_cannot_make() {
        let a = DMatrix::from_column_slice(3, 1, &[1.0, 1.0, 1.0]);
        let v = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        let off = project_off(&a, &v);
        assert!((off - DVector::from_vec(vec![-1.0, 0.0, 1.0])).norm() < 1e-12);
        assert!(chi2_p(0.0, 3) > 0.999 && chi2_p(30.0, 3) < 1e-5);
    }
}
