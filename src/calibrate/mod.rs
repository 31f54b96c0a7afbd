//! Calibration workbench: experimental designs, response-surface fitting with a
//! Design-Expert style ANOVA, Derringer–Suich desirability with an optimiser and a
//! feasible-set analysis, a checked CSV reader, and the simulation side that runs a
//! calibration end to end — parameter overrides on the resolved scenario, a parallel,
//! resumable batch runner with a result cache, a direct Nelder–Mead optimiser on the DEM,
//! the `dibble calibrate` flow and its report — plus the command-line entry points the
//! binary calls.

#![warn(missing_docs)]

pub mod batch;
pub mod cli;
pub mod data;
pub mod design;
pub mod desirability;
pub mod flow;
pub mod nelder_mead;
pub mod overrides;
pub mod plots;
pub mod rsm;
pub mod study;
