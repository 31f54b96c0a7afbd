//! Compare a model with measurements, see where it fails, learn which effect is missing, add
//! it and watch the error fall. This layer sees only "run this scenario, give me
//! observables" (through the shared batch runner); it knows no solver.
//!
//! - [`measurements`] — the one CSV format of measured data, checked row by row;
//! - [`model_file`] — the model under test: scenarios per experiment (one measured test may
//!   have several set-ups, each taking the rows of its observables), condition and
//!   observable maps, own parameters, effects on ([`crate::effects`]);
//! - [`engine`] — predictions of model variants at measured conditions, replicates and all;
//! - [`compare`] — residuals, normalised residuals, χ², failing points, plots, report;
//! - [`consistency`] — measured values no simulation can match (a film reading above what
//!   its impact can give);
//! - [`diagnose`] — sensitivities, score statistics, identifiability, the confirmation by
//!   re-calibration, the verdict;
//! - [`synth`] — synthetic measurements from a truth model, with noise;
//! - [`ledger`] — one row per comparison, to follow a model's error across revisions;
//! - [`cli`] — the commands `compare`, `diagnose`, `synth`, `ledger`.

pub mod cli;
pub mod compare;
pub mod consistency;
pub mod diagnose;
pub mod engine;
pub mod ledger;
pub mod measurements;
pub mod model_file;
pub mod plots;
pub mod synth;
