//! Adaptive sub-stepping: a step split into equal sub-steps while a quick contact is under
//! way, so that the run's step can be set for the quiet parts of a run (a pot in flight, a bed
//! at rest) and the impacts are still resolved.
//!
//! Every force evaluation notes, over the contacts it evaluated, the pace of the quickest one
//! ([`ContactPace`]): the Hertz impact time at its approach speed,
//! 2.868 (m*² / (R* E*² v_n))^⅕, and half a period of its present normal stiffness,
//! π √(m* / k) with k = 2 E* √(R* δ) times the law's unloading stiffening. The next step is
//! split into as many equal sub-steps as it takes for the shorter of the two to span
//! [`AdaptiveStep::steps_per_contact`] of them, at most [`AdaptiveStep::max_substeps`].
//! The step count, the experiments' cadences and the checkpoints stay on the run's step; only
//! the integration inside a step is finer. The choice is a maximum over the contacts, which
//! does not depend on how the work was split, so a run stays the same on any thread count,
//! and it is made from the state alone, so a resumed run splits as the uninterrupted one.

use super::World;
use crate::dem::contact::ContactGeometry;
use crate::dem::material::{MaterialTable, PairElastic};
use crate::dem::timestep::HERTZ_CONTACT_TIME_FACTOR;
use std::f64::consts::PI;

/// How finely an adaptive step resolves the contacts under way.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveStep {
    /// The quickest contact under way spans at least this many sub-steps (as long as
    /// `max_substeps` allows).
    pub steps_per_contact: f64,
    /// Most sub-steps in one step.
    pub max_substeps: u32,
}

impl AdaptiveStep {
    /// Sub-steps for a step of `dt` with the contacts at `pace` (1: the step as it is).
    pub fn substeps(&self, dt: f64, pace: &ContactPace) -> u32 {
        let quickest = pace.quickest_time();
        if !quickest.is_finite() {
            return 1;
        }
        let wanted = (self.steps_per_contact * dt / quickest).ceil();
        // NaN and below one both give one sub-step.
        if wanted.is_nan() || wanted <= 1.0 {
            1
        } else {
            (wanted.min(self.max_substeps as f64) as u32).max(1)
        }
    }

    /// Checks the settings: the field at fault (its key under `[time]`) and what was expected.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.steps_per_contact > 0.0 && self.steps_per_contact.is_finite()) {
            return Err((
                "steps_per_contact",
                format!(
                    "found {}, expected a number of sub-steps > 0",
                    self.steps_per_contact
                ),
            ));
        }
        if self.max_substeps < 1 {
            return Err(("max_substeps", "found 0, expected at least 1".into()));
        }
        Ok(())
    }
}

/// The pace of the quickest contacts of one force evaluation: maxima over the contacts, so
/// that combining them in any order gives the same result.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactPace {
    /// Largest R* E*² v_n / m*² over the approaching contacts (the Hertz impact time is
    /// 2.868 times its −⅕ power).
    pub impact: f64,
    /// Largest k / m* over the pressed contacts (half a period is π over its square root).
    pub stiffness: f64,
}

impl ContactPace {
    /// The larger of both paces, term by term.
    #[inline]
    pub fn max(self, other: Self) -> Self {
        Self {
            impact: self.impact.max(other.impact),
            stiffness: self.stiffness.max(other.stiffness),
        }
    }

    /// The pace of one contact of `geometry`, whose materials have `elastic` (E*, stiffening).
    #[inline]
    pub fn of_contact(geometry: &ContactGeometry, elastic: PaceElastic) -> Self {
        let m = geometry.effective_mass;
        let r = geometry.effective_radius;
        let e = elastic.effective_youngs;
        let approach = geometry.relative_velocity.dot(geometry.normal);
        let overlap = geometry.overlap.max(0.0);
        Self {
            impact: impact_pace(r, m, e, approach),
            stiffness: 2.0 * e * (r * overlap).sqrt() * elastic.stiffening / m,
        }
    }

    /// The pace of a pair not yet touching, `gap` apart and closing at `approach`: its impact
    /// if it touches within `lookahead` s, nothing otherwise.
    #[inline]
    pub fn of_approach(
        effective_radius: f64,
        effective_mass: f64,
        elastic: PaceElastic,
        approach: f64,
        gap: f64,
        lookahead: f64,
    ) -> Self {
        if approach <= 0.0 || gap > approach * lookahead {
            return Self::default();
        }
        Self {
            impact: impact_pace(
                effective_radius,
                effective_mass,
                elastic.effective_youngs,
                approach,
            ),
            stiffness: 0.0,
        }
    }

    /// The shorter of the quickest contact's Hertz impact time and its half period, s
    /// (infinite when no contact is under way).
    pub fn quickest_time(&self) -> f64 {
        let impact = if self.impact > 0.0 {
            HERTZ_CONTACT_TIME_FACTOR * self.impact.powf(-0.2)
        } else {
            f64::INFINITY
        };
        let period = if self.stiffness > 0.0 {
            PI / self.stiffness.sqrt()
        } else {
            f64::INFINITY
        };
        impact.min(period)
    }
}

/// R* E*² v / m*² of a contact closing at `approach` (0 when it is not closing).
#[inline]
fn impact_pace(
    effective_radius: f64,
    effective_mass: f64,
    effective_youngs: f64,
    approach: f64,
) -> f64 {
    if approach > 0.0 {
        effective_radius * effective_youngs * effective_youngs * approach
            / (effective_mass * effective_mass)
    } else {
        0.0
    }
}

/// What the pace of a contact needs of its pair of materials.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PaceElastic {
    /// E* of the pair, Pa.
    pub effective_youngs: f64,
    /// How many times stiffer than Hertz the law unloads (1 for an elastic law).
    pub stiffening: f64,
}

/// E* and the stiffening of every pair of materials, row-major, for the contacts' paces.
pub(crate) fn pace_table(materials: &MaterialTable) -> Vec<PaceElastic> {
    let ms = materials.materials();
    let n = ms.len();
    let mut table = vec![PaceElastic::default(); n * n];
    for a in 0..n {
        for b in 0..n {
            let stiffening = materials
                .interaction(a as u16, b as u16)
                .map_or(1.0, |ix| ix.contact.stiffening().max(1.0));
            table[a * n + b] = PaceElastic {
                effective_youngs: PairElastic::of(&ms[a], &ms[b]).effective_youngs,
                stiffening,
            };
        }
    }
    table
}

/// How the steps of a run were split.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SubstepStats {
    /// Steps the world took with the adaptive step on (a set-up's in the same world, such as
    /// a bed's relaxation, included).
    pub steps: u64,
    /// Sub-steps over those steps (equal to `steps` when none was split).
    pub substeps: u64,
    /// Steps split into more than one sub-step.
    pub split_steps: u64,
    /// The most sub-steps of one step.
    pub most: u32,
    /// Steps whose split `max_substeps` capped.
    pub capped_steps: u64,
}

impl SubstepStats {
    /// Sub-steps per step on average (1 when none was split or none taken).
    pub fn mean(&self) -> f64 {
        if self.steps == 0 {
            1.0
        } else {
            self.substeps as f64 / self.steps as f64
        }
    }
}

impl World {
    /// Sub-steps the next step takes (1 without an adaptive step).
    pub fn substeps_due(&self) -> u32 {
        match &self.config.adaptive {
            Some(a) => a.substeps(self.config.dt, &self.pace),
            None => 1,
        }
    }

    pub(super) fn note_substeps(&mut self, substeps: u32) {
        let Some(adaptive) = &self.config.adaptive else {
            return;
        };
        let s = &mut self.substep_stats;
        s.steps += 1;
        s.substeps += substeps as u64;
        if substeps > 1 {
            s.split_steps += 1;
        }
        s.most = s.most.max(substeps);
        if substeps == adaptive.max_substeps && adaptive.max_substeps > 1 {
            s.capped_steps += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::timestep::hertz_contact_time;
    use crate::dem::Vec3;

    fn geometry(overlap: f64, approach: f64) -> ContactGeometry {
        ContactGeometry {
            normal: Vec3::Z,
            overlap,
            effective_radius: 1e-3,
            effective_mass: 2e-5,
            lever_i: 1e-3,
            lever_j: 1e-3,
            relative_velocity: Vec3::Z * approach,
            omega_i: Vec3::ZERO,
            omega_j: Vec3::ZERO,
            mass_i: 4e-5,
            mass_j: 4e-5,
            inertia_i: 1.0,
            inertia_j: 1.0,
            dt: 1e-6,
        }
    }

    #[test]
    fn the_impact_pace_gives_the_hertz_contact_time() {
        let elastic = PaceElastic {
            effective_youngs: 5e6,
            stiffening: 1.0,
        };
        let pace = ContactPace::of_contact(&geometry(0.0, 2.6), elastic);
        let expected = hertz_contact_time(2e-5, 1e-3, 5e6, 2.6);
        assert!((pace.quickest_time() / expected - 1.0).abs() < 1e-12);
        // Separating, untouched: no pace at all.
        let apart = ContactPace::of_contact(&geometry(0.0, -1.0), elastic);
        assert_eq!(apart.quickest_time(), f64::INFINITY);
    }

    #[test]
    fn a_pressed_contact_is_as_quick_as_half_its_period_and_stiffening_quickens_it() {
        let elastic = PaceElastic {
            effective_youngs: 5e6,
            stiffening: 1.0,
        };
        let g = geometry(1e-4, 0.0);
        let k = 2.0 * 5e6 * (1e-3_f64 * 1e-4).sqrt();
        let half_period = PI * (2e-5 / k).sqrt();
        let pace = ContactPace::of_contact(&g, elastic);
        assert!((pace.quickest_time() / half_period - 1.0).abs() < 1e-12);
        let stiffer = ContactPace::of_contact(
            &g,
            PaceElastic {
                stiffening: 4.0,
                ..elastic
            },
        );
        assert!((stiffer.quickest_time() / (0.5 * half_period) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_step_is_split_until_the_quickest_contact_spans_enough_sub_steps() {
        let a = AdaptiveStep {
            steps_per_contact: 15.0,
            max_substeps: 8,
        };
        let elastic = PaceElastic {
            effective_youngs: 5e6,
            stiffening: 1.0,
        };
        let pace = ContactPace::of_contact(&geometry(0.0, 2.6), elastic);
        let tc = pace.quickest_time();
        assert_eq!(a.substeps(tc / 30.0, &pace), 1);
        assert_eq!(a.substeps(tc / 16.0, &pace), 1);
        assert_eq!(a.substeps(tc / 10.0, &pace), 2);
        assert_eq!(a.substeps(tc / 4.0, &pace), 4);
        assert_eq!(a.substeps(tc, &pace), 8, "capped");
        assert_eq!(a.substeps(tc, &ContactPace::default()), 1);
        // Maxima combine in any order.
        let other = ContactPace {
            impact: 1.0,
            stiffness: 1e12,
        };
        assert_eq!(pace.max(other), other.max(pace));
    }
}
