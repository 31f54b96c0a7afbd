//! Predictions of a model under test at measured conditions, through the shared batch
//! runner: one run per (variant, condition, replicate), cached by the hash of its resolved
//! scenario, parallel and resumable, so that compare, diagnose and synth re-run nothing
//! they or another command already ran. Every observable a run reports is read through the
//! experiment's map from measured names to run observables.

use super::model_file::{ComparisonModel, Variant};
use crate::batch::results::{write_run_rows, ResultsWriter, RunRow};
use crate::batch::runner::{run_batch, BatchDir, BatchOptions, Executor, RunRecord, RunRequest};
use crate::run::{RunControl, RunError};
use std::collections::BTreeMap;
use std::path::Path;

/// A measured condition: an experiment and the conditions that apply.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Point {
    /// Experiment name.
    pub experiment: String,
    /// Condition column → cell text.
    pub conditions: BTreeMap<String, String>,
}

impl Point {
    /// `drop [height_mm=350]`.
    pub fn label(&self) -> String {
        let c = super::measurements::condition_text(&self.conditions);
        if c.is_empty() {
            self.experiment.clone()
        } else {
            format!("{} [{c}]", self.experiment)
        }
    }
}

/// The prediction of one observable at one point: the mean over replicates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Mean over the replicates.
    pub mean: f64,
    /// SD over the replicates (None for one run).
    pub sd: Option<f64>,
    /// Replicates.
    pub n: usize,
}

impl Prediction {
    /// The standard error of the mean (0 for one run: a deterministic model's own scatter
    /// is unknown then).
    pub fn standard_error(&self) -> f64 {
        self.sd.map_or(0.0, |sd| sd / (self.n as f64).sqrt())
    }
}

/// Per measured observable name, its prediction.
pub type PointPrediction = BTreeMap<String, Prediction>;

/// The simulation's own scatter at each point and observable, pooled over every replicated
/// prediction a diagnosis has made there: Σ (n − 1) s² / Σ (n − 1). A chaotic observable
/// (matrix loss: one freed corner) read from two replicates has an SD that may be near zero
/// by chance; its pooled SD, from every variant run there, is the steadier estimate, and it
/// is one for all variants, so their χ² are read against the same σ. A point no variant
/// ran replicated keeps its own (none). A variant's runs count once, however often its
/// prediction is added (a refit starts where the model already ran).
#[derive(Debug, Clone, Default)]
pub struct ScatterPool {
    /// (point, observable) → (Σ (n − 1) s², Σ (n − 1)).
    sums: BTreeMap<(Point, String), (f64, usize)>,
    /// (variant, point) pairs already counted.
    counted: std::collections::BTreeSet<(String, Point)>,
}

impl ScatterPool {
    /// Adds the replicate scatter of `variant`'s `predictions` (one per point of `points`).
    pub fn add(&mut self, variant: &Variant, points: &[Point], predictions: &[PointPrediction]) {
        let effects: Vec<_> = variant
            .effects
            .iter()
            .map(|e| (e.schema.name, &e.values))
            .collect();
        let identity = format!("{:?} {:?}", variant.values, effects);
        for (point, prediction) in points.iter().zip(predictions) {
            if !self.counted.insert((identity.clone(), point.clone())) {
                continue;
            }
            for (name, p) in prediction {
                let Some(sd) = p.sd else { continue };
                let dof = p.n.saturating_sub(1);
                let sum = self
                    .sums
                    .entry((point.clone(), name.clone()))
                    .or_insert((0.0, 0));
                sum.0 += dof as f64 * sd * sd;
                sum.1 += dof;
            }
        }
    }

    /// The pooled SD at `point` of `observable`, if any replicated prediction was added.
    pub fn sd(&self, point: &Point, observable: &str) -> Option<f64> {
        self.sums
            .get(&(point.clone(), observable.to_string()))
            .filter(|(_, dof)| *dof > 0)
            .map(|(sum, dof)| (sum / *dof as f64).sqrt())
    }

    /// `predictions` with each SD replaced by the pooled one where there is one.
    pub fn pooled(
        &self,
        points: &[Point],
        predictions: &[PointPrediction],
    ) -> Vec<PointPrediction> {
        points
            .iter()
            .zip(predictions)
            .map(|(point, prediction)| {
                prediction
                    .iter()
                    .map(|(name, p)| {
                        let sd = self.sd(point, name).or(p.sd);
                        (name.clone(), Prediction { sd, ..*p })
                    })
                    .collect()
            })
            .collect()
    }
}

/// Runs a model's variants at points.
pub struct Engine<'a> {
    /// The model.
    pub model: &'a ComparisonModel,
    /// Where the runs are kept (`runs/` below it).
    pub dir: BatchDir,
    /// How many at a time, progress, interrupt.
    pub options: BatchOptions,
    /// What runs one scenario.
    pub executor: &'a Executor<'a>,
    /// Runs executed so far (not answered from the cache).
    pub executed: std::cell::Cell<usize>,
    /// Runs answered from the cache so far.
    pub cached: std::cell::Cell<usize>,
    /// The record of each variant's first replicate at each point predicted so far (by the
    /// variant's label): what the run reports beyond the observables measured (the dropped
    /// mass, the film's frame rate) for checks of the measurements themselves.
    first_records: std::cell::RefCell<BTreeMap<(String, Point), RunRecord>>,
}

/// Run-time settings of an engine.
#[derive(Debug, Clone, Default)]
pub struct EngineOptions {
    /// Runs at a time (default: the model's, else one per core).
    pub jobs: Option<usize>,
    /// Threads per run.
    pub threads_per_run: Option<usize>,
    /// Progress bar.
    pub progress: bool,
    /// Handed to every run.
    pub control: RunControl,
}

struct Rows(Vec<RunRow>);

impl ResultsWriter for Rows {
    fn write_results(&self, dir: &BatchDir) -> Result<usize, String> {
        let leading = ["variant", "experiment", "condition", "replicate"].map(String::from);
        write_run_rows(dir, &leading, &self.0, &[])
    }
}

impl<'a> Engine<'a> {
    /// An engine keeping its runs below `root`.
    pub fn new(
        model: &'a ComparisonModel,
        root: &Path,
        options: &EngineOptions,
        executor: &'a Executor<'a>,
    ) -> Result<Self, String> {
        let dir = BatchDir::create(root)?;
        let batch = BatchOptions::new(
            options.jobs.or(model.settings.jobs),
            options.threads_per_run.or(model.settings.threads_per_run),
            options.progress,
        )
        .with_control(options.control.clone());
        Ok(Self {
            model,
            dir,
            options: batch,
            executor,
            executed: Default::default(),
            cached: Default::default(),
            first_records: Default::default(),
        })
    }

    /// The record of `variant`'s first replicate at `point`, once predicted.
    pub fn first_record(&self, variant: &Variant, point: &Point) -> Option<RunRecord> {
        self.first_records
            .borrow()
            .get(&(variant.label.clone(), point.clone()))
            .cloned()
    }

    /// Predictions of every variant at every point: `[variant][point]`. Every run must
    /// succeed (a comparison with holes would mislead); an interrupt keeps what finished.
    pub fn predict(
        &self,
        variants: &[Variant],
        points: &[Point],
    ) -> Result<Vec<Vec<PointPrediction>>, RunError> {
        self.predict_each(variants, points)?
            .into_iter()
            .collect::<Result<Vec<_>, String>>()
            .map_err(RunError::Failed)
    }

    /// As [`Self::predict`], but a variant some of whose runs failed gets the reasons instead
    /// of its predictions (a candidate effect too strong for the time step, say), and the
    /// others are still returned.
    pub fn predict_each(
        &self,
        variants: &[Variant],
        points: &[Point],
    ) -> Result<Vec<Result<Vec<PointPrediction>, String>>, RunError> {
        let all = vec![self.model.settings.replicates; variants.len()];
        self.predict_replicates(variants, &all, points)
    }

    /// As [`Self::predict_each`], variant `v` over its first `replicates[v]` replicates only
    /// (the same seeds, so the same runs, as those of a full prediction), in one batch.
    pub fn predict_replicates(
        &self,
        variants: &[Variant],
        replicates: &[usize],
        points: &[Point],
    ) -> Result<Vec<Result<Vec<PointPrediction>, String>>, RunError> {
        let mut requests = Vec::new();
        let mut slots = Vec::new();
        for (v, variant) in variants.iter().enumerate() {
            for (p, point) in points.iter().enumerate() {
                let experiment = self.model.experiment(&point.experiment).ok_or_else(|| {
                    RunError::Failed(format!(
                        "{}: no experiment '{}'",
                        self.model.origin, point.experiment
                    ))
                })?;
                for r in 0..replicates[v] {
                    let resolved = self
                        .model
                        .scenario(variant, experiment, &point.conditions, r)
                        .map_err(RunError::Failed)?;
                    let label = format!("{} | {} | replicate {r}", variant.label, point.label());
                    requests.push(RunRequest {
                        label,
                        group: format!("replicate {r}"),
                        overrides: BTreeMap::new(),
                        resolved,
                    });
                    slots.push((v, p, r));
                }
            }
        }
        let rows = Rows(
            requests
                .iter()
                .zip(&slots)
                .map(|(req, &(v, p, r))| RunRow {
                    hash: req.resolved.hash.clone(),
                    cells: vec![
                        variants[v].label.clone(),
                        points[p].experiment.clone(),
                        super::measurements::condition_text(&points[p].conditions),
                        r.to_string(),
                    ],
                })
                .collect(),
        );
        let report = run_batch(&self.dir, &requests, &rows, &self.options, self.executor)?;
        self.executed.set(self.executed.get() + report.executed);
        self.cached
            .set(self.cached.get() + report.cache_hits + report.from_elsewhere);
        if report.interrupted {
            return Err(RunError::BatchInterrupted(format!(
                "{} of {} runs finished, kept in {}",
                report.results.iter().filter(|r| r.is_ok()).count(),
                requests.len(),
                self.dir.runs().display()
            )));
        }
        let mut failed: Vec<Vec<String>> = vec![Vec::new(); variants.len()];
        let mut values: Vec<Vec<BTreeMap<String, Vec<f64>>>> =
            vec![vec![BTreeMap::new(); points.len()]; variants.len()];
        for (result, &(v, p, r)) in report.results.iter().zip(&slots) {
            let record = match result {
                Ok(record) => record,
                Err(e) => {
                    failed[v].push(e.clone());
                    continue;
                }
            };
            if r == 0 {
                self.first_records.borrow_mut().insert(
                    (variants[v].label.clone(), points[p].clone()),
                    record.clone(),
                );
            }
            let experiment = self
                .model
                .experiment(&points[p].experiment)
                .expect("checked above");
            for (measured, run_name) in &experiment.observables {
                let value = record.number(run_name).ok_or_else(|| {
                    RunError::Failed(format!(
                        "{}: experiment '{}': the run {} reports no number '{run_name}' (read as '{measured}'); it reports {:?}",
                        self.model.origin,
                        experiment.name,
                        record.hash,
                        record.numeric_names()
                    ))
                })?;
                values[v][p]
                    .entry(measured.clone())
                    .or_default()
                    .push(value);
            }
        }
        Ok(values
            .into_iter()
            .zip(failed)
            .map(|(per_point, failures)| {
                if !failures.is_empty() {
                    return Err(format!(
                        "{} of its runs failed:\n  {}",
                        failures.len(),
                        failures.join("\n  ")
                    ));
                }
                Ok(per_point
                    .into_iter()
                    .map(|obs| {
                        obs.into_iter()
                            .map(|(name, xs)| (name, stats(&xs)))
                            .collect()
                    })
                    .collect())
            })
            .collect())
    }
}

fn stats(xs: &[f64]) -> Prediction {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let sd = (n > 1)
        .then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    Prediction { mean, sd, n }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variant(value: f64) -> Variant {
        Variant {
            label: format!("at {value}"),
            values: vec![value],
            effects: Vec::new(),
        }
    }

    fn at(xs: &[f64]) -> Vec<PointPrediction> {
        vec![BTreeMap::from([("matrix_loss".to_string(), stats(xs))])]
    }

    #[test]
    fn scatter_is_pooled_over_variants_and_each_counts_once() {
        let point = Point {
            experiment: "drop".into(),
            conditions: BTreeMap::from([("height_mm".to_string(), "350".to_string())]),
        };
        let points = [point.clone()];
        let mut pool = ScatterPool::default();
        // Two replicates that agree by chance, then a variant whose two disagree.
        let lucky = at(&[5.0, 5.0]);
        pool.add(&variant(0.5), &points, &lucky);
        assert_eq!(pool.sd(&point, "matrix_loss"), Some(0.0));
        pool.add(&variant(0.6), &points, &at(&[4.0, 6.0]));
        // s² 0 and 2 with one degree of freedom each: pooled s² = 1.
        assert!((pool.sd(&point, "matrix_loss").unwrap() - 1.0).abs() < 1e-12);
        // The same variant again (a refit's start) changes nothing.
        pool.add(&variant(0.5), &points, &lucky);
        assert!((pool.sd(&point, "matrix_loss").unwrap() - 1.0).abs() < 1e-12);
        let pooled = pool.pooled(&points, &lucky);
        let p = pooled[0]["matrix_loss"];
        assert_eq!((p.mean, p.n, p.sd), (5.0, 2, Some(1.0)));
        // An observable no replicated run measured keeps its own (none).
        let single = vec![BTreeMap::from([("restitution".to_string(), stats(&[0.5]))])];
        assert_eq!(pool.pooled(&points, &single)[0]["restitution"].sd, None);
    }
}
