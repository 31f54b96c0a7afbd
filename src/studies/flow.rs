//! The whole study in one call, as `dibble study` runs it: the plan, checked → every run
//! through the shared batch runner (parallel, cached by the hash of the resolved scenario,
//! resumable) → `results.csv` (kept whole after every finished run) → `summary.csv` and the
//! plots over the finished runs. A run that fails leaves its point with fewer runs (its `n`
//! in summary.csv says so) and is listed in [`StudyOutcome::failures`]; an interrupt ends the
//! study with [`RunError::BatchInterrupted`] after the runs in flight wrote checkpoints, and
//! the same command then goes on where it stopped.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::plan::{optional_text, value_number, PlannedRun, StudyPlan};
use super::plots::{heat_map, response_lines, HeatMap, StatsCurve};
use super::tables::{
    point_summaries, write_summary, FinishedRuns, PointSummary, Stats, StudyTable,
};
use crate::batch::runner::{run_batch, BatchDir, BatchOptions, Executor, RunRecord, RunRequest};
use crate::io::numbers::significant;
use crate::io::plot::file_safe;
use crate::run::{RunControl, RunError};

/// Options of one study.
#[derive(Debug, Clone, Default)]
pub struct StudyOptions {
    /// Output directory (default `out/<name>`).
    pub out: Option<PathBuf>,
    /// Runs at a time (overrides the file).
    pub jobs: Option<usize>,
    /// Threads per run (overrides the file).
    pub threads_per_run: Option<usize>,
    /// Progress bar on stderr.
    pub progress: bool,
    /// Handed to every run (an interrupt ends the study, keeping what finished).
    pub control: RunControl,
}

/// What a study produced.
#[derive(Debug, Clone)]
pub struct StudyOutcome {
    /// The study directory.
    pub out_dir: PathBuf,
    /// Runs the study asked for.
    pub runs_requested: usize,
    /// DEM runs executed now.
    pub executed: usize,
    /// Runs answered by run files already present.
    pub cache_hits: usize,
    /// Why runs failed, one line per failed run.
    pub failures: Vec<String>,
    /// The responses tabulated, in the columns' order.
    pub responses: Vec<String>,
    /// One summary per point.
    pub points: Vec<PointSummary>,
    /// The plots written.
    pub plots: Vec<PathBuf>,
    /// A short text summary for the terminal.
    pub summary: String,
}

/// Runs the study file at `path` with `executor` (normally
/// [`crate::batch::runner::dem_executor`]).
pub fn run_study(
    path: &Path,
    options: &StudyOptions,
    executor: &Executor<'_>,
) -> Result<StudyOutcome, RunError> {
    let plan = StudyPlan::load(path)?;
    run_plan(&plan, options, executor)
}

fn request_of(run: &PlannedRun) -> RunRequest {
    // The replicate seeds decide the pot and bed built: runs of one replicate share them.
    RunRequest::new(
        &run.run.to_string(),
        &format!("replicate {}", run.replicate),
        &run.overrides,
        run.resolved.clone(),
    )
}

/// Runs a loaded study (see the module docs).
pub fn run_plan(
    plan: &StudyPlan,
    options: &StudyOptions,
    executor: &Executor<'_>,
) -> Result<StudyOutcome, RunError> {
    let out_dir = options
        .out
        .clone()
        .unwrap_or_else(|| plan.default_out_dir());
    let dir = BatchDir::create(&out_dir)?;
    let batch = BatchOptions::new(
        options.jobs.or(plan.spec.batch.jobs),
        options.threads_per_run.or(plan.spec.batch.threads_per_run),
        options.progress,
    )
    .with_spec(&plan.spec.batch)
    .with_control(options.control.clone());
    let table = StudyTable::of(plan);
    let requests: Vec<RunRequest> = plan.runs.iter().map(request_of).collect();
    let report = run_batch(&dir, &requests, &table, &batch, executor)?;
    let done = report.results.iter().filter(|r| r.is_ok()).count();
    if report.interrupted {
        return Err(RunError::BatchInterrupted(format!(
            "{done} of {} runs of the study finished, their rows in {}",
            requests.len(),
            dir.root.join("results.csv").display()
        )));
    }
    let mut finished: Vec<(usize, &RunRecord)> = Vec::new();
    let mut failures = Vec::new();
    for (run, result) in plan.runs.iter().zip(&report.results) {
        match result {
            Ok(record) => finished.push((run.point, record)),
            Err(e) => failures.push(e.clone()),
        }
    }
    if finished.is_empty() {
        return Err(RunError::Failed(format!(
            "{}: every run of the study failed:\n  {}",
            plan.origin,
            failures.join("\n  ")
        )));
    }
    let responses = responses_of(plan, &finished)?;
    let points = point_summaries(plan, &finished, &responses);
    write_summary(&dir.root.join("summary.csv"), plan, &responses, &points)?;
    let plots = draw_plots(plan, &dir, &finished, &responses)?;
    let mut outcome = StudyOutcome {
        out_dir,
        runs_requested: requests.len(),
        executed: report.executed,
        cache_hits: report.cache_hits + report.from_elsewhere,
        failures,
        responses,
        points,
        plots,
        summary: String::new(),
    };
    outcome.summary = terminal_summary(plan, &outcome);
    Ok(outcome)
}

/// The responses to tabulate: those the file names (each reported by some run), or every
/// numeric observable the runs report.
fn responses_of(plan: &StudyPlan, finished: &FinishedRuns<'_>) -> Result<Vec<String>, String> {
    let reported: BTreeSet<String> = finished
        .iter()
        .flat_map(|(_, r)| r.numeric_names())
        .collect();
    let listing = || reported.iter().cloned().collect::<Vec<_>>().join(", ");
    let responses: Vec<String> = if plan.responses.is_empty() {
        reported.iter().cloned().collect()
    } else {
        plan.responses.clone()
    };
    let check = |key: &str, names: &[String]| -> Result<(), String> {
        match names.iter().find(|n| !reported.contains(*n)) {
            Some(missing) => Err(format!(
                "{}: key '{key}': no run reports a numeric observable \"{missing}\" (they \
                 report: {}); the runs are kept, so a corrected name re-runs nothing",
                plan.origin,
                listing()
            )),
            None => Ok(()),
        }
    };
    check("responses", &plan.responses)?;
    if let Some(plotted) = &plan.plots.responses {
        check("plots.responses", plotted)?;
    }
    Ok(responses)
}

/// The values of factor `f` as labels, in the order of the file, with `default` last when a
/// point leaves the factor at a value the scenario does not write out.
fn level_texts(plan: &StudyPlan, f: usize) -> Vec<String> {
    let mut texts: Vec<String> = plan.factors[f]
        .values
        .iter()
        .map(|v| optional_text(Some(v)))
        .collect();
    if plan.points.iter().any(|p| p.values[f].is_none()) {
        texts.push(optional_text(None));
    }
    texts
}

fn level_of(plan: &StudyPlan, point: usize, f: usize) -> String {
    optional_text(plan.points[point].values[f].as_ref())
}

/// How the plotted means pool runs: over the replicates, and over the factors that are on
/// no axis.
fn pooled_over(plan: &StudyPlan, axes: &[usize]) -> String {
    let others: Vec<String> = (0..plan.factors.len())
        .filter(|f| !axes.contains(f))
        .map(|f| plan.factors[f].path.to_string())
        .collect();
    match (plan.spec.replicates, others.is_empty()) {
        (1, true) => "one run per point".to_string(),
        (r, true) => format!("{r} replicates"),
        (_, false) => format!("pooled over replicates and {}", others.join(", ")),
    }
}

fn line_curves(
    plan: &StudyPlan,
    finished: &FinishedRuns<'_>,
    response: &str,
    x: usize,
    lines: Option<usize>,
) -> Vec<StatsCurve> {
    let groups: Vec<Option<String>> = match lines {
        None => vec![None],
        Some(l) => level_texts(plan, l).into_iter().map(Some).collect(),
    };
    let in_group = |point: usize, group: &Option<String>| match (lines, group) {
        (Some(l), Some(g)) => level_of(plan, point, l) == *g,
        _ => true,
    };
    let x_of = |point: usize| plan.points[point].values[x].as_ref().and_then(value_number);
    groups
        .iter()
        .filter_map(|group| {
            let mut xs: Vec<f64> = (0..plan.points.len())
                .filter(|&p| in_group(p, group))
                .filter_map(x_of)
                .collect();
            xs.sort_by(f64::total_cmp);
            xs.dedup();
            let points: Vec<(f64, Stats)> = xs
                .iter()
                .filter_map(|&at| {
                    let values: Vec<f64> = finished
                        .iter()
                        .filter(|(p, _)| in_group(*p, group) && x_of(*p) == Some(at))
                        .filter_map(|(_, r)| r.number(response))
                        .collect();
                    Stats::of(&values).map(|s| (at, s))
                })
                .collect();
            let label = match (lines, group) {
                (Some(l), Some(g)) => format!("{} = {g}", plan.factors[l].path),
                _ => String::new(),
            };
            (!points.is_empty()).then_some(StatsCurve { label, points })
        })
        .collect()
}

fn draw_plots(
    plan: &StudyPlan,
    dir: &BatchDir,
    finished: &FinishedRuns<'_>,
    responses: &[String],
) -> Result<Vec<PathBuf>, String> {
    let choice = &plan.plots;
    let plotted: &[String] = choice.responses.as_deref().unwrap_or(responses);
    if plotted.is_empty() || (choice.x.is_none() && choice.heat_map.is_none()) {
        return Ok(Vec::new());
    }
    let plots_dir = dir.root.join("plots");
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| format!("{}: cannot create directory: {e}", plots_dir.display()))?;
    let mut written = Vec::new();
    for response in plotted {
        if let Some(x) = choice.x {
            let curves = line_curves(plan, finished, response, x, choice.lines);
            if !curves.is_empty() {
                let x_path = plan.factors[x].path.as_str();
                let path = plots_dir.join(format!(
                    "{}-vs-{}.svg",
                    file_safe(response),
                    file_safe(x_path)
                ));
                let axes: Vec<usize> = std::iter::once(x).chain(choice.lines).collect();
                let spread = match plan.spec.replicates {
                    1 => "",
                    _ => " ± SD",
                };
                let title = format!("{response}: mean{spread} ({})", pooled_over(plan, &axes));
                response_lines(&path, &title, x_path, response, &curves)?;
                written.push(path);
            }
        }
        if let Some((a, b)) = choice.heat_map {
            let (xs, ys) = (level_texts(plan, a), level_texts(plan, b));
            let cells: Vec<Vec<Option<f64>>> = xs
                .iter()
                .map(|xv| {
                    ys.iter()
                        .map(|yv| {
                            let values: Vec<f64> = finished
                                .iter()
                                .filter(|(p, _)| {
                                    level_of(plan, *p, a) == *xv && level_of(plan, *p, b) == *yv
                                })
                                .filter_map(|(_, r)| r.number(response))
                                .collect();
                            Stats::of(&values).map(|s| s.mean)
                        })
                        .collect()
                })
                .collect();
            if cells.iter().flatten().any(Option::is_some) {
                let path = plots_dir.join(format!("{}-heat-map.svg", file_safe(response)));
                let title = format!("{response}: mean ({})", pooled_over(plan, &[a, b]));
                heat_map(
                    &path,
                    &HeatMap {
                        title: &title,
                        x_label: plan.factors[a].path.as_str(),
                        y_label: plan.factors[b].path.as_str(),
                        x_values: xs,
                        y_values: ys,
                        cells,
                    },
                )?;
                written.push(path);
            }
        }
    }
    Ok(written)
}

fn terminal_summary(plan: &StudyPlan, outcome: &StudyOutcome) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "study {}: {} points × {} replicates = {} runs ({} run now, {} from earlier runs)",
        plan.name,
        plan.points.len(),
        plan.spec.replicates,
        outcome.runs_requested,
        outcome.executed,
        outcome.cache_hits
    );
    // The named responses, at most two, point by point; every numeric observable is too
    // many for a terminal.
    let shown: Vec<usize> = (0..plan.responses.len().min(2)).collect();
    for s in &outcome.points {
        let mut line = format!("  point {}: {}", s.point, s.values.describe(&plan.factors));
        for &k in &shown {
            let name = &outcome.responses[k];
            match s.stats[k] {
                Some(st) => {
                    let _ = write!(line, "; {name} {}", significant(st.mean, 4));
                    if let Some(sd) = st.sd {
                        let _ = write!(line, " ± {}", significant(sd, 2));
                    }
                    let _ = write!(line, " (n {})", st.n);
                }
                None => {
                    let _ = write!(line, "; {name} –");
                }
            }
        }
        let _ = writeln!(out, "{line}");
    }
    if !outcome.failures.is_empty() {
        let _ = writeln!(
            out,
            "{} of {} runs failed (run the study again to retry them):",
            outcome.failures.len(),
            outcome.runs_requested
        );
        for f in &outcome.failures {
            let _ = writeln!(out, "  {f}");
        }
    }
    let _ = writeln!(
        out,
        "{} responses in {} and {}; {} plots in {}",
        outcome.responses.len(),
        outcome.out_dir.join("results.csv").display(),
        outcome.out_dir.join("summary.csv").display(),
        outcome.plots.len(),
        outcome.out_dir.join("plots").display()
    );
    out
}

/// Checks the study file and lists its runs with their cache state in `out` (default
/// `out/<name>`), without running any.
pub fn plan_text(path: &Path, out: Option<&Path>) -> Result<String, String> {
    let plan = StudyPlan::load(path)?;
    let out_dir = out.map_or_else(|| plan.default_out_dir(), Path::to_path_buf);
    let dir = BatchDir { root: out_dir };
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{}: valid; base scenario {} ({} factors, {} points × {} replicates = {} runs)",
        plan.origin,
        plan.scenario_path.display(),
        plan.factors.len(),
        plan.points.len(),
        plan.spec.replicates,
        plan.runs.len()
    );
    for f in &plan.factors {
        let values: Vec<String> = f.values.iter().map(|v| optional_text(Some(v))).collect();
        let _ = writeln!(text, "  {}: {}", f.path, values.join(", "));
    }
    if plan.spec.replicates > 1 {
        let seeds: Vec<String> = plan
            .replicate_seeds
            .seeds
            .iter()
            .map(|(p, v)| format!("{p} (base {v})"))
            .collect();
        let _ = writeln!(text, "  replicate r adds r to {}", seeds.join(" and "));
    }
    let cached = plan
        .runs
        .iter()
        .filter(|r| dir.read_record(&r.resolved.hash).is_some())
        .count();
    let _ = writeln!(
        text,
        "{} runs, {} already in {}",
        plan.runs.len(),
        cached,
        dir.runs().display()
    );
    for r in &plan.runs {
        let _ = writeln!(
            text,
            "  run {:>3}  point {:>3}  rep {}  {}  {:<6}  {}",
            r.run,
            r.point + 1,
            r.replicate,
            r.resolved.hash,
            if dir.read_record(&r.resolved.hash).is_some() {
                "cached"
            } else {
                "to run"
            },
            plan.points[r.point].describe(&plan.factors)
        );
    }
    Ok(text)
}
