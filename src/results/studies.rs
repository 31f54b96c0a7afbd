//! The studies of the results document: each study of the plan's `studies` list run through
//! `dibble study` (its runs cached in `<out>/<name>/`, so a second `dibble results`
//! re-runs nothing) and its responses set, point by point, as mean ± SD over the replicates
//! beside the measured value of the same observable. A chaotic observable (the matrix loss)
//! is judged by its mean against the measured value in units of the mean's standard error,
//! never by one run.

use super::{fmt, read_measurements, show, simulated_name, Measured};
use crate::batch::runner::dem_executor;
use crate::run::{RunControl, RunError};
use crate::studies::flow::{run_plan, StudyOptions};
use crate::studies::plan::StudyPlan;
use crate::studies::tables::Stats;
use std::fmt::Write as _;
use std::path::Path;

/// Runs the studies `files` (relative to `base`) into `out` and returns their sections.
pub(super) fn section(
    base: &Path,
    files: &[String],
    measurements: &Path,
    out: &Path,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    let measured = read_measurements(measurements)?;
    let mut text = String::new();
    for file in files {
        let plan = StudyPlan::load(&base.join(file))?;
        let dir = out.join(crate::io::plot::file_safe(&plan.name));
        let options = StudyOptions {
            out: Some(dir.clone()),
            progress,
            control: control.clone(),
            ..StudyOptions::default()
        };
        let outcome = run_plan(&plan, &options, &dem_executor)?;
        let first = plan.runs.first().map(|r| &r.resolved);
        let kind = first.map_or("", |r| r.scenario.spec.kind.as_str());
        let height_mm = first
            .and_then(|r| r.text.parse::<toml::Table>().ok())
            .and_then(|t| t.get("drop")?.get("height")?.as_float())
            .map(|h| (h * 1e3).round());
        let _ = writeln!(
            text,
            "## Study: {} (`dibble study scenarios/{file}`)\n",
            plan.name
        );
        let _ = writeln!(
            text,
            "{} runs of `{}` (`kind = \"{kind}\"`), {} replicate{} a point (pot packing and film phase); {} run now, {} from the cache in `{}`{}.\n",
            outcome.runs_requested,
            plan.scenario_path
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
            plan.spec.replicates,
            if plan.spec.replicates == 1 { "" } else { "s" },
            outcome.executed,
            outcome.cache_hits,
            dir.display(),
            if outcome.failures.is_empty() {
                String::new()
            } else {
                format!("; {} failed: {}", outcome.failures.len(), outcome.failures.join("; "))
            }
        );
        for point in &outcome.points {
            let label = point.values.describe(&plan.factors);
            if outcome.points.len() > 1 || !label.is_empty() {
                let _ = writeln!(text, "Point {}: {label}\n", point.point);
            }
            let _ = writeln!(
                text,
                "| response | mean ± SD (n) | SE of the mean | measured | verdict |"
            );
            let _ = writeln!(text, "|---|---|---|---|---|");
            for (response, stats) in outcome.responses.iter().zip(&point.stats) {
                let m = measured_for(&measured, kind, height_mm, response);
                let _ = writeln!(
                    text,
                    "| `{response}` | {} | {} | {} | {} |",
                    stats.as_ref().map_or("—".into(), spread),
                    stats
                        .as_ref()
                        .and_then(standard_error)
                        .map_or("—".into(), |se| fmt(Some(se), "")),
                    m.map_or("—".into(), |m| format!("{} {}", show(m.value), m.unit)
                        .trim_end()
                        .to_string()),
                    match (stats, m) {
                        (Some(s), Some(m)) => verdict(s, m.value),
                        _ => "—".into(),
                    }
                );
            }
            let _ = writeln!(text);
        }
    }
    Ok(text)
}

/// The measured row a study's `response` is read against: same kind (a drop's rebound is
/// the bounce test's, the same drop with its rebound tracked), same drop height.
fn measured_for<'a>(
    measured: &'a [Measured],
    kind: &str,
    height_mm: Option<f64>,
    response: &str,
) -> Option<&'a Measured> {
    measured.iter().find(|m| {
        (m.experiment == kind || (kind == "drop" && m.experiment == "bounce"))
            && simulated_name(&m.observable) == Some(response)
            && match (m.condition.get("height_mm"), height_mm) {
                (Some(h), Some(mm)) => h.parse::<f64>().ok() == Some(mm),
                (Some(_), None) => false,
                (None, _) => true,
            }
    })
}

fn spread(s: &Stats) -> String {
    match s.sd {
        Some(sd) => format!(
            "{} ± {} ({})",
            fmt(Some(s.mean), ""),
            fmt(Some(sd), ""),
            s.n
        ),
        None => format!("{} ({})", fmt(Some(s.mean), ""), s.n),
    }
}

fn standard_error(s: &Stats) -> Option<f64> {
    s.sd.map(|sd| sd / (s.n as f64).sqrt())
}

/// The replicates' mean against a measured value (in standard errors of the mean) or range.
fn verdict(s: &Stats, measured: (f64, f64)) -> String {
    let (lo, hi) = measured;
    if lo != hi {
        return if (lo..=hi).contains(&s.mean) {
            "mean in range".into()
        } else if s.mean > hi {
            format!("mean above by {:.3}", s.mean - hi)
        } else {
            format!("mean below by {:.3}", lo - s.mean)
        };
    }
    let off = format!("{:+.1} %", 100.0 * (s.mean - lo) / lo);
    match standard_error(s) {
        Some(se) if se > 0.0 => {
            let z = (s.mean - lo) / se;
            if z.abs() <= 1.0 {
                format!("{off}, within one SE ({z:+.2} SE)")
            } else {
                format!("{off} ({z:+.2} SE)")
            }
        }
        _ => off,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(mean: f64, sd: f64, n: usize) -> Stats {
        Stats {
            mean,
            sd: Some(sd),
            n,
        }
    }

    #[test]
    fn a_mean_is_judged_in_standard_errors_and_against_a_range() {
        // 5 replicates, SD 1.0: SE 0.447; 5.2 against 5.02 is 0.40 SE off.
        let v = verdict(&stats(5.2, 1.0, 5), (5.02, 5.02));
        assert!(v.contains("within one SE") && v.contains("+0.40 SE"), "{v}");
        let v = verdict(&stats(7.0, 1.0, 5), (5.02, 5.02));
        assert!(!v.contains("within") && v.contains("+4.43 SE"), "{v}");
        assert_eq!(verdict(&stats(0.3, 0.02, 5), (0.24, 0.36)), "mean in range");
        assert_eq!(
            verdict(&stats(0.39, 0.02, 5), (0.24, 0.36)),
            "mean above by 0.030"
        );
    }
}
