//! The one stepping loop every experiment runs on, in the manner of the fix points of
//! LAMMPS' time loop. An experiment is a set of hooks on a struct that owns its state
//! ([`Experiment`]); the loop owns everything runs have in common:
//!
//! 1. **set-up** ([`Experiment::set_up`]): the experiment builds its world and says how long
//!    to step, from which world time its clock counts and which series columns it writes;
//!    then [`RunControl::on_set_up`] hears that what it built is cached;
//! 2. the scenario's `[[probe]]` tables are attached ([`crate::probes`]); when resuming,
//!    the world, the loop, the experiment and the probes are restored from the checkpoint;
//! 3. each step: [`Experiment::before_step`], the world's step (an instability writes
//!    `unstable.vtu` and stops the run), [`Experiment::after_step`] (which may stop the run),
//!    the probes' look;
//! 4. on the series cadence (`output.series_interval`) a row of `series.csv`: the time, then
//!    what [`Experiment::sample`] adds; on the frame cadence (`output.frame_interval`) a
//!    ParaView frame in `frames/` listed in `particles.pvd`; the progress bar;
//! 5. a checkpoint when one is due (`--checkpoint-every`) or an interrupt asks for it;
//! 6. at the end [`Experiment::finish`] and the probes give the observables, and the loop
//!    assembles the [`Summary`].
//!
//! A checkpoint holds the world, the loop's own state (frames written, steps taken), the
//! experiment's ([`Experiment::save`]) and every probe's, so any experiment on this loop
//! resumes bit for bit.

use super::control::{ExperimentState, Supervisor};
use crate::dem::timestep::TimeStepReport;
use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::vtk::{write_vtu_frame, PvdWriter};
use crate::probes::{Moment, Probe};
use crate::run::{RunControl, RunError, RunFacts, RunOptions, Summary};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// What an experiment's set-up hands the loop.
pub struct Stepping {
    /// The world to step.
    pub world: World,
    /// The time step and its checks.
    pub time_step: TimeStepReport,
    /// Steps of the loop.
    pub steps: u64,
    /// World time from which the series, frames and probes count (the release of a drop).
    pub time_origin: f64,
    /// The experiment's series columns, after `time_s`.
    pub columns: Vec<String>,
    /// Also sample the series and frames before the first step and after the last (a bed
    /// that settles is looked at as it starts and as it ends).
    pub sample_ends: bool,
    /// Steps the set-up took that the summary counts with the loop's.
    pub steps_before: u64,
    /// Wall-clock seconds of the set-up not counted as stepping.
    pub setup_wall_seconds: f64,
}

/// Whether the loop goes on after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// The experiment has what it wants: end after this step's outputs.
    Stop,
}

/// What the loop tells [`Experiment::finish`].
#[derive(Clone, Copy, Debug)]
pub struct Finished {
    /// The first step this process took (1, or after a resume the one after the
    /// checkpoint's).
    pub first_step: u64,
    /// The last step taken.
    pub last_step: u64,
}

/// An experiment: hooks on the loop (see the module notes).
pub trait Experiment {
    /// Builds the world and what the experiment measures with. A long set-up asks
    /// `interrupted` now and then and, when it says so, returns
    /// [`RunError::StoppedInSetup`] before caching anything half-built.
    fn set_up(&mut self, interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError>;

    /// Acts on the world before step `at.step` (`at.time`: the time before it).
    fn before_step(&mut self, _world: &mut World, _at: Moment) -> Result<(), RunError> {
        Ok(())
    }

    /// Looks at the world after step `at.step`; [`Flow::Stop`] ends the run after this
    /// step's outputs.
    fn after_step(&mut self, world: &World, at: Moment) -> Result<Flow, RunError>;

    /// Appends this step's values of the experiment's series columns to `row`.
    fn sample(&mut self, world: &World, at: Moment, row: &mut Vec<f64>) -> Result<(), String>;

    /// The observables, and the experiment's own output files written into `out`.
    fn finish(
        &mut self,
        world: &World,
        out: &Path,
        run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError>;

    /// Writes the experiment's state (what it keeps besides the world) into a checkpoint.
    fn save(&self, out: &mut Encoder);

    /// Replaces the state with what [`Experiment::save`] wrote.
    fn restore(&mut self, input: &mut Decoder) -> Result<(), String>;
}

/// The loop's own state, kept in checkpoints.
#[derive(Default)]
struct LoopState {
    /// ParaView frames written: (time, file relative to the output directory).
    frames: Vec<(f64, String)>,
    /// The last step taken.
    taken: u64,
}

crate::persist_fields!(LoopState { frames, taken });

/// Everything a checkpoint holds besides the world, borrowed for the time it is written or
/// read.
struct Parts<'a> {
    state: &'a mut LoopState,
    experiment: &'a mut dyn Experiment,
    probes: &'a mut [Box<dyn Probe>],
}

impl ExperimentState for Parts<'_> {
    fn save(&self, out: &mut Encoder) {
        self.state.save(out);
        self.experiment.save(out);
        for p in self.probes.iter() {
            p.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        *self.state = Persist::load(input)?;
        self.experiment.restore(input)?;
        for p in self.probes.iter_mut() {
            p.restore(input)?;
        }
        Ok(())
    }
}

/// ParaView frames of a run: `frames/frame_NNNNNN.vtu`, listed in `particles.pvd`.
struct FrameWriter {
    dir: PathBuf,
    pvd_path: PathBuf,
    /// Opened at the first frame this process writes, from the frames listed so far (a
    /// resumed run's list comes from its checkpoint), so each later frame costs one append.
    pvd: Option<PvdWriter>,
}

impl FrameWriter {
    fn new(out: &Path, enabled: bool) -> Result<Self, String> {
        let dir = out.join("frames");
        if enabled {
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        Ok(Self {
            dir,
            pvd_path: out.join("particles.pvd"),
            pvd: None,
        })
    }

    fn write(
        &mut self,
        world: &World,
        time: f64,
        frames: &mut Vec<(f64, String)>,
    ) -> Result<(), String> {
        let name = format!("frame_{:06}.vtu", frames.len());
        write_vtu_frame(&self.dir.join(&name), &world.particles)?;
        let file = format!("frames/{name}");
        let pvd = match &mut self.pvd {
            Some(pvd) => pvd,
            // No sync per frame: the checkpoint is what a resumed run trusts, and it
            // rewrites the collection from its own list.
            None => self
                .pvd
                .insert(PvdWriter::open(&self.pvd_path, frames)?.with_sync(false)),
        };
        pvd.append(time, &file)?;
        frames.push((time, file));
        Ok(())
    }
}

/// A progress bar that draws only on a terminal.
pub fn progress_bar(enabled: bool, steps: u64) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(steps);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} steps, eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Runs `experiment`, set up from `scenario`, into `out` as `control` says.
pub fn run(
    experiment: &mut dyn Experiment,
    scenario: &Scenario,
    out: &Path,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    let interrupted = || control.interrupted();
    let Stepping {
        mut world,
        time_step,
        steps,
        time_origin,
        columns,
        sample_ends,
        steps_before,
        setup_wall_seconds,
    } = experiment.set_up(&interrupted)?;
    control.set_up_done();
    let output = &scenario.spec.output;
    let dt = time_step.dt;
    let series_every = ((output.series_interval / dt).round() as u64).max(1);
    let frame_every = if output.frame_interval > 0.0 {
        ((output.frame_interval / dt).round() as u64).max(1)
    } else {
        0
    };
    let mut probes = scenario
        .probes
        .iter()
        .map(|p| p.attach(&world))
        .collect::<Result<Vec<_>, _>>()?;
    let mut all_columns = vec!["time_s".to_string()];
    all_columns.extend(columns);
    let mut supervisor = Supervisor::new(scenario, out, control);
    let mut series = supervisor.open_series(&out.join("series.csv"), &all_columns)?;
    let mut frames = FrameWriter::new(out, frame_every > 0)?;
    let mut state = LoopState::default();
    let fresh_start = if sample_ends { 0 } else { 1 };
    let first = supervisor
        .restore(
            &mut world,
            &mut Parts {
                state: &mut state,
                experiment: &mut *experiment,
                probes: &mut probes,
            },
        )?
        .map_or(fresh_start, |done| done + 1);
    for p in &mut probes {
        p.start(out)?;
    }
    let bar = progress_bar(options.progress, steps);
    for step in first..=steps {
        let mut flow = Flow::Continue;
        if step > 0 {
            let before = Moment {
                step,
                time: world.time - time_origin,
            };
            experiment.before_step(&mut world, before)?;
            supervisor.step(&mut world)?;
            state.taken = step;
            let at = Moment {
                step,
                time: world.time - time_origin,
            };
            flow = experiment.after_step(&world, at)?;
            for p in &mut probes {
                p.observe(&world, at)?;
            }
        }
        let at = Moment {
            step,
            time: world.time - time_origin,
        };
        let last = sample_ends && step == steps;
        if step.is_multiple_of(series_every) || last {
            let mut row = vec![at.time];
            experiment.sample(&world, at, &mut row)?;
            series.row(&row)?;
        }
        if frame_every > 0 && (step.is_multiple_of(frame_every) || last) {
            frames.write(&world, at.time, &mut state.frames)?;
        }
        if step.is_multiple_of(200) {
            bar.set_position(step);
        }
        if flow == Flow::Stop {
            break;
        }
        if step < steps {
            supervisor.end_of_step(
                step,
                &world,
                &Parts {
                    state: &mut state,
                    experiment: &mut *experiment,
                    probes: &mut probes,
                },
                &series,
            )?;
        }
    }
    bar.finish_and_clear();
    let wall_seconds = supervisor.wall_seconds();
    let mut observables = experiment.finish(
        &world,
        out,
        Finished {
            first_step: first,
            last_step: state.taken,
        },
    )?;
    for p in &mut probes {
        p.finish(&world, out, &mut observables)?;
    }
    Ok(Summary::of_world(
        scenario.label(),
        &world,
        time_step,
        RunFacts {
            steps: steps_before + state.taken,
            simulated_time_s: world.time - time_origin,
            wall_seconds,
            setup_wall_seconds,
        },
        observables,
    ))
}
