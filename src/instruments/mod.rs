//! Virtual instruments: models of the measuring devices of the experiments, fed with what
//! the simulation computes and returning what the device would have recorded. They do not
//! depend on the solver, so a measurement model can be tested on loads given by hand.
//!
//! - [`film`] — a Tekscan 5250-like pressure film: sensel grid, saturation, frame sampling.
//! - [`sensels`] — its sensel grid, the spreading of contact patches and pressure maps.
//! - [`film_output`] — its pictures (pressure map, force–time plot) and frame table.

pub mod film;
pub mod film_output;
pub mod sensels;

pub use film::{
    FilmConfig, FilmRecord, FilmSummary, Frame, FramePhase, FrameSampling, PointLoad, PressureFilm,
};
pub use sensels::{PressureMap, SenselGrid};
