//! Derringer–Suich desirability, a deterministic optimiser of the overall desirability
//! over the coded factor box, and the feasible set: the factor combinations whose
//! predicted responses all lie within tolerance of their targets.
//!
//! With fewer targets than factors the "optimum" is one member of a whole set of
//! equally good combinations. [`feasible_set`] samples that set and states, per factor,
//! whether the targets pin the factor down or leave it free.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::fmt;

use super::design::latin_hypercube_unit;
use super::rsm::RsmFit;

/// Anything that predicts a response at a coded factor point.
pub trait ResponseSurface {
    /// Predicted response at `coded`.
    fn predict(&self, coded: &[f64]) -> f64;
}

impl ResponseSurface for RsmFit {
    fn predict(&self, coded: &[f64]) -> f64 {
        RsmFit::predict(self, coded)
    }
}

/// A closure as a response surface.
pub struct FnSurface<F>(pub F);

impl<F: Fn(&[f64]) -> f64> ResponseSurface for FnSurface<F> {
    fn predict(&self, coded: &[f64]) -> f64 {
        (self.0)(coded)
    }
}

/// What a response should do, with the Derringer–Suich shape exponents.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Goal {
    /// Hit `target` inside [low, high]: d = ((y−L)/(T−L))^s below T, ((U−y)/(U−T))^t
    /// above, 0 outside.
    Target {
        /// L.
        low: f64,
        /// T.
        target: f64,
        /// U.
        high: f64,
        /// Exponent below the target.
        s: f64,
        /// Exponent above the target.
        t: f64,
    },
    /// Larger is better: d = ((y−L)/(U−L))^r, 0 below L, 1 above U.
    Maximize {
        /// L.
        low: f64,
        /// U.
        high: f64,
        /// Exponent r.
        exponent: f64,
    },
    /// Smaller is better: d = ((U−y)/(U−L))^r, 1 below L, 0 above U.
    Minimize {
        /// L.
        low: f64,
        /// U.
        high: f64,
        /// Exponent r.
        exponent: f64,
    },
}

impl Goal {
    /// A target goal with linear sides (s = t = 1) and the band target ± tolerance.
    pub fn target_within(target: f64, tolerance: f64) -> Self {
        Goal::Target {
            low: target - tolerance,
            target,
            high: target + tolerance,
            s: 1.0,
            t: 1.0,
        }
    }

    /// Individual desirability d ∈ [0, 1] of response value `y`.
    pub fn desirability(&self, y: f64) -> f64 {
        if !y.is_finite() {
            return 0.0;
        }
        let d = match *self {
            Goal::Target {
                low,
                target,
                high,
                s,
                t,
            } => {
                if y < low || y > high {
                    0.0
                } else if y <= target {
                    if target > low {
                        ((y - low) / (target - low)).powf(s)
                    } else {
                        1.0
                    }
                } else if high > target {
                    ((high - y) / (high - target)).powf(t)
                } else {
                    1.0
                }
            }
            Goal::Maximize {
                low,
                high,
                exponent,
            } => {
                if y <= low {
                    0.0
                } else if y >= high {
                    1.0
                } else {
                    ((y - low) / (high - low)).powf(exponent)
                }
            }
            Goal::Minimize {
                low,
                high,
                exponent,
            } => {
                if y <= low {
                    1.0
                } else if y >= high {
                    0.0
                } else {
                    ((high - y) / (high - low)).powf(exponent)
                }
            }
        };
        d.clamp(0.0, 1.0)
    }

    /// How far `y` lies outside the range where d > 0, in units of that range's width.
    /// Zero inside. Gives the optimiser a slope where the desirability is flat zero.
    pub fn shortfall(&self, y: f64) -> f64 {
        let (low, high, width) = match *self {
            Goal::Target { low, high, .. } => (low, high, high - low),
            Goal::Maximize { low, high, .. } => (low, f64::INFINITY, high - low),
            Goal::Minimize { low, high, .. } => (f64::NEG_INFINITY, high, high - low),
        };
        let width = width.abs().max(1e-300);
        if !y.is_finite() {
            return f64::MAX.sqrt();
        }
        ((low - y).max(0.0) + (y - high).max(0.0)) / width
    }
}

/// A goal for one response, with its importance r_i in the overall desirability.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResponseGoal {
    /// Response name.
    pub name: String,
    /// The goal.
    pub goal: Goal,
    /// Weight r_i > 0.
    pub importance: f64,
}

/// Overall desirability D = (Π d_i^{r_i})^{1/Σ r_i}, zero if any d_i is zero.
pub fn overall_desirability(desirabilities: &[f64], importances: &[f64]) -> f64 {
    let total_weight: f64 = importances.iter().sum();
    if desirabilities.is_empty() || total_weight <= 0.0 {
        return 0.0;
    }
    if desirabilities.iter().any(|d| *d <= 0.0) {
        return 0.0;
    }
    let log_sum: f64 = desirabilities
        .iter()
        .zip(importances)
        .map(|(d, r)| r * d.ln())
        .sum();
    (log_sum / total_weight).exp()
}

/// A rectangular region of coded factor space.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchBox {
    /// Lower corner.
    pub low: Vec<f64>,
    /// Upper corner.
    pub high: Vec<f64>,
}

impl SearchBox {
    /// The coded design box [−1, 1]^k.
    pub fn coded(k: usize) -> Self {
        Self {
            low: vec![-1.0; k],
            high: vec![1.0; k],
        }
    }

    /// Number of factors.
    pub fn dimensions(&self) -> usize {
        self.low.len()
    }

    fn clamp(&self, x: &mut [f64]) {
        for ((v, lo), hi) in x.iter_mut().zip(&self.low).zip(&self.high) {
            *v = v.clamp(*lo, *hi);
        }
    }

    fn point_at_unit(&self, unit: &[f64]) -> Vec<f64> {
        unit.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(u, (lo, hi))| lo + u * (hi - lo))
            .collect()
    }

    fn validate(&self) -> Result<(), String> {
        if self.low.is_empty() || self.low.len() != self.high.len() {
            return Err("search box needs matching, non-empty corners".to_string());
        }
        if self
            .low
            .iter()
            .zip(&self.high)
            .any(|(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo < hi))
        {
            return Err("search box corners must be finite with low < high".to_string());
        }
        Ok(())
    }
}

/// Settings of the desirability optimiser.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizerOptions {
    /// Points of the Latin-hypercube screen of the box.
    pub screen_points: usize,
    /// Best screen points refined by Nelder–Mead.
    pub starts: usize,
    /// Nelder–Mead iteration cap per start.
    pub max_iterations: usize,
    /// Seed of the screen.
    pub seed: u64,
}

impl Default for OptimizerOptions {
    fn default() -> Self {
        Self {
            screen_points: 2000,
            starts: 16,
            max_iterations: 600,
            seed: 1,
        }
    }
}

/// Best point found by [`maximise_desirability`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Optimum {
    /// Coded factor values.
    pub coded: Vec<f64>,
    /// Predicted responses.
    pub responses: Vec<f64>,
    /// Individual desirabilities.
    pub desirabilities: Vec<f64>,
    /// Overall desirability D.
    pub overall: f64,
}

fn evaluate(
    surfaces: &[&dyn ResponseSurface],
    goals: &[ResponseGoal],
    x: &[f64],
) -> (Vec<f64>, Vec<f64>, f64) {
    let responses: Vec<f64> = surfaces.iter().map(|s| s.predict(x)).collect();
    let desirabilities: Vec<f64> = responses
        .iter()
        .zip(goals)
        .map(|(y, g)| g.goal.desirability(*y))
        .collect();
    let importances: Vec<f64> = goals.iter().map(|g| g.importance).collect();
    let overall = overall_desirability(&desirabilities, &importances);
    (responses, desirabilities, overall)
}

/// Maximises the overall desirability of `goals` on `surfaces` over `bounds`.
///
/// Deterministic: a seeded Latin-hypercube screen (plus the box centre) picks the best
/// starts, each refined by a bounded Nelder–Mead. Where D is zero the search follows
/// the responses' distance from their acceptable ranges instead.
pub fn maximise_desirability(
    surfaces: &[&dyn ResponseSurface],
    goals: &[ResponseGoal],
    bounds: &SearchBox,
    options: &OptimizerOptions,
) -> Result<Optimum, String> {
    bounds.validate()?;
    if surfaces.len() != goals.len() || goals.is_empty() {
        return Err(format!(
            "{} surfaces for {} goals: need one surface per goal, at least one",
            surfaces.len(),
            goals.len()
        ));
    }
    if goals
        .iter()
        .any(|g| !(g.importance.is_finite() && g.importance > 0.0))
    {
        return Err("every importance must be positive".to_string());
    }
    let score = |x: &[f64]| -> f64 {
        let (responses, _, overall) = evaluate(surfaces, goals, x);
        let shortfall: f64 = responses
            .iter()
            .zip(goals)
            .map(|(y, g)| g.goal.shortfall(*y))
            .sum();
        overall - shortfall
    };
    let k = bounds.dimensions();
    let mut candidates: Vec<(f64, Vec<f64>)> = std::iter::once(bounds.point_at_unit(&vec![0.5; k]))
        .chain(
            latin_hypercube_unit(k, options.screen_points.max(1), options.seed)
                .iter()
                .map(|u| bounds.point_at_unit(u)),
        )
        .map(|x| (score(&x), x))
        .collect();
    // Stable sort keeps the order deterministic among equal scores.
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best: Option<(f64, Vec<f64>)> = None;
    for (_, start) in candidates.into_iter().take(options.starts.max(1)) {
        let (value, x) = nelder_mead_maximise(&score, &start, bounds, options.max_iterations);
        if best.as_ref().is_none_or(|(b, _)| value > *b) {
            best = Some((value, x));
        }
    }
    let (_, coded) = best.ok_or("optimiser found no point")?;
    let (responses, desirabilities, overall) = evaluate(surfaces, goals, &coded);
    Ok(Optimum {
        coded,
        responses,
        desirabilities,
        overall,
    })
}

/// Bounded Nelder–Mead (vertices are clamped to the box). Returns (best value, point).
fn nelder_mead_maximise(
    objective: &dyn Fn(&[f64]) -> f64,
    start: &[f64],
    bounds: &SearchBox,
    max_iterations: usize,
) -> (f64, Vec<f64>) {
    let k = start.len();
    let cost = |x: &[f64]| -objective(x);
    let mut simplex: Vec<Vec<f64>> = vec![start.to_vec()];
    for i in 0..k {
        let mut vertex = start.to_vec();
        let step = 0.1 * (bounds.high[i] - bounds.low[i]);
        // Step inwards when the start sits on the upper face.
        vertex[i] += if vertex[i] + step <= bounds.high[i] {
            step
        } else {
            -step
        };
        bounds.clamp(&mut vertex);
        simplex.push(vertex);
    }
    let mut costs: Vec<f64> = simplex.iter().map(|v| cost(v)).collect();
    for _ in 0..max_iterations {
        let mut order: Vec<usize> = (0..=k).collect();
        order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        costs = order.iter().map(|&i| costs[i]).collect();
        let size = simplex[1..]
            .iter()
            .flat_map(|v| v.iter().zip(&simplex[0]).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        if (costs[k] - costs[0]).abs() <= 1e-12 && size <= 1e-9 {
            break;
        }
        let centroid: Vec<f64> = (0..k)
            .map(|d| simplex[..k].iter().map(|v| v[d]).sum::<f64>() / k as f64)
            .collect();
        let along = |factor: f64| -> Vec<f64> {
            let mut point: Vec<f64> = centroid
                .iter()
                .zip(&simplex[k])
                .map(|(c, w)| c + factor * (c - w))
                .collect();
            bounds.clamp(&mut point);
            point
        };
        let reflected = along(1.0);
        let reflected_cost = cost(&reflected);
        if reflected_cost < costs[0] {
            let expanded = along(2.0);
            let expanded_cost = cost(&expanded);
            if expanded_cost < reflected_cost {
                simplex[k] = expanded;
                costs[k] = expanded_cost;
            } else {
                simplex[k] = reflected;
                costs[k] = reflected_cost;
            }
            continue;
        }
        if reflected_cost < costs[k - 1] {
            simplex[k] = reflected;
            costs[k] = reflected_cost;
            continue;
        }
        let contracted = if reflected_cost < costs[k] {
            along(0.5)
        } else {
            along(-0.5)
        };
        let contracted_cost = cost(&contracted);
        if contracted_cost < costs[k].min(reflected_cost) {
            simplex[k] = contracted;
            costs[k] = contracted_cost;
            continue;
        }
        // Shrink towards the best vertex.
        for i in 1..=k {
            let shrunk: Vec<f64> = simplex[i]
                .iter()
                .zip(&simplex[0])
                .map(|(v, b)| b + 0.5 * (v - b))
                .collect();
            costs[i] = cost(&shrunk);
            simplex[i] = shrunk;
        }
    }
    let best = (0..=k)
        .min_by(|&a, &b| costs[a].total_cmp(&costs[b]))
        .unwrap_or(0);
    (-costs[best], simplex[best].clone())
}

/// A response target with its tolerance: feasible means |ŷ − value| ≤ tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetBand {
    /// Response name.
    pub name: String,
    /// Target value.
    pub value: f64,
    /// Half-width of the accepted band (> 0).
    pub tolerance: f64,
}

/// Settings of the feasible-set sampler.
#[derive(Debug, Clone, PartialEq)]
pub struct FeasibleOptions {
    /// Latin-hypercube start points, each pulled onto the feasible set.
    pub samples: usize,
    /// Seed of the start points.
    pub seed: u64,
    /// A factor whose feasible range covers less than this fraction of the box is
    /// called determined.
    pub determined_below: f64,
    /// A factor whose feasible range covers more than this fraction of the box is
    /// called not determined.
    pub undetermined_above: f64,
    /// Iteration cap of each pull onto the feasible set.
    pub max_iterations: usize,
}

impl Default for FeasibleOptions {
    fn default() -> Self {
        Self {
            samples: 4000,
            seed: 1,
            determined_below: 0.25,
            undetermined_above: 0.75,
            max_iterations: 40,
        }
    }
}

/// Whether the targets pin a factor down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Determination {
    /// The feasible range is a small part of the box.
    Determined,
    /// The feasible range is a sizeable part of the box.
    PartlyDetermined,
    /// Nearly any value of the factor fits the targets.
    NotDetermined,
    /// No feasible point was found at all.
    NoFeasiblePoint,
}

impl fmt::Display for Determination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Determination::Determined => "determined by the targets",
            Determination::PartlyDetermined => "only partly determined by the targets",
            Determination::NotDetermined => "not determined by the targets",
            Determination::NoFeasiblePoint => "no feasible point found",
        })
    }
}

/// Extent of the feasible set along one factor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorExtent {
    /// Factor name.
    pub factor: String,
    /// Smallest feasible coded value.
    pub coded_min: f64,
    /// Largest feasible coded value.
    pub coded_max: f64,
    /// (max − min) as a fraction of the box width.
    pub coverage: f64,
    /// Verdict from the coverage.
    pub determination: Determination,
}

/// A deterministic sample of the feasible set and its extents.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FeasibleSet {
    /// Feasible coded points.
    pub points: Vec<Vec<f64>>,
    /// Predicted responses at each point.
    pub responses: Vec<Vec<f64>>,
    /// Start points tried.
    pub tried: usize,
    /// Extent along each factor.
    pub extents: Vec<FactorExtent>,
}

/// Samples the combinations inside `bounds` whose predictions all lie within their
/// target bands.
///
/// Latin-hypercube start points are each pulled onto the set by damped minimum-norm
/// Gauss–Newton steps (the smallest move that meets the targets), so the sample spreads
/// along the whole set; it is not uniform on it. Only points that satisfy every band
/// are kept.
pub fn feasible_set(
    surfaces: &[&dyn ResponseSurface],
    targets: &[TargetBand],
    factor_names: &[String],
    bounds: &SearchBox,
    options: &FeasibleOptions,
) -> Result<FeasibleSet, String> {
    bounds.validate()?;
    let k = bounds.dimensions();
    if factor_names.len() != k {
        return Err(format!(
            "{} factor names for {k} factors",
            factor_names.len()
        ));
    }
    if surfaces.len() != targets.len() || targets.is_empty() {
        return Err("need one surface per target, at least one".to_string());
    }
    if let Some(bad) = targets
        .iter()
        .find(|t| !(t.tolerance > 0.0 && t.value.is_finite()))
    {
        return Err(format!(
            "target `{}` needs a finite value and a positive tolerance",
            bad.name
        ));
    }
    let scaled_residuals = |x: &[f64]| -> Vec<f64> {
        surfaces
            .iter()
            .zip(targets)
            .map(|(s, t)| (s.predict(x) - t.value) / t.tolerance)
            .collect()
    };
    let mut points = Vec::new();
    let mut responses = Vec::new();
    let starts = latin_hypercube_unit(k, options.samples, options.seed);
    for unit in &starts {
        let start = bounds.point_at_unit(unit);
        if let Some(point) = pull_onto_band(&scaled_residuals, start, bounds, options) {
            responses.push(surfaces.iter().map(|s| s.predict(&point)).collect());
            points.push(point);
        }
    }
    let extents = (0..k)
        .map(|d| {
            let width = bounds.high[d] - bounds.low[d];
            let (min, max) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, p| {
                    (acc.0.min(p[d]), acc.1.max(p[d]))
                });
            let coverage = if points.is_empty() {
                0.0
            } else {
                (max - min) / width
            };
            let determination = if points.is_empty() {
                Determination::NoFeasiblePoint
            } else if coverage < options.determined_below {
                Determination::Determined
            } else if coverage > options.undetermined_above {
                Determination::NotDetermined
            } else {
                Determination::PartlyDetermined
            };
            FactorExtent {
                factor: factor_names[d].clone(),
                coded_min: min,
                coded_max: max,
                coverage,
                determination,
            }
        })
        .collect();
    Ok(FeasibleSet {
        points,
        responses,
        tried: starts.len(),
        extents,
    })
}

/// Moves `x` by damped minimum-norm steps until every scaled residual is within ±0.9
/// (a margin inside the ±1 band); returns the point if it ends inside the band.
fn pull_onto_band(
    scaled_residuals: &dyn Fn(&[f64]) -> Vec<f64>,
    mut x: Vec<f64>,
    bounds: &SearchBox,
    options: &FeasibleOptions,
) -> Option<Vec<f64>> {
    let k = x.len();
    let worst = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut residuals = scaled_residuals(&x);
    let mut damping = 1e-6;
    for _ in 0..options.max_iterations {
        if worst(&residuals) <= 0.9 {
            break;
        }
        let m = residuals.len();
        let mut jacobian = DMatrix::zeros(m, k);
        for d in 0..k {
            let h = 1e-6 * (bounds.high[d] - bounds.low[d]);
            let mut forward = x.clone();
            forward[d] += h;
            let mut backward = x.clone();
            backward[d] -= h;
            let rf = scaled_residuals(&forward);
            let rb = scaled_residuals(&backward);
            for i in 0..m {
                jacobian[(i, d)] = (rf[i] - rb[i]) / (2.0 * h);
            }
        }
        let r = DVector::from_column_slice(&residuals);
        let current_norm = r.norm();
        let mut improved = false;
        for _ in 0..8 {
            let gram = &jacobian * jacobian.transpose() + DMatrix::identity(m, m) * damping;
            let Some(solution) = gram.lu().solve(&r) else {
                damping *= 10.0;
                continue;
            };
            let step = -(jacobian.transpose() * solution);
            let mut candidate: Vec<f64> = x.iter().zip(step.iter()).map(|(a, s)| a + s).collect();
            bounds.clamp(&mut candidate);
            let candidate_residuals = scaled_residuals(&candidate);
            let candidate_norm = DVector::from_column_slice(&candidate_residuals).norm();
            if candidate_norm.is_finite() && candidate_norm < current_norm {
                x = candidate;
                residuals = candidate_residuals;
                damping = (damping / 3.0).max(1e-12);
                improved = true;
                break;
            }
            damping *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (worst(&residuals) <= 1.0).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_desirability_shape() {
        let goal = Goal::Target {
            low: 0.0,
            target: 1.0,
            high: 3.0,
            s: 1.0,
            t: 2.0,
        };
        assert_eq!(goal.desirability(1.0), 1.0);
        assert!((goal.desirability(0.5) - 0.5).abs() < 1e-12);
        assert!((goal.desirability(2.0) - 0.25).abs() < 1e-12);
        assert_eq!(goal.desirability(3.5), 0.0);
        assert_eq!(goal.desirability(-0.1), 0.0);
    }

    #[test]
    fn overall_is_weighted_geometric_mean() {
        let d = overall_desirability(&[0.25, 1.0], &[1.0, 1.0]);
        assert!((d - 0.5).abs() < 1e-12);
        let weighted = overall_desirability(&[0.25, 1.0], &[2.0, 0.0]);
        assert!((weighted - 0.25).abs() < 1e-12);
        assert_eq!(overall_desirability(&[0.0, 1.0], &[1.0, 1.0]), 0.0);
    }
}
