//! The whole calibration in one call, as `dibble calibrate` runs it.
//!
//! With `method = "rsm"`: the design → the batch of DEM runs → a full quadratic per response
//! with its ANOVA, reduced at α (one-shot by default, as the study) → the desirability
//! optimum on the reduced surfaces and the feasible set of the targets → a verification DEM
//! run at the optimum, with its relative errors against the targets → `report.md` with the
//! ANOVA tables, predicted-against-actual plots, contour maps of every pair of factors (the
//! others at their centre), the feasible extent of every factor and which factors the
//! targets determine.
//!
//! With `method = "nelder_mead"`: Nelder–Mead on the DEM itself inside the factor box,
//! minimising Σ wᵢ ((yᵢ − Tᵢ)/Tᵢ)² within the run budget; the best run is the answer and
//! its errors are the verification.
//!
//! Everything lands in the study directory: `runs/` (one file per run, the cache),
//! `results.csv`, `analysis.json`, `report.md` and `plots/`.

use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::desirability::{
    feasible_set, maximise_desirability, Determination, FactorExtent, FeasibleOptions, Goal,
    OptimizerOptions, Optimum, ResponseGoal, ResponseSurface, SearchBox, TargetBand,
};
use super::nelder_mead::{self, NelderMeadOptions, NelderMeadResult};
use super::plan::{CalibrationPlan, Method, PlannedRun};
use super::plots;
use super::rsm::{fit_full_quadratic, format_p, EliminationStep, RsmFit, Term};
use crate::batch::results::{ResultRow, ResultsTable};
use crate::batch::runner::{
    run_batch, BatchDir, BatchOptions, BatchReport, Executor, RunRecord, RunRequest,
};
use crate::io::numbers::significant;
use crate::io::plot::file_safe;
use crate::run::RunControl;

/// Options of one calibration.
#[derive(Debug, Clone, Default)]
pub struct CalibrateOptions {
    /// Output directory (default `out/<name>`).
    pub out: Option<PathBuf>,
    /// Runs at a time (overrides the file).
    pub jobs: Option<usize>,
    /// Threads per run (overrides the file).
    pub threads_per_run: Option<usize>,
    /// Progress bar on stderr.
    pub progress: bool,
    /// Handed to every run (an interrupt ends the batch, keeping what finished).
    pub control: RunControl,
}

/// A fitted response.
#[derive(Debug, Clone, Serialize)]
pub struct ResponseModel {
    /// Response.
    pub response: String,
    /// Full quadratic.
    pub full: RsmFit,
    /// Reduced model.
    pub reduced: RsmFit,
    /// Terms dropped.
    pub removed: Vec<EliminationStep>,
}

/// One line of the verification.
#[derive(Debug, Clone, Serialize)]
pub struct VerificationRow {
    /// Response.
    pub response: String,
    /// Target value.
    pub target: f64,
    /// Surface prediction at the point (RSM only).
    pub predicted: Option<f64>,
    /// DEM result at the point.
    pub simulated: f64,
    /// (simulated − target) / |target|.
    pub relative_error: f64,
}

/// The DEM run at the calibrated point.
#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    /// Run label.
    pub label: String,
    /// Hash of the run.
    pub hash: String,
    /// Coded point.
    pub coded: Vec<f64>,
    /// Actual point.
    pub actual: Vec<f64>,
    /// Per target.
    pub rows: Vec<VerificationRow>,
    /// Per held-out value: predicted, not fitted.
    pub held_out: Vec<VerificationRow>,
}

/// What a calibration produced.
#[derive(Debug, Clone)]
pub struct CalibrationOutcome {
    /// CalibrationPlan directory.
    pub out_dir: PathBuf,
    /// The report.
    pub report: PathBuf,
    /// Runs the study asked for (including the verification).
    pub runs_requested: usize,
    /// DEM runs executed now.
    pub executed: usize,
    /// Runs answered by run files already present.
    pub cache_hits: usize,
    /// Fitted responses (RSM).
    pub models: Vec<ResponseModel>,
    /// Desirability optimum (RSM).
    pub optimum: Option<Optimum>,
    /// Feasible extents per factor (RSM).
    pub feasible: Vec<FactorExtent>,
    /// Direct optimiser's search (Nelder–Mead).
    pub search: Option<NelderMeadResult>,
    /// The verification.
    pub verification: Option<Verification>,
    /// A short text summary for the terminal.
    pub summary: String,
}

struct Counters {
    requested: usize,
    executed: usize,
    cache_hits: usize,
}

impl Counters {
    fn add(&mut self, report: &BatchReport) {
        self.requested += report.results.len();
        self.executed += report.executed;
        self.cache_hits += report.cache_hits + report.from_elsewhere;
    }
}

fn request_of(run: &PlannedRun) -> RunRequest {
    RunRequest::new(
        &run.label,
        &format!("replicate {}", run.replicate),
        &run.overrides,
        run.resolved.clone(),
    )
}

fn row_of(run: &PlannedRun) -> ResultRow {
    ResultRow {
        label: run.label.clone(),
        replicate: run.replicate,
        coded: run.coded.clone(),
        actual: run.actual.clone(),
        hash: run.resolved.hash.clone(),
    }
}

fn response_of(record: &RunRecord, name: &str, label: &str) -> Result<f64, String> {
    record.number(name).ok_or_else(|| {
        format!(
            "run {label}: the scenario reports no numeric observable \"{name}\" (it has: {})",
            record.numeric_names().join(", ")
        )
    })
}

/// [`run_batch`], an interrupt ending the calibration with an error.
fn batch_run(
    dir: &BatchDir,
    requests: &[RunRequest],
    table: &ResultsTable,
    batch: &BatchOptions,
    executor: &Executor<'_>,
) -> Result<BatchReport, String> {
    let report = run_batch(dir, requests, table, batch, executor)?;
    if report.interrupted {
        let done = report.results.iter().filter(|r| r.is_ok()).count();
        return Err(format!(
            "{done} of {} runs of this batch finished",
            report.results.len()
        ));
    }
    Ok(report)
}

/// Runs the calibration file at `path` with `executor` (normally [`crate::batch::runner::dem_executor`]).
pub fn run_calibration(
    path: &Path,
    options: &CalibrateOptions,
    executor: &Executor<'_>,
) -> Result<CalibrationOutcome, String> {
    let study = CalibrationPlan::load(path)?;
    let out_dir = options
        .out
        .clone()
        .unwrap_or_else(|| study.default_out_dir());
    let dir = BatchDir::create(&out_dir)?;
    let batch = BatchOptions::new(
        options.jobs.or(study.spec.batch.jobs),
        options.threads_per_run.or(study.spec.batch.threads_per_run),
        options.progress,
    )
    .with_spec(&study.spec.batch)
    .with_control(options.control.clone());
    match study.spec.method {
        Method::Rsm => rsm_flow(&study, &dir, &batch, executor),
        Method::NelderMead => nelder_mead_flow(&study, &dir, &batch, executor),
    }
}

fn factor_names(study: &CalibrationPlan) -> Vec<String> {
    study
        .factors
        .iter()
        .map(|f| f.factor.name.clone())
        .collect()
}

fn rsm_flow(
    study: &CalibrationPlan,
    dir: &BatchDir,
    batch: &BatchOptions,
    executor: &Executor<'_>,
) -> Result<CalibrationOutcome, String> {
    let design = study.design()?;
    design.save_csv(&dir.root.join("design.csv"))?;
    let planned = study.plan_design(&design)?;
    let names = factor_names(study);
    let mut table = ResultsTable {
        factors: names.clone(),
        responses: study.responses.clone(),
        rows: planned.iter().map(row_of).collect(),
    };
    let requests: Vec<RunRequest> = planned.iter().map(request_of).collect();
    let report = batch_run(dir, &requests, &table, batch, executor)?;
    let mut counters = Counters {
        requested: 0,
        executed: 0,
        cache_hits: 0,
    };
    counters.add(&report);
    let records = report.records().map_err(|e| {
        format!(
            "{e}\nThe finished runs are kept in {}; run the calibration again to resume.",
            dir.runs().display()
        )
    })?;

    let x: Vec<Vec<f64>> = planned.iter().map(|p| p.coded.clone()).collect();
    let analysis = &study.spec.analysis;
    let mut models = Vec::new();
    for response in &study.responses {
        let y: Vec<f64> = records
            .iter()
            .zip(&planned)
            .map(|(r, p)| response_of(r, response, &p.label))
            .collect::<Result<_, _>>()?;
        let full = fit_full_quadratic(response, &names, &x, &y)
            .map_err(|e| format!("{}: response \"{response}\": {e}", study.origin))?;
        let (reduced, removed) = full
            .reduce(
                analysis.reduction.into(),
                analysis.alpha,
                analysis.hierarchical,
            )
            .map_err(|e| {
                format!(
                    "{}: response \"{response}\": reduced model: {e}",
                    study.origin
                )
            })?;
        models.push(ResponseModel {
            response: response.clone(),
            full,
            reduced,
            removed,
        });
    }

    let targets = &study.spec.targets;
    let target_models: Vec<&ResponseModel> = targets
        .iter()
        .map(|t| {
            models
                .iter()
                .find(|m| m.response == t.response)
                .expect("every target response is fitted")
        })
        .collect();
    let surfaces: Vec<&dyn ResponseSurface> = target_models
        .iter()
        .map(|m| &m.reduced as &dyn ResponseSurface)
        .collect();
    let goals: Vec<ResponseGoal> = targets
        .iter()
        .map(|t| ResponseGoal {
            name: t.response.clone(),
            goal: Goal::target_within(t.value, t.band()),
            importance: t.weight,
        })
        .collect();
    let k = names.len();
    let bounds = SearchBox::coded(k);
    let optimum = maximise_desirability(
        &surfaces,
        &goals,
        &bounds,
        &OptimizerOptions {
            seed: analysis.seed,
            ..OptimizerOptions::default()
        },
    )?;
    let bands: Vec<TargetBand> = targets
        .iter()
        .map(|t| TargetBand {
            name: t.response.clone(),
            value: t.value,
            tolerance: t.band(),
        })
        .collect();
    let feasible = feasible_set(
        &surfaces,
        &bands,
        &names,
        &bounds,
        &FeasibleOptions {
            samples: analysis.feasible_samples,
            seed: analysis.seed,
            ..FeasibleOptions::default()
        },
    )?;

    let verification = if study.spec.verification.run {
        let run = study.plan("verify", &optimum.coded, 0)?;
        table.rows.push(row_of(&run));
        let report = batch_run(dir, &[request_of(&run)], &table, batch, executor)?;
        counters.add(&report);
        let record = report.records()?.remove(0);
        let at = &optimum.coded;
        let predict = |response: &str| {
            models
                .iter()
                .find(|m| m.response == response)
                .map(|m| m.reduced.predict(at))
        };
        Some(verification_of(study, &run, &record, &predict)?)
    } else {
        None
    };

    std::fs::create_dir_all(dir.root.join("plots"))
        .map_err(|e| format!("{}: {e}", dir.root.join("plots").display()))?;
    let plot_names = rsm_plots(study, dir, &models, &planned, &optimum)?;
    let text = rsm_report(
        study,
        &counters,
        &models,
        &planned,
        &records,
        &optimum,
        &feasible.extents,
        feasible.points.len(),
        feasible.tried,
        verification.as_ref(),
        &plot_names,
    );
    let report_path = dir.root.join("report.md");
    crate::io::write_atomic(&report_path, text.as_bytes())?;

    #[derive(Serialize)]
    struct Analysis<'a> {
        study: &'a str,
        factors: &'a [String],
        models: &'a [ResponseModel],
        optimum: &'a Optimum,
        optimum_actual: Vec<f64>,
        feasible_points: usize,
        feasible_extents: &'a [FactorExtent],
        verification: Option<&'a Verification>,
    }
    let json = serde_json::to_string_pretty(&Analysis {
        study: &study.name,
        factors: &names,
        models: &models,
        optimum: &optimum,
        optimum_actual: actual_of(study, &optimum.coded),
        feasible_points: feasible.points.len(),
        feasible_extents: &feasible.extents,
        verification: verification.as_ref(),
    })
    .map_err(|e| e.to_string())?;
    crate::io::write_atomic(&dir.root.join("analysis.json"), json.as_bytes())?;

    let summary = terminal_summary(study, &dir.root, &counters, verification.as_ref(), |out| {
        let _ = writeln!(
            out,
            "optimum (overall desirability {:.3}):",
            optimum.overall
        );
        for (f, c) in study.factors.iter().zip(&optimum.coded) {
            let _ = writeln!(
                out,
                "  {} = {:.4} {} (coded {c:.3})",
                f.factor.name,
                f.factor.to_actual(*c),
                f.factor.unit
            );
        }
        for e in &feasible.extents {
            let _ = writeln!(out, "  {}: {}", e.factor, e.determination);
        }
    });
    Ok(CalibrationOutcome {
        out_dir: dir.root.clone(),
        report: report_path,
        runs_requested: counters.requested,
        executed: counters.executed,
        cache_hits: counters.cache_hits,
        models,
        optimum: Some(optimum),
        feasible: feasible.extents,
        search: None,
        verification,
        summary,
    })
}

fn actual_of(study: &CalibrationPlan, coded: &[f64]) -> Vec<f64> {
    study
        .factors
        .iter()
        .zip(coded)
        .map(|(f, c)| f.factor.to_actual(*c))
        .collect()
}

/// The verification of `run`: each target's and each held-out value's DEM value beside
/// it, with what `predict` (the fitted surface of a response, if any) says at the run's point.
fn verification_of(
    study: &CalibrationPlan,
    run: &PlannedRun,
    record: &RunRecord,
    predict: &dyn Fn(&str) -> Option<f64>,
) -> Result<Verification, String> {
    let rows_of = |specs: &[super::plan::TargetSpec]| {
        specs
            .iter()
            .map(|t| {
                let simulated = response_of(record, &t.response, &run.label)?;
                Ok(VerificationRow {
                    response: t.response.clone(),
                    target: t.value,
                    predicted: predict(&t.response),
                    simulated,
                    relative_error: (simulated - t.value) / t.scale(),
                })
            })
            .collect::<Result<Vec<_>, String>>()
    };
    Ok(Verification {
        label: run.label.clone(),
        hash: run.resolved.hash.clone(),
        coded: run.coded.clone(),
        actual: run.actual.clone(),
        rows: rows_of(&study.spec.targets)?,
        held_out: rows_of(&study.spec.held_out)?,
    })
}

/// Σ wᵢ ((yᵢ − Tᵢ)/scaleᵢ)² of a run.
fn objective(study: &CalibrationPlan, record: &RunRecord, label: &str) -> Result<f64, String> {
    study.spec.targets.iter().try_fold(0.0, |sum, t| {
        let y = response_of(record, &t.response, label)?;
        Ok(sum + t.weight * ((y - t.value) / t.scale()).powi(2))
    })
}

fn nelder_mead_flow(
    study: &CalibrationPlan,
    dir: &BatchDir,
    batch: &BatchOptions,
    executor: &Executor<'_>,
) -> Result<CalibrationOutcome, String> {
    let names = factor_names(study);
    let k = names.len();
    let spec = &study.spec.nelder_mead;
    let mut table = ResultsTable {
        factors: names.clone(),
        responses: study.responses.clone(),
        rows: Vec::new(),
    };
    let mut counters = Counters {
        requested: 0,
        executed: 0,
        cache_hits: 0,
    };
    let mut runs: Vec<(PlannedRun, RunRecord)> = Vec::new();
    let mut failure: Option<String> = None;
    let start = spec.start.clone().unwrap_or_else(|| vec![0.0; k]);
    let result = {
        let mut evaluate = |points: &[Vec<f64>]| -> Result<Vec<f64>, String> {
            let planned: Vec<PlannedRun> = points
                .iter()
                .enumerate()
                .map(|(i, p)| study.plan(&(runs.len() + i + 1).to_string(), p, 0))
                .collect::<Result<_, _>>()?;
            table.rows.extend(planned.iter().map(row_of));
            let requests: Vec<RunRequest> = planned.iter().map(request_of).collect();
            let report = batch_run(dir, &requests, &table, batch, executor)?;
            counters.add(&report);
            let mut values = Vec::new();
            for (run, result) in planned.into_iter().zip(report.results) {
                match result {
                    Ok(record) => {
                        values.push(objective(study, &record, &run.label)?);
                        runs.push((run, record));
                    }
                    Err(e) => {
                        // A failed run is worse than any other; the search goes on.
                        failure.get_or_insert(e);
                        values.push(f64::INFINITY);
                    }
                }
            }
            Ok(values)
        };
        nelder_mead::minimise(
            &mut evaluate,
            &start,
            &vec![-1.0; k],
            &vec![1.0; k],
            &NelderMeadOptions {
                initial_step: spec.initial_step,
                max_evaluations: spec.budget,
                x_tolerance: spec.x_tolerance,
                f_tolerance: spec.f_tolerance,
            },
        )?
    };
    let (best_run, best_record) = runs
        .iter()
        .find(|(r, _)| {
            r.coded
                .iter()
                .zip(&result.best)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        })
        .ok_or_else(|| {
            format!(
                "no run of the search succeeded{}",
                failure.as_ref().map_or(String::new(), |e| format!(": {e}"))
            )
        })?;
    let verification = verification_of(study, best_run, best_record, &|_| None)?;

    std::fs::create_dir_all(dir.root.join("plots"))
        .map_err(|e| format!("{}: {e}", dir.root.join("plots").display()))?;
    let curve: Vec<(f64, f64)> = result
        .evaluations
        .iter()
        .enumerate()
        .map(|(i, e)| (i as f64 + 1.0, e.value))
        .collect();
    let mut best_so_far = f64::INFINITY;
    let best_curve: Vec<(f64, f64)> = curve
        .iter()
        .map(|&(i, v)| {
            best_so_far = best_so_far.min(v);
            (i, best_so_far)
        })
        .collect();
    let positive = curve.iter().all(|(_, v)| *v > 0.0 && v.is_finite());
    crate::io::plot::line_plot(
        &dir.root.join("plots/objective.svg"),
        &format!("{}: Nelder–Mead on the DEM", study.name),
        "run",
        "Σ w ((y − T)/T)²",
        &[
            crate::io::plot::Curve {
                label: "each run",
                points: curve
                    .iter()
                    .copied()
                    .filter(|(_, v)| v.is_finite())
                    .collect(),
            },
            crate::io::plot::Curve {
                label: "best so far",
                points: best_curve
                    .into_iter()
                    .filter(|(_, v)| v.is_finite())
                    .collect(),
            },
        ],
        positive,
    )?;

    let mut out = String::new();
    report_header(&mut out, study, &counters);
    let _ = writeln!(out, "## Direct search (Nelder–Mead on the DEM)\n");
    let _ = writeln!(
        out,
        "Objective Σ wᵢ ((yᵢ − Tᵢ)/Tᵢ)² over the targets, minimised inside the coded box \
         [−1, 1]^{k} from {start:?} with a first simplex edge of {} of the box and a budget of \
         {} runs. Stopped: {}. {} distinct runs, {} iterations.\n",
        spec.initial_step,
        spec.budget,
        match result.stop {
            nelder_mead::StopReason::Converged => "the simplex converged",
            nelder_mead::StopReason::Budget => "the run budget is spent",
        },
        result.evaluations.len(),
        result.iterations
    );
    if let Some(e) = &failure {
        let _ = writeln!(
            out,
            "Some runs failed and counted as infinitely bad; the first: {e}\n"
        );
    }
    let _ = writeln!(out, "![objective](plots/objective.svg)\n");
    let _ = write!(out, "| run |");
    for n in &names {
        let _ = write!(out, " {n} |");
    }
    for t in &study.spec.targets {
        let _ = write!(out, " {} |", t.response);
    }
    let _ = writeln!(out, " objective |");
    let _ = writeln!(
        out,
        "|{}",
        "---|".repeat(names.len() + study.spec.targets.len() + 2)
    );
    for (run, record) in &runs {
        let _ = write!(out, "| {} |", run.label);
        for a in &run.actual {
            let _ = write!(out, " {a:.4} |");
        }
        for t in &study.spec.targets {
            let _ = write!(
                out,
                " {} |",
                record
                    .number(&t.response)
                    .map_or("–".into(), |v| format!("{v:.4}"))
            );
        }
        let value = objective(study, record, &run.label)?;
        let _ = writeln!(out, " {value:.5} |");
    }
    let _ = writeln!(out);
    report_verification(
        &mut out,
        study,
        &verification,
        "The best run of the search is itself a DEM run at the calibrated point, so it is the \
         verification: no surrogate stands between the parameters and these errors.",
    );
    let report_path = dir.root.join("report.md");
    crate::io::write_atomic(&report_path, out.as_bytes())?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "study": study.name,
        "factors": names,
        "search": result,
        "verification": verification,
    }))
    .map_err(|e| e.to_string())?;
    crate::io::write_atomic(&dir.root.join("analysis.json"), json.as_bytes())?;
    let summary = terminal_summary(study, &dir.root, &counters, Some(&verification), |out| {
        let _ = writeln!(
            out,
            "best of {} runs (objective {:.5}):",
            result.evaluations.len(),
            result.best_value
        );
        for (f, c) in study.factors.iter().zip(&result.best) {
            let _ = writeln!(
                out,
                "  {} = {:.4} {} (coded {c:.3})",
                f.factor.name,
                f.factor.to_actual(*c),
                f.factor.unit
            );
        }
    });
    Ok(CalibrationOutcome {
        out_dir: dir.root.clone(),
        report: report_path,
        runs_requested: counters.requested,
        executed: counters.executed,
        cache_hits: counters.cache_hits,
        models: Vec::new(),
        optimum: None,
        feasible: Vec::new(),
        search: Some(result),
        verification: Some(verification),
        summary,
    })
}

fn terminal_summary(
    study: &CalibrationPlan,
    root: &Path,
    counters: &Counters,
    verification: Option<&Verification>,
    body: impl FnOnce(&mut String),
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} runs ({} run now, {} from the cache)",
        study.name, counters.requested, counters.executed, counters.cache_hits
    );
    body(&mut out);
    if let Some(v) = verification {
        let _ = writeln!(out, "verification run {}:", v.label);
        let aimed = v.rows.iter().map(|r| ("", "target", r));
        let held = v.held_out.iter().map(|r| ("held out: ", "measured", r));
        for (prefix, value, r) in aimed.chain(held) {
            let _ = writeln!(
                out,
                "  {prefix}{} = {:.4} ({value} {}, relative error {:+.1} %)",
                r.response,
                r.simulated,
                r.target,
                100.0 * r.relative_error
            );
        }
    }
    let _ = writeln!(out, "report: {}", root.join("report.md").display());
    out
}

fn report_header(out: &mut String, study: &CalibrationPlan, counters: &Counters) {
    let _ = writeln!(out, "# Calibration {}\n", study.name);
    let _ = writeln!(
        out,
        "Calibration file `{}`; base scenario `{}` (model `{}`).\n",
        study.origin,
        study.scenario_path.display(),
        study.base.model_origin
    );
    let _ = writeln!(
        out,
        "{} runs asked for: {} run now, {} answered from `runs/` (cached by the hash of the \
         resolved scenario). Every run's result is `runs/<hash>.json`; all of them are in \
         `results.csv`.\n",
        counters.requested, counters.executed, counters.cache_hits
    );
    let _ = writeln!(out, "## Factors\n");
    let _ = writeln!(
        out,
        "| factor | what | path | low (−1) | centre (0) | high (+1) | unit |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for f in &study.factors {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} |",
            f.factor.name,
            f.label,
            f.paths_text(),
            f.factor.low,
            f.factor.centre(),
            f.factor.high,
            f.factor.unit
        );
    }
    let _ = writeln!(out, "\n## Targets\n");
    let _ = writeln!(out, "| response | target | tolerance | weight |");
    let _ = writeln!(out, "|---|---|---|---|");
    for t in &study.spec.targets {
        let _ = writeln!(
            out,
            "| {} | {} | ± {} | {} |",
            t.response,
            t.value,
            t.band(),
            t.weight
        );
    }
    let seeds: Vec<String> = study
        .replicate_seeds
        .seeds
        .iter()
        .map(|(p, v)| format!("`{p}` (base {v})"))
        .collect();
    let _ = writeln!(
        out,
        "\nReplicates of a design point differ physically: the r-th repetition adds r to {}.\n",
        seeds.join(" and ")
    );
}

/// One verification table: each response's aimed-at or measured value, the surface's
/// prediction, the DEM value and the relative error.
fn verification_table(out: &mut String, value: &str, predicted: &str, rows: &[VerificationRow]) {
    let _ = writeln!(
        out,
        "| response | {value} | {predicted} | DEM | relative error |\n|---|---|---|---|---|"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.4} | {:+.2} % |",
            r.response,
            r.target,
            r.predicted.map_or("–".into(), |p| format!("{p:.4}")),
            r.simulated,
            100.0 * r.relative_error
        );
    }
}

fn report_verification(out: &mut String, study: &CalibrationPlan, v: &Verification, note: &str) {
    let _ = writeln!(out, "## Verification run\n");
    let _ = writeln!(out, "{note}\n");
    let _ = write!(out, "Point (run {}, `runs/{}.json`):", v.label, v.hash);
    for (f, a) in study.factors.iter().zip(&v.actual) {
        let _ = write!(out, " {} = {a:.4} {};", f.factor.name, f.factor.unit);
    }
    let _ = writeln!(out, "\n");
    verification_table(out, "target", "predicted", &v.rows);
    if !v.held_out.is_empty() {
        let _ = writeln!(
            out,
            "\nHeld out (measured, kept out of the fit; what the calibrated model predicts):\n"
        );
        verification_table(out, "measured", "surface at the point", &v.held_out);
    }
    let _ = writeln!(out);
}

struct PlotNames {
    scatter: Vec<String>,
    contours: Vec<Vec<String>>,
}

fn rsm_plots(
    study: &CalibrationPlan,
    dir: &BatchDir,
    models: &[ResponseModel],
    planned: &[PlannedRun],
    optimum: &Optimum,
) -> Result<PlotNames, String> {
    let k = study.factors.len();
    let mut scatter = Vec::new();
    let mut contours = Vec::new();
    for m in models {
        let name = format!("plots/{}-predicted-vs-actual.svg", file_safe(&m.response));
        let actual: Vec<f64> = m
            .reduced
            .fitted
            .iter()
            .zip(&m.reduced.residuals)
            .map(|(f, r)| f + r)
            .collect();
        plots::predicted_vs_actual(
            &dir.root.join(&name),
            &format!("{}: predicted vs actual (reduced model)", m.response),
            &actual,
            &m.reduced.fitted,
        )?;
        scatter.push(name);
        let target = study
            .spec
            .targets
            .iter()
            .find(|t| t.response == m.response)
            .map(|t| t.value);
        let mut these = Vec::new();
        for i in 0..k {
            for j in i + 1..k {
                let (fi, fj) = (&study.factors[i].factor, &study.factors[j].factor);
                let name = format!(
                    "plots/{}-{}-{}.svg",
                    file_safe(&m.response),
                    file_safe(&fi.name),
                    file_safe(&fj.name)
                );
                let label = |f: &super::design::Factor| {
                    if f.unit.is_empty() {
                        f.name.clone()
                    } else {
                        format!("{} ({})", f.name, f.unit)
                    }
                };
                let (xl, yl) = (label(fi), label(fj));
                let points: Vec<(f64, f64)> = planned
                    .iter()
                    .filter(|p| (0..k).all(|d| d == i || d == j || p.coded[d] == 0.0))
                    .map(|p| (p.actual[i], p.actual[j]))
                    .collect();
                let title = format!(
                    "{} over {} and {} (others at centre)",
                    m.response, fi.name, fj.name
                );
                let surface = &m.reduced;
                plots::contour(
                    &dir.root.join(&name),
                    &plots::ContourPlot {
                        title: &title,
                        x_label: &xl,
                        y_label: &yl,
                        x_range: (fi.low, fi.high),
                        y_range: (fj.low, fj.high),
                        target,
                        points,
                        optimum: Some((
                            fi.to_actual(optimum.coded[i]),
                            fj.to_actual(optimum.coded[j]),
                        )),
                    },
                    &|x, y| {
                        let mut coded = vec![0.0; k];
                        coded[i] = fi.to_coded(x);
                        coded[j] = fj.to_coded(y);
                        surface.predict(&coded)
                    },
                )?;
                these.push(name);
            }
        }
        contours.push(these);
    }
    Ok(PlotNames { scatter, contours })
}

/// Which factors move which targets (the terms of each reduced model that hold the factor,
/// with their smallest p), whether each target's band lies within what the design ran, and
/// what follows: a target no factor moves, or one outside every run, cannot be reached by
/// these factors over this box; a factor that moves no target is not pinned down by these
/// tests; two that move only the same one target trade off on it.
fn identifiability(
    out: &mut String,
    study: &CalibrationPlan,
    models: &[ResponseModel],
    planned: &[PlannedRun],
    records: &[RunRecord],
) {
    let names = factor_names(study);
    let involves = |term: Term, i: usize| match term {
        Term::Linear(a) | Term::Square(a) => a == i,
        Term::Interaction(a, b) => a == i || b == i,
        Term::Intercept => false,
    };
    let _ = writeln!(
        out,
        "## What the tests pin down
"
    );
    let _ = writeln!(
        out,
        "Per target, the smallest p of the terms holding each factor in its reduced model (— : none kept), and the span the design's runs covered.\n"
    );
    let _ = write!(out, "| target |");
    for n in &names {
        let _ = write!(out, " {n} |");
    }
    let _ = writeln!(
        out,
        " runs spanned | band |\n|{}",
        "---|".repeat(names.len() + 3)
    );
    let mut moved_by: Vec<Vec<usize>> = Vec::new();
    let mut findings = Vec::new();
    for t in &study.spec.targets {
        let Some(m) = models.iter().find(|m| m.response == t.response) else {
            continue;
        };
        let mut moving = Vec::new();
        let _ = write!(out, "| {} |", t.response);
        for i in 0..names.len() {
            let p = m
                .reduced
                .terms()
                .into_iter()
                .filter(|term| involves(*term, i))
                .filter_map(|term| m.reduced.term_row(term).and_then(|r| r.p_value))
                .fold(None, |best: Option<f64>, p| {
                    Some(best.map_or(p, |b| b.min(p)))
                });
            match p {
                Some(p) => {
                    moving.push(i);
                    let p = format_p(Some(p));
                    let sep = if p.starts_with('<') { "" } else { "= " };
                    let _ = write!(out, " p {sep}{p} |");
                }
                None => {
                    let _ = write!(out, " — |");
                }
            }
        }
        let ys: Vec<f64> = records
            .iter()
            .zip(planned)
            .filter_map(|(r, _)| r.number(&t.response))
            .collect();
        let (lo, hi) = ys
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(*y), b.max(*y))
            });
        let (band_lo, band_hi) = (t.value - t.band(), t.value + t.band());
        let _ = writeln!(
            out,
            " {} … {} | {} … {} |",
            significant(lo, 4),
            significant(hi, 4),
            significant(band_lo, 4),
            significant(band_hi, 4)
        );
        if moving.is_empty() {
            findings.push(format!(
                "- {}: no factor moves it (its reduced model is its mean): these factors cannot steer it.",
                t.response
            ));
        }
        if band_hi < lo || band_lo > hi {
            findings.push(format!(
                "- {}: every run lies {} its band ({} … {} against {} … {}): no setting in this box reaches it.",
                t.response,
                if band_hi < lo { "above" } else { "below" },
                significant(lo, 4),
                significant(hi, 4),
                significant(band_lo, 4),
                significant(band_hi, 4)
            ));
        }
        moved_by.push(moving);
    }
    for (i, n) in names.iter().enumerate() {
        if !moved_by.iter().any(|m| m.contains(&i)) {
            findings.push(format!(
                "- {n} moves no target: these tests do not pin it down."
            ));
        }
        let targets_of = |k: usize| -> Vec<usize> {
            (0..moved_by.len())
                .filter(|&t| moved_by[t].contains(&k))
                .collect()
        };
        for (j, other) in names.iter().enumerate().skip(i + 1) {
            let (a, b) = (targets_of(i), targets_of(j));
            if a.len() == 1 && a == b {
                findings.push(format!(
                    "- {n} and {other} move only {}: they trade off on it, and these tests cannot tell them apart.",
                    study.spec.targets[a[0]].response
                ));
            }
        }
    }
    let _ = writeln!(out);
    if findings.is_empty() {
        let _ = writeln!(
            out,
            "Every target is moved by some factor and spanned by the runs; every factor moves a target.\n"
        );
    } else {
        for f in findings {
            let _ = writeln!(out, "{f}");
        }
        let _ = writeln!(out);
    }
}

#[allow(clippy::too_many_arguments)]
fn rsm_report(
    study: &CalibrationPlan,
    counters: &Counters,
    models: &[ResponseModel],
    planned: &[PlannedRun],
    records: &[RunRecord],
    optimum: &Optimum,
    extents: &[FactorExtent],
    feasible_points: usize,
    feasible_tried: usize,
    verification: Option<&Verification>,
    plots: &PlotNames,
) -> String {
    let mut out = String::new();
    report_header(&mut out, study, counters);
    let design = &study.spec.design;
    let names = factor_names(study);
    let _ = writeln!(
        out,
        "## Design and runs\n\n{:?} design, {} runs ({} distinct points), written to `design.csv`.\n",
        design.kind,
        planned.len(),
        {
            let mut distinct: Vec<&Vec<f64>> = Vec::new();
            for p in planned {
                if !distinct.contains(&&p.coded) {
                    distinct.push(&p.coded);
                }
            }
            distinct.len()
        }
    );
    let _ = write!(out, "| run | rep |");
    for n in &names {
        let _ = write!(out, " {n} |");
    }
    for r in &study.responses {
        let _ = write!(out, " {r} |");
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "|{}",
        "---|".repeat(2 + names.len() + study.responses.len())
    );
    for (p, rec) in planned.iter().zip(records) {
        let _ = write!(out, "| {} | {} |", p.label, p.replicate);
        for a in &p.actual {
            let _ = write!(out, " {a} |");
        }
        for r in &study.responses {
            let _ = write!(
                out,
                " {} |",
                rec.number(r).map_or("–".into(), |v| format!("{v:.4}"))
            );
        }
        let _ = writeln!(out);
    }
    let analysis = &study.spec.analysis;
    let _ = writeln!(out);
    for (m, (scatter, contours)) in models.iter().zip(plots.scatter.iter().zip(&plots.contours)) {
        let _ = writeln!(out, "## Response {}\n", m.response);
        let _ = writeln!(
            out,
            "### Full quadratic model\n\n```\n{}```\n",
            m.full.anova_text()
        );
        let removed: Vec<String> = m
            .removed
            .iter()
            .map(|s| format!("{} (p = {})", s.removed, format_p(Some(s.p_value))))
            .collect();
        let _ = writeln!(
            out,
            "### Reduced model ({:?} reduction at α = {})\n\nRemoved: {}.\n\n```\n{}```\n",
            analysis.reduction,
            analysis.alpha,
            if removed.is_empty() {
                "nothing".to_string()
            } else {
                removed.join(", ")
            },
            m.reduced.anova_text()
        );
        let _ = writeln!(out, "```\n{}```\n", m.reduced.coefficients_text(None));
        if let Some(lof) = &m.reduced.anova.lack_of_fit {
            let _ = writeln!(
                out,
                "Lack of fit against the pure error of the replicates: p = {}.\n",
                format_p(lof.p_value)
            );
        }
        let _ = writeln!(out, "![predicted vs actual]({scatter})\n");
        let _ = writeln!(
            out,
            "Response surface over each pair of factors, the others at their centre (red line: \
             the target; dots: design points in that plane; cross: the optimum's projection):\n"
        );
        for c in contours {
            let _ = writeln!(out, "![contour]({c})");
        }
        let _ = writeln!(out);
    }

    identifiability(&mut out, study, models, planned, records);
    let _ = writeln!(
        out,
        "## Optimum (Derringer–Suich desirability on the reduced surfaces)\n"
    );
    let _ = writeln!(out, "Overall desirability D = {:.4}.\n", optimum.overall);
    let _ = writeln!(out, "| factor | coded | actual |");
    let _ = writeln!(out, "|---|---|---|");
    for (f, c) in study.factors.iter().zip(&optimum.coded) {
        let _ = writeln!(
            out,
            "| {} | {c:.4} | {:.4} {} |",
            f.factor.name,
            f.factor.to_actual(*c),
            f.factor.unit
        );
    }
    let _ = writeln!(out, "\n| response | predicted | target | d |");
    let _ = writeln!(out, "|---|---|---|---|");
    for ((t, y), d) in study
        .spec
        .targets
        .iter()
        .zip(&optimum.responses)
        .zip(&optimum.desirabilities)
    {
        let _ = writeln!(out, "| {} | {y:.4} | {} | {d:.4} |", t.response, t.value);
    }
    let _ = writeln!(out, "\n## Feasible set\n");
    let _ = writeln!(
        out,
        "{feasible_points} of {feasible_tried} start points reach every target band on the \
         reduced surfaces.\n"
    );
    if feasible_points > 0 {
        let _ = writeln!(out, "| factor | feasible coded range | feasible actual range | share of the box | verdict |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for (f, e) in study.factors.iter().zip(extents) {
            let _ = writeln!(
                out,
                "| {} | {:.3} … {:.3} | {:.4} … {:.4} {} | {:.0} % | {} |",
                e.factor,
                e.coded_min,
                e.coded_max,
                f.factor.to_actual(e.coded_min),
                f.factor.to_actual(e.coded_max),
                f.factor.unit,
                100.0 * e.coverage,
                e.determination
            );
        }
        let determined: Vec<&str> = extents
            .iter()
            .filter(|e| e.determination == Determination::Determined)
            .map(|e| e.factor.as_str())
            .collect();
        let free: Vec<&str> = extents
            .iter()
            .filter(|e| e.determination != Determination::Determined)
            .map(|e| e.factor.as_str())
            .collect();
        let _ = writeln!(
            out,
            "\nDetermined by the targets: {}. Not (or only partly) determined: {}.",
            if determined.is_empty() {
                "none".into()
            } else {
                determined.join(", ")
            },
            if free.is_empty() {
                "none".into()
            } else {
                free.join(", ")
            }
        );
        if study.spec.targets.len() < study.factors.len() {
            let _ = writeln!(
                out,
                "With {} targets for {} factors the optimum above is one member of this set, \
                 not the calibrated value of every factor.",
                study.spec.targets.len(),
                study.factors.len()
            );
        }
        let _ = writeln!(out);
    } else {
        let _ = writeln!(
            out,
            "No factor combination in the box meets every target within its tolerance: the \
             optimum is the best compromise, and the model or the ranges need revisiting.\n"
        );
    }
    if let Some(v) = verification {
        report_verification(
            &mut out,
            study,
            v,
            "The DEM run at the optimum, with the base seeds; its errors include the surfaces' \
             prediction error and the run-to-run scatter.",
        );
    }
    out
}

/// Checks the calibration file and lists its runs, each with its hash and whether the study
/// directory already holds its result; runs nothing.
pub fn plan(path: &Path, out: Option<&Path>) -> Result<String, String> {
    let study = CalibrationPlan::load(path)?;
    let out_dir = out.map_or_else(|| study.default_out_dir(), Path::to_path_buf);
    let dir = BatchDir { root: out_dir };
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{}: valid; base scenario {} ({} factors, {} targets, method {:?})",
        study.origin,
        study.scenario_path.display(),
        study.factors.len(),
        study.spec.targets.len(),
        study.spec.method
    );
    for f in &study.factors {
        let _ = writeln!(
            text,
            "  {} → {} [{} | {} | {}] {}",
            f.factor.name,
            f.paths_text(),
            f.factor.low,
            f.factor.centre(),
            f.factor.high,
            f.factor.unit
        );
    }
    match study.spec.method {
        Method::Rsm => {
            let design = study.design()?;
            let planned = study.plan_design(&design)?;
            let cached = planned
                .iter()
                .filter(|p| dir.read_record(&p.resolved.hash).is_some())
                .count();
            let _ = writeln!(
                text,
                "{} runs, {} already in {}; then a verification run at the optimum{}",
                planned.len(),
                cached,
                dir.runs().display(),
                if study.spec.verification.run {
                    ""
                } else {
                    " (off)"
                }
            );
            for p in &planned {
                let _ = writeln!(
                    text,
                    "  run {:>3}  rep {}  coded {:?}  {}  {}",
                    p.label,
                    p.replicate,
                    p.coded,
                    p.resolved.hash,
                    if dir.read_record(&p.resolved.hash).is_some() {
                        "cached"
                    } else {
                        "to run"
                    }
                );
            }
        }
        Method::NelderMead => {
            let nm = &study.spec.nelder_mead;
            let _ = writeln!(
                text,
                "Nelder–Mead on the DEM from {:?} (coded), at most {} runs",
                nm.start
                    .clone()
                    .unwrap_or_else(|| vec![0.0; study.factors.len()]),
                nm.budget
            );
        }
    }
    Ok(text)
}
