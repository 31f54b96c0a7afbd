//! The time step of a scenario: a fraction of the Rayleigh time of its smallest, stiffest
//! particle (or an explicit step), refused above [`MAX_RAYLEIGH_FRACTION`] unless allowed,
//! and the Hertz contact time at the fastest expected impact, checked against
//! [`MIN_STEPS_PER_CONTACT`].

use super::Scenario;
use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::timestep::{
    self, SlowStepReport, TimeStepReport, MAX_RAYLEIGH_FRACTION, MIN_STEPS_PER_CONTACT,
};
use crate::dem::{vec3, Vec3};

impl Scenario {
    /// Chooses and checks the time step for these particles.
    pub fn time_step(
        &self,
        table: &MaterialTable,
        particles: &Particles,
    ) -> Result<TimeStepReport, String> {
        let mut t_r = f64::INFINITY;
        let mut worst = None;
        // The shortest Rayleigh time of each material's particles.
        let mut per_material = vec![f64::INFINITY; table.materials().len()];
        for k in 0..particles.len() {
            let m = table.material(particles.material[k]);
            let tr = timestep::rayleigh_time(
                particles.radius[k],
                m.density,
                m.shear_modulus(),
                m.poisson_ratio,
            );
            let slot = &mut per_material[particles.material[k] as usize];
            *slot = slot.min(tr);
            if tr < t_r {
                t_r = tr;
                worst = Some(k);
            }
        }
        let Some(worst) = worst else {
            return Err(format!("{}: the scenario holds no particle", self.origin));
        };
        let t = &self.spec.time;
        let dt = match t.dt {
            Some(dt) => dt,
            None => t.rayleigh_fraction.unwrap_or(0.2) * t_r,
        };
        let fraction = dt / t_r;
        if fraction > MAX_RAYLEIGH_FRACTION && !t.allow_large_dt {
            return Err(self.err(
                if t.dt.is_some() { "time.dt" } else { "time.rayleigh_fraction" },
                format!(
                    "the step {dt:.3e} s is {} % of the Rayleigh time {t_r:.3e} s; expected at most {} % (set time.allow_large_dt = true to run anyway)",
                    crate::io::numbers::significant(100.0 * fraction, 3),
                    crate::io::numbers::significant(100.0 * MAX_RAYLEIGH_FRACTION, 3)
                ),
            ));
        }
        let speed = t.max_impact_speed.unwrap_or_else(|| {
            let g = self
                .spec
                .solver
                .gravity
                .map(vec3)
                .unwrap_or(Vec3::new(0.0, 0.0, -9.81))
                .length();
            let (lo, hi) = crate::dem::neighbours::bounding_box(&particles.position);
            let vmax = particles
                .velocity
                .iter()
                .map(|v| v.length())
                .fold(0.0, f64::max);
            vmax + (2.0 * g * (hi - lo).max_element()).sqrt()
        });
        let m = table.material(particles.material[worst]);
        let pe = crate::dem::material::PairElastic::of(m, m);
        let r = particles.radius[worst];
        let tc = timestep::hertz_contact_time(
            0.5 * particles.mass[worst],
            0.5 * r,
            pe.effective_youngs,
            speed.max(1e-6),
        );
        let steps = tc / dt;
        let mut warnings = Vec::new();
        let adaptive = t.adaptive();
        // With an adaptive step the impact gets the sub-steps it asks for, as many as allowed.
        let resolved = adaptive.map_or(steps, |a| {
            (steps * a.max_substeps as f64).min(steps.max(a.steps_per_contact))
        });
        if resolved < MIN_STEPS_PER_CONTACT {
            warnings.push(format!(
                "a contact at {speed:.2} m/s lasts {tc:.3e} s = {}, fewer than {MIN_STEPS_PER_CONTACT}: impacts are under-resolved",
                if resolved > steps {
                    format!("{steps:.1} steps, split into {resolved:.1} sub-steps")
                } else {
                    format!("{steps:.1} steps")
                }
            ));
        }
        // A material's own contacts are as quick as their stiffest branch: a hysteretic
        // curve unloads 1/e² times stiffer than Hertz, so a compacting bed stepped at a
        // multiple of the step would be stepped at too large a fraction of its time.
        let own_time: Vec<f64> = per_material
            .iter()
            .enumerate()
            .map(|(m, &tr)| {
                let m = m as u16;
                let stiffening = table
                    .interaction(m, m)
                    .map_or(1.0, |ix| ix.contact.stiffening().max(1.0));
                tr / stiffening.sqrt()
            })
            .collect();
        let slow = t
            .multiple_time_stepping
            .then(|| slow_forces(table, &own_time, t_r, dt, t.max_slow_ratio))
            .map(|s| SlowStepReport {
                fast_layers: t
                    .fast_layers
                    .unwrap_or(crate::dem::timestep::DEFAULT_FAST_LAYERS),
                ..s
            });
        if let Some(s) = slow.as_ref().filter(|s| s.ratio < 2) {
            warnings.push(format!(
                "time.multiple_time_stepping is on, but no material's own contacts are twice as slow as the step's Rayleigh time (a hysteretic curve's stiffer unloading counts){}: every force is evaluated every step",
                if s.materials.is_empty() { "" } else { " within time.max_slow_ratio" }
            ));
        }
        Ok(TimeStepReport {
            dt,
            rayleigh_time: t_r,
            rayleigh_fraction: fraction,
            impact_speed: speed,
            contact_time: tc,
            steps_per_contact: steps,
            warnings,
            slow,
            adaptive,
        })
    }
}

/// The slow materials and their step: every material whose own contacts' shortest time
/// (`per_material`: the Rayleigh time over the square root of their stiffening) is at least
/// twice `t_r` (the scenario's), stepped at the largest whole multiple of `dt` that keeps each
/// of them at the scenario's Rayleigh fraction or below, at most `max_ratio`.
fn slow_forces(
    table: &MaterialTable,
    per_material: &[f64],
    t_r: f64,
    dt: f64,
    max_ratio: Option<u32>,
) -> SlowStepReport {
    let cap = max_ratio.unwrap_or(u32::MAX).max(1);
    let ratio_of = |t: f64| ((t / t_r * (1.0 + 1e-12)).floor() as u32).min(cap);
    let slow: Vec<u16> = (0..per_material.len() as u16)
        .filter(|&m| {
            per_material[m as usize].is_finite() && ratio_of(per_material[m as usize]) >= 2
        })
        .collect();
    let fastest_slow = slow
        .iter()
        .map(|&m| per_material[m as usize])
        .fold(f64::INFINITY, f64::min);
    let ratio = if slow.is_empty() {
        1
    } else {
        ratio_of(fastest_slow)
    };
    SlowStepReport {
        materials: slow
            .iter()
            .map(|&m| table.material(m).name.clone())
            .collect(),
        material_indices: slow,
        ratio,
        dt: ratio as f64 * dt,
        rayleigh_time: fastest_slow,
        rayleigh_fraction: ratio as f64 * dt / fastest_slow,
        fast_layers: crate::dem::timestep::DEFAULT_FAST_LAYERS,
    }
}

#[cfg(test)]
mod tests {
    use super::slow_forces;
    use crate::dem::material::{Material, MaterialTable};

    fn table() -> MaterialTable {
        let mut t = MaterialTable::new();
        for name in ["soil", "pot", "steel"] {
            t.add_material(Material::from_shear(name, 1000.0, 1e6, 0.3))
                .unwrap();
        }
        t
    }

    #[test]
    fn slow_materials_have_twice_the_step_rayleigh_time_and_step_at_a_whole_multiple() {
        let t = table();
        let (t_pot, dt) = (1.634e-4, 1.634e-5);
        // The shipped transplant: soil 3.80e-4 s, pot 1.63e-4 s; no steel particles.
        let s = slow_forces(&t, &[3.80e-4, t_pot, f64::INFINITY], t_pot, dt, None);
        assert_eq!(s.materials, ["soil"]);
        assert_eq!(s.material_indices, [0]);
        assert_eq!(s.ratio, 2);
        assert!((s.dt - 2.0 * dt).abs() < 1e-18);
        assert!(s.rayleigh_fraction <= 0.1 && s.rayleigh_fraction > 0.08);
        assert!(s.forces().is_some());
        // Two slow materials: the step that keeps the faster of them at the fraction.
        let s = slow_forces(&t, &[3.80e-4, t_pot, 7.0e-4], t_pot, dt, None);
        assert_eq!(s.materials, ["soil", "steel"]);
        assert_eq!(s.ratio, 2);
        let s = slow_forces(&t, &[7.0e-4, t_pot, f64::INFINITY], t_pot, dt, Some(3));
        assert_eq!(s.ratio, 3, "capped by max_slow_ratio");
        // Nothing twice as slow: every force every step.
        let s = slow_forces(&t, &[3.0e-4, t_pot, f64::INFINITY], t_pot, dt, None);
        assert!(s.materials.is_empty());
        assert_eq!(s.ratio, 1);
        assert!(s.forces().is_none());
        let s = slow_forces(&t, &[3.80e-4, t_pot, f64::INFINITY], t_pot, dt, Some(1));
        assert!(s.forces().is_none(), "a cap of 1 switches it off");
    }
}
