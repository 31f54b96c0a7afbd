//! Outputs of a run: summary JSON, CSV time series, ParaView frames, SVG plots and
//! PNG pictures rendered in software ([`render`]). Every file
//! a user may open while a run goes on is written to a temporary name and renamed, so a file
//! that exists is complete; the time series is appended row by row and flushed. Checkpoints
//! use a binary codec ([`binary`]); files shared by concurrent runs are locked ([`lock`]);
//! numbers meant for people are written short ([`numbers`]).

pub mod atomic;
pub mod binary;
pub mod coordinates;
pub mod lock;
pub mod numbers;
pub mod plot;
pub mod render;
pub mod series;
pub mod vtk;

pub use atomic::write_atomic;
