//! The recording state of a [`PressureFilm`] for checkpoints: everything that changes as
//! steps are recorded. The configuration, the grid, the patch spreader, the phase and the
//! saturation force follow from the configuration, so a film built from the same scenario
//! and given this state records on exactly as the original would have.

use super::{Frame, LastStep, PressureFilm};
use crate::instruments::sensels::{PressureMap, SenselGrid, SparseSensels};
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::persist_fields;

persist_fields!(SenselGrid {
    sensels_per_side,
    pitch_m,
    x_min_m,
    y_min_m
});
persist_fields!(PressureMap {
    grid,
    time_s,
    pressure_pa
});
persist_fields!(Frame {
    index,
    time_s,
    total_force_n,
    contact_area_m2,
    peak_stress_pa,
});
persist_fields!(LastStep {
    time_s,
    applied_force_n,
    lost_force_n
});

impl Persist for SparseSensels {
    fn save(&self, out: &mut Encoder) {
        self.values.len().save(out);
        self.touched.save(out);
        self.touched
            .iter()
            .map(|&i| self.values[i])
            .collect::<Vec<f64>>()
            .save(out);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let count = usize::load(input)?;
        let touched = Vec::<usize>::load(input)?;
        let values = Vec::<f64>::load(input)?;
        if values.len() != touched.len() || touched.iter().any(|&i| i >= count) {
            return Err(format!(
                "corrupt sensel list before byte {}: {} entries, {} values, {count} sensels",
                input.position(),
                touched.len(),
                values.len()
            ));
        }
        let mut s = SparseSensels::new(count);
        for (&i, &v) in touched.iter().zip(&values) {
            s.touched_flag[i] = true;
            s.values[i] = v;
        }
        s.touched = touched;
        Ok(s)
    }
}

impl PressureFilm {
    /// Writes the recording state (see the module notes).
    pub fn save_state(&self, out: &mut Encoder) {
        let PressureFilm {
            config: _,
            grid: _,
            spreader: _,
            phase_s: _,
            saturation_force_n: _,
            previous_forces,
            current_forces,
            exposure,
            next_clock_frame,
            last_step,
            frames,
            frame_maps,
            peak_frame,
            peak_map,
            true_force_series,
            step_count,
            true_peak,
            applied_impulse_ns,
            lost_impulse_ns,
            peak_lost_force_n,
            loads_outside,
            loads_across_edge,
            frame_entries: _,
            // Read by the feed right after the step that set it.
            unsensed_force_n: _,
        } = self;
        previous_forces.save(out);
        current_forces.save(out);
        exposure.save(out);
        next_clock_frame.save(out);
        last_step.save(out);
        frames.save(out);
        frame_maps.save(out);
        peak_frame.save(out);
        peak_map.save(out);
        true_force_series.save(out);
        step_count.save(out);
        true_peak.save(out);
        applied_impulse_ns.save(out);
        lost_impulse_ns.save(out);
        peak_lost_force_n.save(out);
        loads_outside.save(out);
        loads_across_edge.save(out);
    }

    /// Replaces the recording state with one written by [`PressureFilm::save_state`] of a
    /// film with the same configuration.
    pub fn restore_state(&mut self, input: &mut Decoder) -> Result<(), String> {
        let count = self.grid.sensel_count();
        let sensels = |input: &mut Decoder| -> Result<SparseSensels, String> {
            let s = SparseSensels::load(input)?;
            if s.values.len() != count {
                return Err(format!(
                    "the checkpoint's film has {} sensels, this one {count}",
                    s.values.len()
                ));
            }
            Ok(s)
        };
        self.previous_forces = sensels(input)?;
        self.current_forces = sensels(input)?;
        self.exposure = sensels(input)?;
        self.next_clock_frame = Persist::load(input)?;
        self.last_step = Persist::load(input)?;
        self.frames = Persist::load(input)?;
        self.frame_maps = Persist::load(input)?;
        self.peak_frame = Persist::load(input)?;
        self.peak_map = Persist::load(input)?;
        self.true_force_series = Persist::load(input)?;
        self.step_count = Persist::load(input)?;
        self.true_peak = Persist::load(input)?;
        self.applied_impulse_ns = Persist::load(input)?;
        self.lost_impulse_ns = Persist::load(input)?;
        self.peak_lost_force_n = Persist::load(input)?;
        self.loads_outside = Persist::load(input)?;
        self.loads_across_edge = Persist::load(input)?;
        // Scratch of the frame being formed: cleared before each use.
        self.frame_entries.clear();
        Ok(())
    }
}
