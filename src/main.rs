//! The `dibble` command line: parses arguments, calls the library, prints results.

use clap::{Parser, Subcommand};
use dibble::batch::engine::EngineArgs;
use dibble::bench::BoxBench;
use dibble::checkpoint::CheckpointEvery;
use dibble::experiments::{self, RunControl, RunError, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Exit code of a run stopped by the solver's guards.
const EXIT_UNSTABLE: u8 = 3;
/// Exit code of a run stopped by SIGINT or SIGTERM (after writing a checkpoint), as a shell
/// reports a process ended by SIGINT.
const EXIT_INTERRUPTED: u8 = 130;

/// What a batch command watches: a progress bar when stderr is a terminal, and SIGINT/SIGTERM.
/// `engine` (the command's `--engine` and Slurm flags) applies to every batch the command runs.
fn batch_control(engine: EngineArgs) -> Result<(bool, RunControl), RunError> {
    dibble::batch::engine::set_command_line(engine);
    let control = RunControl {
        interrupt: Some(interrupt_flag()?),
        ..RunControl::default()
    };
    Ok((std::io::stderr().is_terminal(), control))
}

#[derive(Parser)]
#[command(
    name = "dibble",
    version,
    about = "DEM co-simulation of transplanting machines"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (the built-in 350 mm free drop, scenarios/drop-350mm.toml, when no file
    /// is given).
    Run {
        /// Scenario file (TOML).
        scenario: Option<PathBuf>,
        /// Output directory (default out/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Write a checkpoint (OUT/checkpoint/) every N steps (5000) or wall-clock interval
        /// (30s, 5m, 2h); one is also written on SIGINT/SIGTERM.
        #[arg(long, value_name = "N|INTERVAL")]
        checkpoint_every: Option<CheckpointEvery>,
    },
    /// Continue an interrupted run from its newest checkpoint, to the same outputs.
    Resume {
        /// The run's output directory.
        out_dir: PathBuf,
        /// The scenario file, if it moved since the run started (it must be unchanged).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Checkpoint cadence (default: the one the run started with).
        #[arg(long, value_name = "N|INTERVAL")]
        checkpoint_every: Option<CheckpointEvery>,
    },
    /// Validate a scenario and its model without running it.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// List what scenario and model files can name: experiment kinds, probe types, and the
    /// sub-models of each contact role.
    Kinds,
    /// Fit response surfaces (full quadratic + ANOVA, reduced models) to a table of runs.
    Rsm(dibble::calibrate::cli::RsmArgs),
    /// Write a design of experiments (Box–Behnken, central composite, factorial, Latin hypercube).
    Doe(dibble::calibrate::cli::DoeArgs),
    /// Desirability optimisation toward targets on fitted surfaces, with the feasible set.
    Optimize(dibble::calibrate::cli::OptimizeArgs),
    /// A whole calibration: design, batch of DEM runs (cached, resumable), response surfaces
    /// with ANOVA, desirability optimum and feasible set, verification run, report.
    Calibrate {
        #[command(flatten)]
        args: dibble::calibrate::cli::CalibrateArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Run the shipped bench-test scenarios (cached) and write the results document: each
    /// scenario's observables beside the study's measurements, stamped with date and commit.
    Results {
        /// Plan: the measurements file and the scenarios to run.
        #[arg(long, default_value = "scenarios/results.toml")]
        plan: PathBuf,
        /// Batch directory of the runs (a second call re-runs nothing).
        #[arg(long, default_value = "out/results")]
        out: PathBuf,
        /// The document written.
        #[arg(long, default_value = "docs/results.md")]
        doc: PathBuf,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// A study: a grid or list of runs over any scenario fields, with replicates, run in
    /// parallel (cached, resumable), tabulated (results.csv, summary.csv) and plotted.
    Study {
        #[command(flatten)]
        args: dibble::studies::cli::StudyArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Compare a model with measurements: every measured condition re-simulated (cached,
    /// parallel, resumable), residuals, normalised residuals, χ², what fails, plots, a
    /// report, and a row in the ledger.
    Compare {
        #[command(flatten)]
        args: dibble::diagnosis::cli::CompareArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Which physical effect the model misses: sensitivities, score statistics,
    /// identifiability, confirmation by re-calibration, a ranked report.
    Diagnose {
        #[command(flatten)]
        args: dibble::diagnosis::cli::DiagnoseArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Synthetic measurements from a truth model, with noise, in the measurement format.
    Synth {
        #[command(flatten)]
        args: dibble::diagnosis::cli::SynthArgs,
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Print the ledger of comparisons and plot the error against revision.
    Ledger(dibble::diagnosis::cli::LedgerArgs),
    /// List the physical effects a model can switch on, with their parameters.
    Effects,
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// The runs of a batch submitted to a cluster (`--engine slurm`): where they are, and
    /// finishing the command that submitted them.
    Batch {
        #[command(subcommand)]
        which: BatchCommand,
    },
}

#[derive(Subcommand)]
enum BatchCommand {
    /// The batch directory's Slurm jobs: runs finished, running, queued, and those that
    /// ended without a result, with the end of their stderr.
    Status {
        /// The batch directory (a calibration's or study's `--out`).
        dir: PathBuf,
    },
    /// Finishes the command that submitted the directory's jobs (with `--no-wait`): runs it
    /// again, which waits for the queued runs, submits again those that failed, then
    /// tabulates and analyses as it would have.
    Collect {
        /// The batch directory.
        dir: PathBuf,
    },
    /// One task of a Slurm array: the manifest's run at SLURM_ARRAY_TASK_ID, into DIR (what
    /// a submitted script calls).
    #[command(hide = true)]
    Task {
        /// The batch directory.
        dir: PathBuf,
        /// The submission's manifest (`DIR/slurm/tasks-<n>.json`).
        manifest: PathBuf,
        /// The task index (default SLURM_ARRAY_TASK_ID).
        #[arg(long)]
        index: Option<usize>,
        /// Worker threads (the task's CPUs).
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// A long run of the benchmark box (default 2 450 spheres × 50 000 steps, 1.2e8
    /// particle-steps) sampling resident memory, to show that it stays flat.
    Soak {
        /// Lattice layers of 35 × 35 spheres.
        #[arg(long, default_value_t = 2)]
        layers: usize,
        /// Steps.
        #[arg(long, default_value_t = 50_000)]
        steps: u64,
        /// Memory samples over the run.
        #[arg(long, default_value_t = 20)]
        samples: u64,
        /// Worker threads.
        #[arg(long)]
        threads: Option<usize>,
        /// The report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// The LIGGGHTS box benchmark (peers/liggghts/in.bench_box).
    Box {
        /// Packing written by gen_spheres.py (x y z r per line).
        #[arg(long)]
        xyz: Option<PathBuf>,
        /// Rolling friction: epsd2 or off.
        #[arg(long, default_value = "epsd2")]
        rolling: String,
        /// Steps of phase 1 (fall and settle).
        #[arg(long, default_value_t = 8000)]
        nfall: u64,
        /// Steps of phase 2 (settled bed).
        #[arg(long, default_value_t = 4000)]
        nbed: u64,
        /// Worker threads.
        #[arg(long)]
        threads: Option<usize>,
        /// One JSON line per phase.
        #[arg(long)]
        json: bool,
        /// Print a thermo line (step, kinetic energies, highest centre, coordination) to
        /// stderr every N steps.
        #[arg(long, default_value_t = 0)]
        thermo: u64,
        /// Tangential spring: displacement (LIGGGHTS' form) or incremental.
        #[arg(long, default_value = "displacement")]
        tangential: String,
    },
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        if n == 0 {
            return Err("--threads: expected at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("--threads: {e}"))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // `batch collect` ends as the command it runs again ends (which printed its own errors).
    if let Command::Batch {
        which: BatchCommand::Collect { dir },
    } = &cli.command
    {
        // The command run again handles Ctrl-C itself (cancelling its jobs): this process
        // only waits for it, so the first SIGINT must not end it.
        if let Err(e) = interrupt_flag() {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
        return match dibble::batch::slurm::collect(dir) {
            Ok(status) => ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8)),
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // `--no-wait`: the batch is queued and the command ends there, as asked.
        Err(_) if dibble::batch::slurm::left_in_queue().is_some() => {
            println!(
                "{}",
                dibble::batch::slurm::left_in_queue().unwrap_or_default()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(match e {
                RunError::Failed(_) => 1,
                RunError::Unstable(_) => EXIT_UNSTABLE,
                RunError::Interrupted { .. }
                | RunError::StoppedInSetup(_)
                | RunError::BatchInterrupted(_) => EXIT_INTERRUPTED,
            })
        }
    }
}

/// A flag set by the first SIGINT or SIGTERM; a second one ends the process at once.
fn interrupt_flag() -> Result<Arc<AtomicBool>, String> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        // The shutdown must be registered first: it acts only once the flag is already set.
        signal_hook::flag::register_conditional_shutdown(
            signal,
            EXIT_INTERRUPTED as i32,
            Arc::clone(&flag),
        )
        .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&flag)))
        .map_err(|e| format!("cannot handle signal {signal}: {e}"))?;
    }
    Ok(flag)
}

fn report(summary: &Summary, out: &Path) {
    println!(
        "{}: {} particles, {} steps of {:.3e} s in {:.1} s ({:.2} M particle-steps/s, {} threads)",
        summary.scenario,
        summary.particles,
        summary.steps,
        summary.dt,
        summary.wall_seconds,
        summary.particle_steps_per_second / 1e6,
        summary.threads
    );
    if let Some(s) = &summary.substeps {
        println!(
            "  adaptive step: {} of {} steps split, {:.3} sub-steps a step on average, at most {}{}",
            s.split_steps,
            s.steps,
            s.mean(),
            s.most,
            if s.capped_steps > 0 {
                format!(" ({} steps capped by time.max_substeps)", s.capped_steps)
            } else {
                String::new()
            }
        );
    }
    for (k, v) in &summary.observables {
        println!("  {k} = {v}");
    }
    println!("outputs in {}", out.display());
}

fn dispatch(cli: Cli) -> Result<(), RunError> {
    match cli.command {
        Command::Run {
            scenario,
            out,
            threads,
            checkpoint_every,
        } => {
            set_threads(threads)?;
            let s = match &scenario {
                Some(p) => Scenario::load(p)?,
                None => Scenario::builtin_default(),
            };
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(&s.spec.name));
            let options = RunOptions {
                progress: std::io::stderr().is_terminal(),
            };
            let control = RunControl {
                checkpoint_every,
                interrupt: Some(interrupt_flag()?),
                ..RunControl::default()
            };
            let summary = experiments::run_controlled(&s, &out, &options, &control)?;
            report(&summary, &out);
            Ok(())
        }
        Command::Resume {
            out_dir,
            scenario,
            threads,
            checkpoint_every,
        } => {
            set_threads(threads)?;
            let options = RunOptions {
                progress: std::io::stderr().is_terminal(),
            };
            let control = RunControl {
                checkpoint_every,
                interrupt: Some(interrupt_flag()?),
                ..RunControl::default()
            };
            let summary = experiments::resume(&out_dir, scenario.as_deref(), &options, &control)?;
            report(&summary, &out_dir);
            Ok(())
        }
        Command::Rsm(args) => {
            print!("{}", dibble::calibrate::cli::run_rsm(&args)?);
            Ok(())
        }
        Command::Doe(args) => {
            print!("{}", dibble::calibrate::cli::run_doe(&args)?);
            Ok(())
        }
        Command::Optimize(args) => {
            print!("{}", dibble::calibrate::cli::run_optimize(&args)?);
            Ok(())
        }
        Command::Calibrate { args, engine } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::calibrate::cli::run_calibrate(&args, progress, &control)?
            );
            Ok(())
        }
        Command::Results {
            plan,
            out,
            doc,
            engine,
        } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::results::write_results(&plan, &out, &doc, progress, &control)?
            );
            Ok(())
        }
        Command::Study { args, engine } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::studies::cli::run_study_command(&args, progress, &control)?
            );
            Ok(())
        }
        Command::Compare { args, engine } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::diagnosis::cli::run_compare(&args, progress, &control)?
            );
            Ok(())
        }
        Command::Diagnose { args, engine } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::diagnosis::cli::run_diagnose(&args, progress, &control)?
            );
            Ok(())
        }
        Command::Synth { args, engine } => {
            let (progress, control) = batch_control(engine)?;
            print!(
                "{}",
                dibble::diagnosis::cli::run_synth(&args, progress, &control)?
            );
            Ok(())
        }
        Command::Ledger(args) => {
            print!("{}", dibble::diagnosis::cli::run_ledger(&args)?);
            Ok(())
        }
        Command::Effects => {
            print!("{}", dibble::effects::describe_all());
            Ok(())
        }
        Command::Kinds => {
            println!("experiment kinds (kind = \"...\"):");
            for k in dibble::scenario::kinds::kinds() {
                println!("  {:<12} {} (tables: {:?})", k.name, k.summary, k.tables);
            }
            println!("probes ([[probe]] type = \"...\"):");
            for p in dibble::probes::probe_types() {
                println!("  {:<12} {}", p.name, p.summary);
            }
            use dibble::dem::contact::registry::{preset_names, sub_model_names, Role};
            println!("contact roles of an [[interaction]] (key = \"...\"):");
            for role in [
                Role::Normal,
                Role::Adhesion,
                Role::Damping,
                Role::Tangential,
                Role::Rolling,
            ] {
                println!("  {:<12} {}", role.key(), sub_model_names(role).join(", "));
            }
            println!(
                "  law          {} (presets of the roles)",
                preset_names().join(", ")
            );
            Ok(())
        }
        Command::Check { scenario } => {
            let s = Scenario::load(&scenario)?;
            if let Some(description) = s.settings.describe() {
                // Loading validated the scenario, the model and the kind's own tables; what
                // the kind builds at run time (a cached bed and pot) is built then.
                println!(
                    "{}: valid; kind \"{}\", {description}",
                    scenario.display(),
                    s.spec.kind,
                );
                if let Some(size) = s.settings.size(&s) {
                    println!(
                        "  size: about {} particles, at most {} steps (the bed and pot counted from the cache once built, else from their volumes)",
                        size.particles, size.steps
                    );
                }
                return Ok(());
            }
            let (world, ts) = s.build_world()?;
            println!(
                "{}: valid; {} particles, {} walls, dt {:.3e} s ({} % of Rayleigh), {:.1} steps per contact at {:.2} m/s",
                scenario.display(),
                world.particles.len(),
                world.walls.len(),
                ts.dt,
                dibble::io::numbers::significant(100.0 * ts.rayleigh_fraction, 3),
                ts.steps_per_contact,
                ts.impact_speed
            );
            for w in &ts.warnings {
                println!("  warning: {w}");
            }
            Ok(())
        }
        Command::Batch { which } => match which {
            BatchCommand::Status { dir } => {
                print!("{}", dibble::batch::slurm::status(&dir)?);
                Ok(())
            }
            BatchCommand::Collect { .. } => unreachable!("`batch collect` is run by main"),
            BatchCommand::Task {
                dir,
                manifest,
                index,
                threads,
            } => {
                let control = RunControl {
                    interrupt: Some(interrupt_flag()?),
                    ..RunControl::default()
                };
                println!(
                    "{}",
                    dibble::batch::slurm::run_task(&dir, &manifest, index, threads, &control)?
                );
                Ok(())
            }
        },
        Command::Bench { which } => match which {
            BenchCommand::Soak {
                layers,
                steps,
                samples,
                threads,
                json,
            } => {
                set_threads(threads)?;
                let soak = dibble::bench::soak::Soak {
                    layers,
                    steps,
                    samples,
                    ..Default::default()
                };
                let report = soak.run(|s| {
                    if !json {
                        println!("step {:>9}: RSS {:.1} MiB", s.step, s.rss_mib);
                    }
                })?;
                if json {
                    println!("{}", serde_json::to_string(&report).unwrap_or_default());
                } else {
                    let [a, b, c] = report.rss_at_10_50_100_pct_mib;
                    println!(
                        "soak: {} particles × {} steps = {:.2e} particle-steps in {:.1} s on {} threads; RSS at 10 % {a:.1} MiB, 50 % {b:.1} MiB, 100 % {c:.1} MiB; peak (VmHWM) {:.1} MiB",
                        report.particles, report.steps, report.particle_steps, report.wall_s, report.threads, report.peak_rss_mib
                    );
                }
                Ok(())
            }
            BenchCommand::Box {
                xyz,
                rolling,
                nfall,
                nbed,
                threads,
                json,
                thermo,
                tangential,
            } => {
                set_threads(threads)?;
                let rolling = match rolling.as_str() {
                    "epsd2" => true,
                    "off" => false,
                    other => {
                        return Err(
                            format!("--rolling: found \"{other}\", expected epsd2 or off").into(),
                        )
                    }
                };
                let displacement_spring = match tangential.as_str() {
                    "displacement" => true,
                    "incremental" => false,
                    other => {
                        return Err(format!(
                            "--tangential: found \"{other}\", expected displacement or incremental"
                        )
                        .into())
                    }
                };
                let bench = BoxBench {
                    xyz,
                    rolling,
                    fall_steps: nfall,
                    bed_steps: nbed,
                    displacement_spring,
                    thermo_every: thermo,
                    ..BoxBench::default()
                };
                bench.run(|r| {
                    if json {
                        println!("{}", serde_json::to_string(r).unwrap_or_default());
                    } else {
                        println!(
                            "{:>4}: {} particles × {} steps on {} threads: {:.2} s, {:.2} M particle-steps/s, bed height {:.4} m, coordination {:.3}",
                            r.phase, r.particles, r.steps, r.threads, r.wall_s, r.particle_steps_per_s / 1e6, r.bed_height_m, r.mean_coordination
                        );
                        let t = &r.timings;
                        println!(
                            "      {} list builds; seconds in integrate {:.2}, lists {:.2}, pairs {:.2}, walls {:.2}, gather {:.2}",
                            r.list_builds, t.integrate_s, t.lists_s, t.pairs_s, t.walls_s, t.gather_s
                        );
                    }
                })?;
                Ok(())
            }
        },
    }
}
