//! The calibration workbench and the batch machinery: designs, response surfaces and the
//! study's ANOVA, desirability, data readers, overrides, the batch runner, the calibration
//! flows and their command line, a small end-to-end calibration on the DEM, and
//! `dibble study` (grids of runs over scenario fields).

mod batch;
mod cli;
mod data;
mod design;
mod desirability;
mod diagnosis;
mod e2e;
mod overrides;
mod paper_anova;
mod rsm;
mod studies;
