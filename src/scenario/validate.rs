//! The checks of a scenario's common keys (time, solver, outputs, guards, the model, the
//! particle blocks and walls); a kind checks its own tables when it parses them.

use super::Scenario;
use crate::dem::material::MaterialTable;

impl Scenario {
    pub(super) fn validate(&self) -> Result<(), String> {
        let t = &self.spec.time;
        if !(t.duration > 0.0 && t.duration.is_finite()) {
            return Err(self.err(
                "time.duration",
                format!("found {}, expected a value > 0 (s)", t.duration),
            ));
        }
        match (t.dt, t.rayleigh_fraction) {
            (Some(_), Some(_)) => {
                return Err(self.err(
                    "time.dt",
                    "give either 'dt' or 'rayleigh_fraction', not both",
                ))
            }
            (Some(dt), None) if !(dt > 0.0 && dt.is_finite()) => {
                return Err(self.err("time.dt", format!("found {dt}, expected a value > 0 (s)")))
            }
            (None, Some(f)) if !(f > 0.0 && f.is_finite()) => {
                return Err(self.err(
                    "time.rayleigh_fraction",
                    format!("found {f}, expected a value > 0"),
                ))
            }
            _ => {}
        }
        if t.max_slow_ratio == Some(0) {
            return Err(self.err(
                "time.max_slow_ratio",
                "found 0, expected at least 1 step per slow evaluation",
            ));
        }
        if t.fast_layers.is_some() && !t.multiple_time_stepping {
            return Err(self.err(
                "time.fast_layers",
                "given without time.multiple_time_stepping = true, whose fast region it draws",
            ));
        }
        if t.max_slow_ratio.is_some() && !t.multiple_time_stepping {
            return Err(self.err(
                "time.max_slow_ratio",
                "given without time.multiple_time_stepping = true, which it limits",
            ));
        }
        if t.max_substeps.is_some() && t.steps_per_contact.is_none() {
            return Err(self.err(
                "time.max_substeps",
                "given without time.steps_per_contact, the adaptive step it limits",
            ));
        }
        if let Some(adaptive) = t.adaptive() {
            if let Err((field, expected)) = adaptive.validate() {
                return Err(self.err(&format!("time.{field}"), expected));
            }
            if t.multiple_time_stepping {
                return Err(self.err(
                    "time.steps_per_contact",
                    "given with time.multiple_time_stepping = true: sub-stepping and multiple time stepping cannot be combined, choose one",
                ));
            }
        }
        if let Some(skin) = self.spec.solver.skin {
            if !(skin > 0.0 && skin.is_finite()) {
                return Err(self.err("solver.skin", format!("found {skin}, expected > 0 (m)")));
            }
        }
        if let Some(v) = self.spec.solver.wake_speed {
            if v.is_nan() || v < 0.0 {
                return Err(self.err(
                    "solver.wake_speed",
                    format!("found {v}, expected ≥ 0 (m/s), or inf for never"),
                ));
            }
        }
        let o = &self.spec.output;
        if !(o.frame_interval >= 0.0 && o.frame_interval.is_finite()) {
            return Err(self.err(
                "output.frame_interval",
                format!("found {}, expected ≥ 0 (s)", o.frame_interval),
            ));
        }
        if !(o.series_interval > 0.0 && o.series_interval.is_finite()) {
            return Err(self.err(
                "output.series_interval",
                format!("found {}, expected > 0 (s)", o.series_interval),
            ));
        }
        self.spec.guards.validate(&self.origin)?;
        let table = self.model.build(&self.model_origin)?;
        self.model.bond_params(&table, &self.model_origin)?;
        let err = |key: &str, message: &str| self.err(key, message);
        for (k, b) in self.spec.particles.iter().enumerate() {
            b.validate(k, &table, &err)?;
        }
        for (k, w) in self.spec.walls.iter().enumerate() {
            w.validate(k, &table, &err)?;
        }
        Ok(())
    }
}

/// True when every coordinate of `hi` exceeds that of `lo` (false for NaN).
pub(super) fn increasing(lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|a| hi[a] > lo[a])
}

pub(super) fn unknown_material(name: &str, table: &MaterialTable) -> String {
    let known: Vec<&str> = table.materials().iter().map(|m| m.name.as_str()).collect();
    format!("unknown material \"{name}\", expected one of {known:?}")
}
