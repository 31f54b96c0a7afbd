//! # dibble
//!
//! Co-simulation of transplanting machines: a discrete-element (DEM) solver of soil and
//! plug-seedling pots, with experiments built on it.
//!
//! ## Map of modules
//! - [`dem`] — the solver. [`dem::particles`] (struct-of-arrays spheres with stable ids),
//!   [`dem::material`] (materials and the per-pair interaction table),
//!   [`dem::neighbours`] (cell list + Verlet skin, Morton reordering, contact history handed
//!   over by id), [`dem::contact`] (contact laws composed of one sub-model per role, each
//!   registered by name: normal curve Hertz, elasto-plastic (Thornton) or hysteretic
//!   (Walton–Braun); JKR adhesion; viscoelastic damping; Mindlin tangential spring;
//!   constant-torque, epsd2 and epsd rolling resistance; presets by the names of the single-piece laws),
//!   [`dem::bonds`] (parallel bonds keyed by stable ids, breaking in tension or shear, with
//!   optional dashpots and hysteresis in compression), [`dem::walls`] (planes and
//!   parry shapes with poses and velocities),
//!   [`dem::timestep`] (Rayleigh and Hertz times), [`dem::world`] (the step, its guards,
//!   sleeping particles, timings and checkpointable state), [`dem::guards`] (domain and
//!   energy-balance guards). It knows nothing of planters, pots or calibration.
//! - [`mechanism`] — machines from URDF (the duckbill planter in models/): links, joints
//!   with `<mimic>`, forward kinematics, joints driven kinematically, by force-based motors
//!   or left free along schedules (travel speed, rotor rate from λ, cam profiles), stepped as
//!   rigid bodies by rapier; link poses, velocities and collider shapes out, loads in. It
//!   knows nothing of the DEM.
//! - [`model`] — reads a model file (materials, interactions, bonds) into a material table
//!   and bond parameters, naming the laws through the registry.
//! - [`scenario`] — the scenario schema (TOML, with its `[guards]` table), its validation,
//!   and the particle and wall builders it describes.
//! - [`experiments`] — runs a scenario: settle (pour a bed and let it come to rest); drop (a
//!   bonded pot dropped on a bonded soil bed, read by the pressure film, the balance and the
//!   bounce tracker); bounce (the same, stopped at the rebound's apex); incline (the bed
//!   tilted until the pot slides); drop series (several heights beside measured forces).
//!   [`experiments::control`] steers a run from outside: checkpoints, interrupts, resume.
//! - [`checkpoint`] — the checkpoint file: the complete state of a run after one step, from
//!   which a resumed run ends bit for bit as an uninterrupted one.
//! - [`calibrate`] — designs of experiments (Box–Behnken, central composite, factorial, Latin
//!   hypercube), response surfaces with the ANOVA of standard DOE software, desirability
//!   optimisation and the feasible set of an underdetermined calibration; and the simulation
//!   side of a calibration: parameter overrides by path on the resolved scenario and model
//!   ([`calibrate::overrides`]), the parallel, resumable batch runner whose result files are
//!   keyed by the hash of the resolved scenario ([`calibrate::batch`]), Nelder–Mead on the DEM
//!   itself ([`calibrate::nelder_mead`]) and the `dibble calibrate` flow from a calibration
//!   file to report ([`calibrate::study`], [`calibrate::flow`]).
//! - [`instruments`] — virtual measuring devices fed with simulated loads: the pressure film.
//! - [`build`] — builders of soil beds and plug-seedling pots (pour, settle, trim; a bed can
//!   be compacted to a target bulk density), with snapshots cached by a hash of their recipe.
//! - [`bench`](mod@bench) — the LIGGGHTS side-by-side box benchmark, and the memory soak run.
//! - [`rng`] — the one seeded generator (SplitMix64) every reproducible choice draws from.
//! - [`io`] — outputs: summary JSON, CSV time series, ParaView frames (VTU + PVD), SVG plots,
//!   all written atomically; the binary codec of checkpoints; file locks for results shared
//!   by concurrent runs.
//!
//! ## Path of the data in one run
//! scenario TOML → [`scenario::Scenario::load`] (with the model file it names, resolved and
//! validated) → particles and walls ([`scenario::Scenario::build_world`], or the cached
//! [`build`] snapshots for the pot-on-soil kinds, bonded and relaxed by
//! `experiments::drop::assemble`) → [`experiments::run`] steps the [`dem::world::World`]
//! and feeds the [`instruments`] → observables → [`io`] writes summary.json, series.csv,
//! frames/*.vtu, plots and the pressure map; on a cadence or an interrupt it writes
//! checkpoint/step-*.ckpt, from which [`experiments::resume`] goes on. A calibration wraps
//! this path: calibration TOML → [`calibrate::study::Study`] (factors as overrides of the
//! resolved scenario) → one resolved scenario per design point →
//! [`calibrate::batch::run_batch`] → run files → response surfaces, desirability and a
//! verification run → report.

pub mod batch;
pub mod bench;
pub mod builders;
pub mod calibrate;
pub mod checkpoint;
pub mod coupling;
pub mod dem;
pub mod experiments;
pub mod instruments;
pub mod io;
pub mod mechanism;
pub mod model;
pub mod probes;
pub mod rng;
pub mod run;
pub mod scenario;
