//! Nelder–Mead minimisation inside a box, for objectives that are expensive to evaluate: the
//! DEM itself, without a surrogate.
//!
//! - Points are evaluated in batches (the first simplex, and the k points of a shrink, go as
//!   one batch), so a caller can run them in parallel.
//! - Every point is evaluated once: a vertex that comes back (clamping to the box makes that
//!   common) is answered from memory.
//! - The budget counts distinct evaluations; the search stops when the next step would
//!   exceed it, when the simplex is smaller than `x_tolerance` and its values agree within
//!   `f_tolerance`, or when a batch fails.
//! - Trial points outside the box are clamped onto it. Non-finite values (a failed run) are
//!   worse than any finite one.
//!
//! Coefficients are the standard ones: reflection 1, expansion 2, contraction ½, shrink ½.

use serde::Serialize;

/// Settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NelderMeadOptions {
    /// Edge of the first simplex along each axis, as a fraction of the box width.
    pub initial_step: f64,
    /// Most distinct evaluations.
    pub max_evaluations: usize,
    /// Simplex size (largest coordinate distance from the best vertex) to stop at …
    pub x_tolerance: f64,
    /// … together with this spread of its values.
    pub f_tolerance: f64,
}

impl Default for NelderMeadOptions {
    fn default() -> Self {
        Self {
            initial_step: 0.25,
            max_evaluations: 200,
            x_tolerance: 1e-6,
            f_tolerance: 1e-10,
        }
    }
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// The point.
    pub point: Vec<f64>,
    /// Its objective value.
    pub value: f64,
}

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum StopReason {
    /// Simplex small and flat.
    Converged,
    /// The budget is spent.
    Budget,
}

/// Outcome of a search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NelderMeadResult {
    /// Best point.
    pub best: Vec<f64>,
    /// Its value.
    pub best_value: f64,
    /// Every distinct evaluation in order.
    pub evaluations: Vec<Evaluation>,
    /// Iterations (reflections tried).
    pub iterations: usize,
    /// Why it stopped.
    pub stop: StopReason,
}

/// Evaluates a batch of points (one value per point, in order).
pub type BatchObjective<'a> = dyn FnMut(&[Vec<f64>]) -> Result<Vec<f64>, String> + 'a;

struct Memo<'o, 'a> {
    objective: &'o mut BatchObjective<'a>,
    evaluations: Vec<Evaluation>,
    budget: usize,
}

impl Memo<'_, '_> {
    fn known(&self, x: &[f64]) -> Option<f64> {
        self.evaluations
            .iter()
            .find(|e| {
                e.point
                    .iter()
                    .zip(x)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            })
            .map(|e| e.value)
    }

    /// Values of `points`, or None if the new ones do not fit in the budget.
    fn values(&mut self, points: &[Vec<f64>]) -> Result<Option<Vec<f64>>, String> {
        let mut fresh: Vec<Vec<f64>> = Vec::new();
        for p in points {
            if self.known(p).is_none() && !fresh.iter().any(|f| f == p) {
                fresh.push(p.clone());
            }
        }
        if self.evaluations.len() + fresh.len() > self.budget {
            return Ok(None);
        }
        if !fresh.is_empty() {
            let values = (self.objective)(&fresh)?;
            if values.len() != fresh.len() {
                return Err(format!(
                    "the objective returned {} values for {} points",
                    values.len(),
                    fresh.len()
                ));
            }
            for (point, value) in fresh.into_iter().zip(values) {
                let value = if value.is_nan() { f64::INFINITY } else { value };
                self.evaluations.push(Evaluation { point, value });
            }
        }
        Ok(Some(
            points
                .iter()
                .map(|p| self.known(p).expect("just evaluated"))
                .collect(),
        ))
    }
}

fn clamp(x: &mut [f64], low: &[f64], high: &[f64]) {
    for ((v, lo), hi) in x.iter_mut().zip(low).zip(high) {
        *v = v.clamp(*lo, *hi);
    }
}

/// Minimises `objective` over the box [`low`, `high`] from `start`.
pub fn minimise(
    objective: &mut BatchObjective<'_>,
    start: &[f64],
    low: &[f64],
    high: &[f64],
    options: &NelderMeadOptions,
) -> Result<NelderMeadResult, String> {
    let k = start.len();
    if k == 0 || low.len() != k || high.len() != k {
        return Err("start, low and high need the same, non-zero length".into());
    }
    if low
        .iter()
        .zip(high)
        .any(|(l, h)| !(l.is_finite() && h.is_finite() && l < h))
    {
        return Err("the box needs finite corners with low < high".into());
    }
    if options.max_evaluations < k + 1 {
        return Err(format!(
            "a budget of {} cannot evaluate the first simplex of {} points",
            options.max_evaluations,
            k + 1
        ));
    }
    let mut memo = Memo {
        objective,
        evaluations: Vec::new(),
        budget: options.max_evaluations,
    };
    let mut first = start.to_vec();
    clamp(&mut first, low, high);
    let mut simplex = vec![first.clone()];
    for i in 0..k {
        let step = options.initial_step * (high[i] - low[i]);
        let mut v = first.clone();
        // Step inwards from the upper face.
        v[i] += if v[i] + step <= high[i] { step } else { -step };
        clamp(&mut v, low, high);
        simplex.push(v);
    }
    let mut values = memo
        .values(&simplex)?
        .expect("the budget holds the first simplex");
    let mut iterations = 0;
    let stop = loop {
        let mut order: Vec<usize> = (0..=k).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        values = order.iter().map(|&i| values[i]).collect();
        let size = simplex[1..]
            .iter()
            .flat_map(|v| v.iter().zip(&simplex[0]).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        let spread = values[k] - values[0];
        if size <= options.x_tolerance && spread.abs() <= options.f_tolerance {
            break StopReason::Converged;
        }
        iterations += 1;
        let centroid: Vec<f64> = (0..k)
            .map(|d| simplex[..k].iter().map(|v| v[d]).sum::<f64>() / k as f64)
            .collect();
        let along = |factor: f64| -> Vec<f64> {
            let mut p: Vec<f64> = centroid
                .iter()
                .zip(&simplex[k])
                .map(|(c, w)| c + factor * (c - w))
                .collect();
            clamp(&mut p, low, high);
            p
        };
        let reflected = along(1.0);
        let Some(r) = memo.values(std::slice::from_ref(&reflected))? else {
            break StopReason::Budget;
        };
        let fr = r[0];
        if fr < values[0] {
            let expanded = along(2.0);
            let Some(e) = memo.values(std::slice::from_ref(&expanded))? else {
                simplex[k] = reflected;
                values[k] = fr;
                break StopReason::Budget;
            };
            if e[0] < fr {
                simplex[k] = expanded;
                values[k] = e[0];
            } else {
                simplex[k] = reflected;
                values[k] = fr;
            }
            continue;
        }
        if fr < values[k - 1] {
            simplex[k] = reflected;
            values[k] = fr;
            continue;
        }
        let (contracted, reference) = if fr < values[k] {
            (along(0.5), fr)
        } else {
            (along(-0.5), values[k])
        };
        let Some(c) = memo.values(std::slice::from_ref(&contracted))? else {
            break StopReason::Budget;
        };
        if c[0] < reference {
            simplex[k] = contracted;
            values[k] = c[0];
            continue;
        }
        let shrunk: Vec<Vec<f64>> = simplex[1..]
            .iter()
            .map(|v| {
                v.iter()
                    .zip(&simplex[0])
                    .map(|(a, b)| b + 0.5 * (a - b))
                    .collect()
            })
            .collect();
        let Some(s) = memo.values(&shrunk)? else {
            break StopReason::Budget;
        };
        for (i, (v, f)) in shrunk.into_iter().zip(s).enumerate() {
            simplex[i + 1] = v;
            values[i + 1] = f;
        }
    };
    let best = memo
        .evaluations
        .iter()
        .min_by(|a, b| a.value.total_cmp(&b.value))
        .expect("the first simplex was evaluated")
        .clone();
    Ok(NelderMeadResult {
        best: best.point,
        best_value: best.value,
        evaluations: memo.evaluations,
        iterations,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serial(f: impl Fn(&[f64]) -> f64) -> impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, String> {
        move |points: &[Vec<f64>]| Ok(points.iter().map(|p| f(p)).collect())
    }

    #[test]
    fn rosenbrock_minimum_is_found() {
        let mut f = serial(|x| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2));
        let result = minimise(
            &mut f,
            &[-1.2, 1.0],
            &[-2.0, -2.0],
            &[2.0, 2.0],
            &NelderMeadOptions {
                max_evaluations: 2000,
                ..NelderMeadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(result.stop, StopReason::Converged);
        assert!((result.best[0] - 1.0).abs() < 1e-3, "{:?}", result.best);
        assert!((result.best[1] - 1.0).abs() < 2e-3, "{:?}", result.best);
    }

    #[test]
    fn minimum_outside_the_box_lands_on_its_face() {
        // Separable quadratic with its minimum at x0 = 3, outside [−1, 1].
        let mut f = serial(|x| (x[0] - 3.0).powi(2) + (x[1] + 0.25).powi(2) + x[2].powi(2));
        let result = minimise(
            &mut f,
            &[0.0, 0.0, 0.0],
            &[-1.0; 3],
            &[1.0; 3],
            &NelderMeadOptions::default(),
        )
        .unwrap();
        assert!((result.best[0] - 1.0).abs() < 1e-4, "{:?}", result.best);
        assert!((result.best[1] + 0.25).abs() < 1e-3, "{:?}", result.best);
        assert!(result.best[2].abs() < 1e-3, "{:?}", result.best);
    }

    #[test]
    fn budget_and_batches_are_respected() {
        let mut batches = Vec::new();
        let mut f = |points: &[Vec<f64>]| -> Result<Vec<f64>, String> {
            batches.push(points.len());
            Ok(points
                .iter()
                .map(|p| p.iter().map(|x| x * x).sum())
                .collect())
        };
        let result = minimise(
            &mut f,
            &[0.5, -0.5, 0.5, -0.5],
            &[-1.0; 4],
            &[1.0; 4],
            &NelderMeadOptions {
                max_evaluations: 12,
                ..NelderMeadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(result.stop, StopReason::Budget);
        assert!(result.evaluations.len() <= 12);
        assert_eq!(batches[0], 5, "the first simplex goes as one batch");
        assert_eq!(batches.iter().sum::<usize>(), result.evaluations.len());
    }
}
