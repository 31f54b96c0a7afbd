//! # dibble
//!
//! Co-simulation of transplanting machines: a discrete-element (DEM) solver of soil and
//! plug-seedling pots coupled every step to a planter mechanism read from URDF and stepped by
//! rapier, with the experiments of a planter study built on them (drops on a pressure film,
//! bounces, the incline, the firmness tester, the transplanting pass), the calibration of its
//! contact parameters, studies over speeds and depths, and a results document that sets
//! every prediction beside the study's measurements.
//!
//! ## Map of modules, from the solver up
//! - [`dem`] — the solver. It knows nothing of pots, planters or calibration.
//!   [`dem::particles`] (struct-of-arrays spheres with stable ids), [`dem::material`]
//!   (materials and the per-pair interaction table), [`dem::neighbours`] (cell list with a
//!   Verlet skin, Morton reordering, contact history handed over by id), [`dem::contact`]
//!   (a contact law composed of one sub-model per role — normal curve, adhesion, damping,
//!   tangential, rolling — each registered by name in [`dem::contact::registry`]; the
//!   single-piece law names are presets), [`dem::bonds`] (parallel bonds keyed by stable
//!   ids, breaking in tension or shear, optionally damped, hysteretic in compression, or
//!   yielding in tension and shear and tearing after a plastic limit; their fastest spring's
//!   frequency, which the time step must follow),
//!   [`dem::walls`] (planes and parry shapes with poses and velocities; an outside driver may
//!   prescribe a wall's next pose and read back the load on it), [`dem::timestep`] (Rayleigh
//!   and Hertz times, the largest ω Δt of a bond spring), [`dem::slow`] (multiple time
//!   stepping: the pairs and bonds of a soft, coarse bed evaluated every few steps),
//!   [`dem::world`] (the step, split into sub-steps while a quick contact is under way when
//!   the step is adaptive, bond forming, sleeping particles, timings, checkpointable state,
//!   and [`dem::world::guards`]: the domain and energy-balance guards that stop a run
//!   going unstable with the step, particle and reason).
//! - [`mechanism`] — machines from URDF (the duckbill planter in models/): links, joints
//!   with `<mimic>`, forward kinematics, joints driven kinematically, by force-based motors
//!   or left free along schedules (travel speed, rotor rate from λ, cam profiles), stepped as
//!   rigid bodies by rapier; link poses, velocities and collider shapes out, loads in. It
//!   knows nothing of the DEM.
//! - [`coupling`] — the one module that knows both the mechanism and the DEM: every link
//!   collider a solid DEM wall (the same parry shape), its pose and velocities prescribed each
//!   step from the mechanism, the particles' loads summed per link and handed back; draft,
//!   vertical force and the moment about any joint axis; the check that no particle is
//!   inside a link.
//! - [`model`] — reads a model file (materials, interactions, bonds) into a material table
//!   and bond parameters, naming the contact sub-models through the registry.
//! - [`builders`] — the assemblies experiments start from: soil beds (poured, settled,
//!   trimmed, compacted to a bulk density or to refusal; formed elastic whatever the soil's
//!   law) and pots (filled into the cell's frustum), cached as snapshots keyed by a hash of
//!   their recipe;
//!   [`builders::pot_on_soil`] puts a bonded pot, or a whole seedling (its shoot as mass on
//!   the root ball), over a bonded bed.
//! - [`instruments`] — virtual measuring devices fed with simulated loads: the pressure film
//!   (and the ceiling a body's momentum puts on what it can read).
//! - [`probes`] — measuring pieces any experiment attaches (film feed, body tracker, rebound
//!   and rest detectors, balance, per-particle track), each registered by type for
//!   `[[probe]]` tables.
//! - [`scenario`] — the scenario file: the keys every kind shares, their checks, particle
//!   blocks, walls, the time step and guards; experiment kinds register themselves by name
//!   in [`scenario::kinds`] and parse their own tables.
//! - [`experiments`] — the kinds (settle, drop, bounce, incline, drop series, firmness,
//!   transplant, and the bench: several of them with one model as one run, what a joint
//!   calibration runs at each design point), each stepping kind a set of hooks on the one
//!   loop of [`experiments::run_loop`], which owns cadence,
//!   series, frames, progress, checkpoints and the summary; [`experiments::control`] steers a run from
//!   outside (checkpoints, interrupts, resume).
//! - [`run`] — the vocabulary of a run: its options, the interrupt it watches, its errors
//!   and its summary.
//! - [`checkpoint`] — the checkpoint file: the complete state of a run after one step, from
//!   which a resumed run ends bit for bit as an uninterrupted one.
//! - [`batch`] — the machinery of many runs: overrides by path on the resolved scenario
//!   ([`batch::overrides`]), the parallel, cached, resumable batch runner
//!   ([`batch::runner`]), results.csv, replicate seeds, the `[fixed]` and `[batch]` tables
//!   of a plan of runs, and the checked readers of tables of runs.
//! - [`calibrate`] — designs of experiments, response surfaces with ANOVA, desirability and
//!   the feasible set, Nelder–Mead on the DEM itself, and the `dibble calibrate` flow from a
//!   calibration file ([`calibrate::plan`]) to its report ([`calibrate::flow`]).
//! - [`studies`] — `dibble study`: a grid or list of runs over any scenario fields with
//!   replicates, through the batch runner, to results.csv, summary.csv (mean, SD, n per
//!   point) and plots (response against a factor with ± SD bars, heat maps of the mean).
//! - [`effects`] — physical effects a model switches on by name (air drag, a yielding soil
//!   surface, a soil bed that compacts under a tool and one whose bonds yield, a pot whose
//!   substrate yields, moisture, root reinforcement, hysteresis, bond damping, the film's frame rate
//!   and the soil layer over it, a biased pot mass),
//!   each one file that registers itself with its parameters, units, absent value and the
//!   observables it moves, written into a scenario as the model and scenario keys it stands for.
//! - [`diagnosis`] — `dibble compare`, `diagnose`, `synth` and `ledger`: measurements in one
//!   format, models under test, predictions through the batch runner, residuals and χ²,
//!   score statistics with identifiability, confirmation by re-calibration, the ledger, and
//!   the measured values no simulation can match (a film reading above its ceiling). It
//!   only asks for scenarios to be run and reads their observables.
//! - [`results`] — the results document: the shipped bench-test scenarios run through the
//!   batch runner and set beside the study's measurements.
//! - [`bench`](mod@bench) — the LIGGGHTS side-by-side box benchmark and the memory soak run.
//! - [`rng`] — the one seeded generator (SplitMix64) every reproducible choice draws from.
//! - [`io`] — outputs, all written atomically: summary JSON, CSV series, ParaView frames (VTU
//!   listed in a PVD), SVG plots, PNG pictures rendered in software ([`io::render`]); the
//!   binary codec of checkpoints; file locks.
//!
//! ## Path of the data in one run
//! scenario TOML → [`scenario::Scenario::load`] (its kind's settings parsed by the kind's
//! registered schema, the model file resolved and validated) → particles and walls
//! ([`scenario::Scenario::build_world`], or the cached [`builders`] snapshots for the
//! pot-on-soil kinds) → [`experiments::run`] hands the world to the kind's hooks on the run
//! loop, which steps the [`dem::world::World`] and feeds the [`probes`] → observables →
//! [`io`] writes summary.json, series.csv, frames/*.vtu with particles.pvd, plots and the
//! pressure map; on a cadence or an interrupt it writes checkpoint/step-*.ckpt, from which
//! [`experiments::resume`] goes on. A transplant adds the mechanism: each step
//! [`coupling::PlanterCoupling`] advances it and poses its walls before the DEM step, and
//! hands the links their loads after it. Commands over many runs (calibration, the drop series,
//! a bench, the results document) resolve one scenario per point with [`batch::overrides`] and run
//! them with [`batch::runner::run_batch`], which caches each run under the hash of its
//! resolved scenario. A study is that path without the surfaces: study TOML →
//! [`studies::plan::StudyPlan`] (a grid or points, times replicates) → the batch runner →
//! results.csv, summary.csv and plots.

pub mod batch;
pub mod bench;
pub mod builders;
pub mod calibrate;
pub mod checkpoint;
pub mod coupling;
pub mod dem;
pub mod diagnosis;
pub mod effects;
pub mod experiments;
pub mod instruments;
pub mod io;
pub mod mechanism;
pub mod model;
pub mod probes;
pub mod results;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod studies;
