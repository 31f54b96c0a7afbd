//! Calibration workbench: experimental designs, response-surface fitting with a
//! Design-Expert style ANOVA, Derringer–Suich desirability with an optimiser and a
//! feasible-set analysis, a direct Nelder–Mead optimiser on the DEM, and the
//! `dibble calibrate` flow from a calibration file ([`plan`]) to its report ([`flow`]),
//! plus the command-line entry points the binary calls. The runs themselves go through the
//! shared run machinery of [`crate::batch`] (overrides, the cached batch runner, data
//! readers).

#![warn(missing_docs)]

pub mod cli;
pub mod design;
pub mod desirability;
pub mod flow;
pub mod levels;
pub mod nelder_mead;
pub mod plan;
pub mod plots;
pub mod rsm;
