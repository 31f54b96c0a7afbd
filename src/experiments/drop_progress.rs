//! What the drop loop keeps besides the world, for checkpoints: the pressure film's record,
//! the bounce tracker (impact time and height, apex, whether the pot rose, since when it
//! rests), the force curve of the final plot, the per-step film force (for the reading over
//! frame phases), the frames written and the steps taken. The
//! balance needs nothing here: it weighs the intact bonds of the world at the end.
//!
//! The loop keeps these as its own variables; [`DropProgress`] borrows them all for as long
//! as a checkpoint is written or read.

use super::control::ExperimentState;
use crate::instruments::PressureFilm;
use crate::io::binary::{Decoder, Encoder, Persist};

/// The drop loop's variables, borrowed.
pub(super) struct DropProgress<'a> {
    pub film: &'a mut PressureFilm,
    pub impact_time: &'a mut Option<f64>,
    pub impact_z: &'a mut f64,
    pub apex_z: &'a mut f64,
    pub rising: &'a mut bool,
    pub rest_since: &'a mut Option<f64>,
    pub force_curve: &'a mut Vec<(f64, f64)>,
    pub force_history: &'a mut Vec<f64>,
    pub frames: &'a mut Vec<(f64, String)>,
    pub taken: &'a mut u64,
}

impl ExperimentState for DropProgress<'_> {
    fn save(&self, out: &mut Encoder) {
        self.film.save_state(out);
        (
            *self.impact_time,
            *self.impact_z,
            *self.apex_z,
            *self.rising,
        )
            .save(out);
        self.rest_since.save(out);
        self.force_curve.save(out);
        self.force_history.save(out);
        self.frames.save(out);
        self.taken.save(out);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        self.film.restore_state(input)?;
        (
            *self.impact_time,
            *self.impact_z,
            *self.apex_z,
            *self.rising,
        ) = Persist::load(input)?;
        *self.rest_since = Persist::load(input)?;
        *self.force_curve = Persist::load(input)?;
        *self.force_history = Persist::load(input)?;
        *self.frames = Persist::load(input)?;
        *self.taken = Persist::load(input)?;
        Ok(())
    }
}
