//! The commands of the compare → diagnose → add-effect loop: `dibble compare`, `diagnose`,
//! `synth` and `ledger`. Each returns the text to print; an interrupt is told apart so that
//! the binary exits with 130.

use super::compare::compare;
use super::diagnose::{diagnose, report, DiagnoseOptions, Verdict};
use super::engine::{Engine, EngineOptions};
use super::ledger;
use super::measurements::Measurements;
use super::model_file::{ComparisonModel, Variant};
use crate::io::numbers::significant;
use crate::run::{RunControl, RunError};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options every command of the loop shares.
#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// Directory of the runs and reports (default `out/<model name>`); runs already in it
    /// are not re-run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The ledger each comparison is appended to.
    #[arg(long, default_value = "out/ledger.csv")]
    pub ledger: PathBuf,
    /// DEM runs at a time (default: the model file's, else cores / threads per run).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Worker threads of each run (default 1).
    #[arg(long, visible_alias = "threads-per-run")]
    pub threads: Option<usize>,
    /// Draw no progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Leave out measured rows the model does not simulate:
    /// `EXPERIMENT[:OBSERVABLE][@COLUMN=VALUE]`, comma-separated (each must name rows of the
    /// file).
    #[arg(long, value_delimiter = ',')]
    pub skip: Vec<String>,
}

/// Reads the measurements, leaving out the rows `skip` names (each must name some).
fn read_measurements(path: &Path, skip: &[String]) -> Result<(Measurements, String), RunError> {
    Ok(Measurements::read(path)?.without(skip)?)
}

/// `dibble compare MODEL.toml MEASUREMENTS.csv`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// The model under test (TOML: experiments, parameters, effects).
    pub model: PathBuf,
    /// Measured data (CSV in the measurement format).
    pub measurements: PathBuf,
    /// A label for this revision in the ledger.
    #[arg(long, default_value = "")]
    pub label: String,
    /// Shared options.
    #[command(flatten)]
    pub common: LoopArgs,
}

/// `dibble diagnose MODEL.toml MEASUREMENTS.csv`.
#[derive(Debug, Clone, Args)]
pub struct DiagnoseArgs {
    /// The model under test.
    pub model: PathBuf,
    /// Measured data.
    pub measurements: PathBuf,
    /// Effects to try, comma-separated (default: every effect the model does not have on).
    #[arg(long, value_delimiter = ',')]
    pub effects: Option<Vec<String>>,
    /// Significant candidates confirmed by re-calibration.
    #[arg(long, default_value_t = 2)]
    pub confirm: usize,
    /// Levenberg–Marquardt iterations of each re-calibration (each one variant's runs: the
    /// Jacobian is the sensed one, updated by each trial point).
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// Keep measured rows out of every fit and judge the re-calibrations on predicting them:
    /// `EXPERIMENT[:OBSERVABLE][@COLUMN=VALUE]`, comma-separated (e.g.
    /// `drop:impact_force_n@drop_height_mm=50`).
    #[arg(long = "hold-out", value_delimiter = ',')]
    pub hold_out: Vec<String>,
    /// Shared options.
    #[command(flatten)]
    pub common: LoopArgs,
}

/// `dibble synth TRUTH.toml CONDITIONS.csv --noise 3% --seed N --out DATA.csv`.
#[derive(Debug, Clone, Args)]
pub struct SynthArgs {
    /// The truth model.
    pub truth: PathBuf,
    /// The conditions and observables to measure (the measurement format; values ignored).
    pub conditions: PathBuf,
    /// Relative SD of the noise: 3% or 0.03.
    #[arg(long, default_value = "3%")]
    pub noise: String,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The measurements file written.
    #[arg(long = "out")]
    pub data: PathBuf,
    /// Directory of the truth's runs (default `out/<model name>`).
    #[arg(long)]
    pub runs: Option<PathBuf>,
    /// DEM runs at a time.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Worker threads of each run.
    #[arg(long, visible_alias = "threads-per-run")]
    pub threads: Option<usize>,
}

/// `dibble ledger`.
#[derive(Debug, Clone, Args)]
pub struct LedgerArgs {
    /// The ledger.
    #[arg(long, default_value = "out/ledger.csv")]
    pub file: PathBuf,
    /// Only this model's rows.
    #[arg(long)]
    pub model: Option<String>,
    /// The plot written (default: beside the ledger, ledger.svg).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

fn check_counts(jobs: Option<usize>, threads: Option<usize>) -> Result<(), RunError> {
    for (flag, value) in [("--jobs", jobs), ("--threads", threads)] {
        if value == Some(0) {
            return Err(format!("{flag}: expected at least 1").into());
        }
    }
    Ok(())
}

fn engine_options(args: &LoopArgs, progress: bool, control: &RunControl) -> EngineOptions {
    EngineOptions {
        jobs: args.jobs,
        threads_per_run: args.threads,
        progress: progress && !args.no_progress,
        control: control.clone(),
    }
}

fn interrupted(control: &RunControl) -> impl Fn(RunError) -> RunError + '_ {
    move |e| match e {
        RunError::Failed(m) if control.interrupted() => RunError::BatchInterrupted(m),
        other => other,
    }
}

fn root(model: &ComparisonModel, out: &Option<PathBuf>) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| Path::new("out").join(crate::io::plot::file_safe(&model.name)))
}

/// What `compare` and `diagnose` open with: the counts checked, the model and the
/// measurements read (with the line on what `--skip` left out) and the directory of runs.
struct Opened {
    model: ComparisonModel,
    measurements: Measurements,
    skipped: String,
    root: PathBuf,
}

fn open(common: &LoopArgs, model: &Path, measurements: &Path) -> Result<Opened, RunError> {
    check_counts(common.jobs, common.threads)?;
    let model = ComparisonModel::load(model)?;
    let (measurements, skipped) = read_measurements(measurements, &common.skip)?;
    let measurements = model.route(measurements);
    let root = root(&model, &common.out);
    Ok(Opened {
        model,
        measurements,
        skipped,
        root,
    })
}

/// The engine of a loop command over `model`, its runs below `root`.
fn loop_engine<'a>(
    model: &'a ComparisonModel,
    root: &Path,
    common: &LoopArgs,
    progress: bool,
    control: &RunControl,
) -> Result<Engine<'a>, RunError> {
    Ok(Engine::new(
        model,
        root,
        &engine_options(common, progress, control),
        &crate::batch::runner::dem_executor,
    )?)
}

/// Runs `dibble compare`.
pub fn run_compare(
    args: &CompareArgs,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    let Opened {
        model,
        measurements,
        skipped,
        root,
    } = open(&args.common, &args.model, &args.measurements)?;
    let engine = loop_engine(&model, &root, &args.common, progress, control)?;
    let variant = model.baseline();
    let outcome = compare(&engine, &variant, &measurements, &root.join("compare"))
        .map_err(interrupted(control))?;
    let entry = ledger::entry(
        &model,
        &variant,
        &measurements.file,
        &outcome.comparison,
        &args.label,
        "compare",
    )?;
    let entry = ledger::append(&args.common.ledger, entry)?;
    let mut s = skipped;
    let _ = writeln!(
        s,
        "{} against {}: {}",
        model.name, measurements.file, outcome.summary
    );
    for r in outcome.comparison.failing() {
        let _ = writeln!(
            s,
            "  fails: {} {} at [{}]: predicted {} against {} (z = {})",
            r.measured.experiment,
            r.measured.observable,
            r.measured.condition_text(),
            significant(r.predicted.mean, 4),
            significant(r.measured.value, 4),
            significant(r.z, 3)
        );
    }
    let _ = writeln!(
        s,
        "{} runs ({} executed, {} from the cache) in {} s; report {}",
        outcome.executed + outcome.cached,
        outcome.executed,
        outcome.cached,
        significant(outcome.wall_seconds, 3),
        outcome.out_dir.join("report.md").display()
    );
    let _ = writeln!(
        s,
        "ledger {}: revision {}",
        args.common.ledger.display(),
        entry.revision
    );
    Ok(s)
}

/// Runs `dibble diagnose`.
pub fn run_diagnose(
    args: &DiagnoseArgs,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    let started = std::time::Instant::now();
    let Opened {
        model,
        measurements,
        mut skipped,
        root,
    } = open(&args.common, &args.model, &args.measurements)?;
    let (measurements, held_out) = if args.hold_out.is_empty() {
        (measurements, None)
    } else {
        let (fitted, held, note) = measurements.split(&args.hold_out, "--hold-out")?;
        if let Some(note) = note {
            let _ = writeln!(skipped, "held out of the fits: {note}");
        }
        (fitted, Some(held))
    };
    let engine = loop_engine(&model, &root, &args.common, progress, control)?;
    let options = DiagnoseOptions {
        candidates: args.effects.clone(),
        confirm: args.confirm,
        iterations: args.iterations,
        held_out,
        ..DiagnoseOptions::default()
    };
    let d = diagnose(&engine, &measurements, &options).map_err(interrupted(control))?;
    let dir = root.join("diagnose");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let text = report(&model, &measurements, &d);
    crate::io::write_atomic(&dir.join("report.md"), text.as_bytes())?;
    write_candidates(&dir.join("candidates.csv"), &d)?;
    // The ledger gets the model as it stands and every re-calibration made.
    let mut revisions = Vec::new();
    let baseline = model.baseline();
    let e = ledger::entry(
        &model,
        &baseline,
        &measurements.file,
        &d.baseline,
        "as it stands",
        "diagnose",
    )?;
    revisions.push(ledger::append(&args.common.ledger, e)?);
    if let Some(r) = &d.recalibrated {
        let e = ledger::entry(
            &model,
            &r.variant,
            &measurements.file,
            &r.comparison,
            "re-calibrated",
            "diagnose",
        )?;
        revisions.push(ledger::append(&args.common.ledger, e)?);
    }
    for c in &d.confirmations {
        let v: &Variant = &c.with_effect.variant;
        let e = ledger::entry(
            &model,
            v,
            &measurements.file,
            &c.with_effect.comparison,
            &format!("+ {} re-calibrated", c.effect),
            "diagnose",
        )?;
        revisions.push(ledger::append(&args.common.ledger, e)?);
        if c.confirmed {
            let path = dir.join(format!("model-with-{}.toml", c.effect));
            write_model_with(&args.model, &model, v, &path)?;
        }
    }
    let mut s = skipped;
    let _ = writeln!(s, "{}", d.verdict_text);
    let _ = writeln!(s, "ranked candidates:");
    for (k, c) in d.candidates.iter().take(6).enumerate() {
        let _ = writeln!(
            s,
            "  {}. {:<22} T {:>8}  p {:>8}  χ² left {:>8}  ι {:>5}",
            k + 1,
            c.effect.schema.name,
            significant(c.score, 3),
            significant(c.p_value, 2),
            significant(c.remaining_chi2, 3),
            significant(c.identifiability, 2)
        );
    }
    for line in &d.confusable {
        let _ = writeln!(s, "  {line}");
    }
    if let Verdict::AddEffect(name) = &d.verdict {
        let _ = writeln!(
            s,
            "the model with {name}, re-calibrated: {}",
            dir.join(format!("model-with-{name}.toml")).display()
        );
    }
    let _ = writeln!(
        s,
        "{} runs executed in {} s; report {}; ledger revisions {}",
        d.runs_executed,
        significant(started.elapsed().as_secs_f64(), 3),
        dir.join("report.md").display(),
        revisions
            .iter()
            .map(|r| r.revision.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(s)
}

fn write_candidates(path: &Path, d: &super::diagnose::Diagnosis) -> Result<(), String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let e = |e: csv::Error| format!("{}: {e}", path.display());
    w.write_record([
        "rank",
        "effect",
        "score",
        "p_value",
        "remaining_chi2",
        "amplitude",
        "identifiability",
        "match_cosine",
        "reason",
    ])
    .map_err(e)?;
    for (k, c) in d.candidates.iter().enumerate() {
        w.write_record([
            (k + 1).to_string(),
            c.effect.schema.name.to_string(),
            format!("{}", c.score),
            format!("{}", c.p_value),
            format!("{}", c.remaining_chi2),
            format!("{}", c.amplitude),
            format!("{}", c.identifiability),
            format!("{}", c.match_cosine),
            c.reason.clone(),
        ])
        .map_err(e)?;
    }
    crate::io::write_atomic(path, &w.into_inner().map_err(|e| e.to_string())?)
}

/// Writes the model file at `original` with `variant`'s parameter values and effects, its
/// scenario paths made absolute so that it runs from where it is written.
fn write_model_with(
    original: &Path,
    model: &ComparisonModel,
    variant: &Variant,
    path: &Path,
) -> Result<(), String> {
    let text =
        std::fs::read_to_string(original).map_err(|e| format!("{}: {e}", original.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", original.display()))?;
    if let Some(toml::Value::Array(exps)) = table.get_mut("experiment") {
        for (e, m) in exps.iter_mut().zip(&model.experiments) {
            if let Some(t) = e.as_table_mut() {
                let abs =
                    std::fs::canonicalize(&m.scenario_file).unwrap_or(m.scenario_file.clone());
                t.insert(
                    "scenario".into(),
                    toml::Value::String(abs.display().to_string()),
                );
            }
        }
    }
    if let Some(toml::Value::Array(params)) = table.get_mut("parameter") {
        for (p, v) in params.iter_mut().zip(&variant.values) {
            if let Some(t) = p.as_table_mut() {
                t.insert(
                    "value".into(),
                    toml::Value::Float(crate::batch::overrides::round_significant(*v)),
                );
            }
        }
    }
    let effects: Vec<toml::Value> = variant
        .effects
        .iter()
        .map(|e| {
            let mut t = toml::Table::new();
            t.insert("name".into(), toml::Value::String(e.schema.name.into()));
            for (k, v) in &e.values {
                let value = if v.is_infinite() {
                    toml::Value::String("inf".into())
                } else {
                    toml::Value::Float(crate::batch::overrides::round_significant(*v))
                };
                t.insert(k.clone(), value);
            }
            toml::Value::Table(t)
        })
        .collect();
    table.insert("effect".into(), toml::Value::Array(effects));
    let effect_names: Vec<&str> = variant.effects.iter().map(|e| e.schema.name).collect();
    table.insert(
        "name".into(),
        toml::Value::String(format!("{}-with-{}", model.name, effect_names.join("-"))),
    );
    let header = format!(
        "# {} with the effects and parameter values a diagnosis re-calibrated (from {}).\n",
        model.name,
        original.display()
    );
    let body = toml::to_string(&table).map_err(|e| e.to_string())?;
    crate::io::write_atomic(path, format!("{header}{body}").as_bytes())
}

/// Runs `dibble synth`.
pub fn run_synth(
    args: &SynthArgs,
    progress: bool,
    control: &RunControl,
) -> Result<String, RunError> {
    check_counts(args.jobs, args.threads)?;
    let noise = parse_noise(&args.noise).map_err(RunError::Failed)?;
    let model = ComparisonModel::load(&args.truth)?;
    let conditions = Measurements::read_conditions(&args.conditions)?;
    // Simulated by the experiments the rows go to, written back under the names they came with.
    let measured_as: Vec<String> = conditions
        .rows
        .iter()
        .map(|r| r.experiment.clone())
        .collect();
    let conditions = model.route(conditions);
    let root = root(&model, &args.runs);
    let engine = Engine::new(
        &model,
        &root,
        &EngineOptions {
            jobs: args.jobs,
            threads_per_run: args.threads,
            progress,
            control: control.clone(),
        },
        &crate::batch::runner::dem_executor,
    )?;
    let mut data =
        super::synth::synthesize(&engine, &model.baseline(), &conditions, noise, args.seed)
            .map_err(interrupted(control))?;
    for (row, name) in data.rows.iter_mut().zip(measured_as) {
        row.experiment = name;
    }
    if let Some(dir) = args.data.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let text = Measurements::to_csv(&data.condition_columns, &data.rows);
    crate::io::write_atomic(&args.data, text.as_bytes())?;
    Ok(format!(
        "{} synthetic values from {} ({} % noise, seed {}) written to {} ({} runs executed)\n",
        data.rows.len(),
        model.origin,
        significant(100.0 * noise, 3),
        args.seed,
        args.data.display(),
        engine.executed.get()
    ))
}

/// `3%` or `0.03` as 0.03.
pub fn parse_noise(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let value = match t.strip_suffix('%') {
        Some(pct) => pct.trim().parse::<f64>().map(|x| x / 100.0),
        None => t.parse::<f64>(),
    }
    .map_err(|_| format!("--noise: found \"{text}\", expected a relative SD such as 3% or 0.03"))?;
    if !(value >= 0.0 && value.is_finite()) {
        return Err(format!(
            "--noise: found \"{text}\", expected a relative SD ≥ 0"
        ));
    }
    Ok(value)
}

/// Runs `dibble ledger`.
pub fn run_ledger(args: &LedgerArgs) -> Result<String, RunError> {
    let mut entries = ledger::read(&args.file)?;
    if entries.is_empty() {
        return Err(format!(
            "{}: no ledger yet: `dibble compare MODEL.toml MEASUREMENTS.csv` writes its first row",
            args.file.display()
        )
        .into());
    }
    if let Some(m) = &args.model {
        entries.retain(|e| &e.model == m);
    }
    let plot = args
        .plot
        .clone()
        .unwrap_or_else(|| args.file.with_extension("svg"));
    ledger::plot(&entries, &plot)?;
    Ok(format!(
        "{}plot {}\n",
        ledger::table(&entries),
        plot.display()
    ))
}

#[cfg(test)]
mod tests {
    #[test]
    fn noise_reads_percent_and_fraction() {
        assert_eq!(super::parse_noise("3%").unwrap(), 0.03);
        assert_eq!(super::parse_noise("0.05").unwrap(), 0.05);
        assert!(super::parse_noise("x").unwrap_err().contains("--noise"));
    }
}
