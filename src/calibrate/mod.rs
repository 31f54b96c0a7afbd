//! Calibration workbench, statistics half: experimental designs, response-surface
//! fitting with a Design-Expert style ANOVA, Derringer–Suich desirability with an
//! optimiser and a feasible-set analysis, a checked CSV reader, and the command-line
//! entry points the binary calls.

#![warn(missing_docs)]

pub mod batch;
pub mod cli;
pub mod data;
pub mod design;
pub mod desirability;
pub mod nelder_mead;
pub mod overrides;
pub mod rsm;
