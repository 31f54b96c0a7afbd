//! A restitution that falls with the impact speed, `damping = "velocity_dependent"`: the
//! viscoelastic damper of [`super::viscoelastic`] with its β chosen, contact by contact,
//! from the approach speed v of the contact's first pressed step:
//!
//! e(v) = e₀                         for v ≤ v₀,
//! e(v) = max(e₀ (v / v₀)^(−α), e_min)  above,
//!
//! with e₀ = `restitution`, v₀ = `reference_speed` (m/s), α = `restitution_exponent` and
//! e_min = `min_restitution`. Real materials restitute less the faster they are struck
//! (plastic flow, viscous loss in a wet aggregate): α = 1/4 is the slope of an
//! elastic–perfectly plastic sphere well above its yield speed, α = 1/5 of a viscoelastic one
//! (Kuwabara–Kono) at high speed. Below v₀ the restitution is e₀, so that slow contacts (a
//! pot settling, particles resting on each other) stay damped as before; with α = 0 the law
//! is the viscoelastic damper, bit for bit.
//!
//! `normal_force = "free" | "clamped"` and `restitution_mapping` are those of the
//! viscoelastic damper. The free force uses the commercial β of e(v), exact for it; the
//! clamped one reads β from a table of the re-solved mapping over [e_min, e₀], made once when
//! the model is built.
//!
//! ```
//! use dibble::dem::contact::damping::velocity_dependent::VelocityDependent;
//! let law = VelocityDependent::new(1.0e6, 4.0e5, 0.6, 0.5, 0.25, 0.05, false, true);
//! assert_eq!(law.restitution_at(0.3), 0.6);
//! assert!((law.restitution_at(8.0) - 0.3).abs() < 1e-12); // 0.6 · 16^(−1/4)
//! ```

use super::{damped_normal, damping_factor, Damping, DampingModel};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{restitution, LawContext, ParamReader};

/// Points of the table of β over e for a clamped normal force.
const TABLE_POINTS: usize = 49;

/// The speed-dependent normal and tangential dampers for one pair of materials.
#[derive(Clone, Debug, PartialEq)]
pub struct VelocityDependent {
    restitution: f64,
    reference_speed: f64,
    exponent: f64,
    min_restitution: f64,
    clamp_tensile: bool,
    /// −2 √(5/6) β at e₀ (every contact no faster than v₀).
    slow_factor: f64,
    /// −2 √(5/6) β on an even grid of e over [e_min, e₀] (clamped force only).
    factor_table: Vec<f64>,
    sqrt_2e: f64,
    sqrt_8g: f64,
}

impl VelocityDependent {
    /// Dampers for e₀ at speeds up to v₀ falling as (v/v₀)^(−α) down to e_min, between
    /// materials of effective moduli E* and G*; `clamp_tensile` and `honour_restitution` as
    /// for the viscoelastic damper.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        effective_youngs: f64,
        effective_shear: f64,
        restitution: f64,
        reference_speed: f64,
        exponent: f64,
        min_restitution: f64,
        clamp_tensile: bool,
        honour_restitution: bool,
    ) -> Self {
        let min_restitution = min_restitution.min(restitution);
        let factor =
            |e: f64| damping_factor(restitution::beta_for(e, clamp_tensile, honour_restitution));
        let factor_table = if clamp_tensile && min_restitution < restitution {
            (0..TABLE_POINTS)
                .map(|k| {
                    let e = min_restitution
                        + (restitution - min_restitution) * k as f64 / (TABLE_POINTS - 1) as f64;
                    factor(e)
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            restitution,
            reference_speed,
            exponent,
            min_restitution,
            clamp_tensile,
            slow_factor: factor(restitution),
            factor_table,
            sqrt_2e: (2.0 * effective_youngs).sqrt(),
            sqrt_8g: (8.0 * effective_shear).sqrt(),
        }
    }

    /// The restitution a contact that began at `impact_speed` is damped for.
    pub fn restitution_at(&self, impact_speed: f64) -> f64 {
        if impact_speed <= self.reference_speed || self.exponent == 0.0 {
            return self.restitution;
        }
        (self.restitution * (impact_speed / self.reference_speed).powf(-self.exponent))
            .max(self.min_restitution)
    }

    /// −2 √(5/6) β for a contact that began at `impact_speed`.
    #[inline]
    fn factor(&self, impact_speed: f64) -> f64 {
        if impact_speed <= self.reference_speed || self.exponent == 0.0 {
            return self.slow_factor;
        }
        let e = self.restitution_at(impact_speed);
        if !self.clamp_tensile || self.factor_table.is_empty() {
            return damping_factor(restitution::commercial_beta(e));
        }
        // Linear in e between the table's points.
        let span = self.restitution - self.min_restitution;
        let x = ((e - self.min_restitution) / span * (TABLE_POINTS - 1) as f64)
            .clamp(0.0, (TABLE_POINTS - 1) as f64);
        let k = (x as usize).min(TABLE_POINTS - 2);
        let w = x - k as f64;
        self.factor_table[k] * (1.0 - w) + self.factor_table[k + 1] * w
    }
}

impl Damping for VelocityDependent {
    fn name(&self) -> &'static str {
        "velocity_dependent"
    }

    #[inline]
    fn normal_force(&self, elastic: f64, q: f64, approach: f64, impact_speed: f64) -> f64 {
        damped_normal(
            elastic,
            self.factor(impact_speed),
            self.sqrt_2e,
            q,
            approach,
            self.clamp_tensile,
        )
    }

    #[inline]
    fn tangential_factor(&self, q: f64, impact_speed: f64) -> f64 {
        -self.factor(impact_speed) * self.sqrt_8g * q
    }

    fn restitution(&self) -> Option<f64> {
        Some(self.restitution)
    }

    fn uses_impact_speed(&self) -> bool {
        true
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<DampingModel, String> {
    let e = p.number_in("restitution", 0.0, true, 1.0)?;
    let reference_speed = p.number_in("reference_speed", 0.0, true, f64::INFINITY)?;
    let exponent = p.number_in("restitution_exponent", 0.0, false, 4.0)?;
    let min_restitution = p.number_in_or("min_restitution", 0.05, 0.0, true, 1.0)?;
    let normal = p.choice_or("normal_force", "free", &["free", "clamped"])?;
    let mapping = p.choice_or("restitution_mapping", "honour", &["honour", "commercial"])?;
    Ok(DampingModel::other(VelocityDependent::new(
        ctx.elastic.effective_youngs,
        ctx.elastic.effective_shear,
        e,
        reference_speed,
        exponent,
        min_restitution,
        normal == "clamped",
        mapping == "honour",
    )))
}

inventory::submit! {
    SubModel {
        name: "velocity_dependent",
        summary: "viscoelastic dampers whose restitution falls as (v/reference_speed)^-restitution_exponent above reference_speed, v the contact's impact speed",
        build: Builder::Damping(build),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::damping::viscoelastic::Viscoelastic;

    #[test]
    fn slow_contacts_and_no_exponent_are_the_viscoelastic_damper() {
        for clamp in [false, true] {
            let mut plain = Viscoelastic::new(1.0e6, 4.0e5, 0.4);
            if clamp {
                plain = plain.clamped(true);
            }
            let fast = VelocityDependent::new(1.0e6, 4.0e5, 0.4, 1.0, 0.3, 0.05, clamp, true);
            let flat = VelocityDependent::new(1.0e6, 4.0e5, 0.4, 1.0, 0.0, 0.05, clamp, true);
            for (elastic, q, approach) in [(1e-3, 1e-4, 0.5), (2e-2, 3e-5, -0.2)] {
                let want = plain.normal_force(elastic, q, approach, 0.0).to_bits();
                assert_eq!(fast.normal_force(elastic, q, approach, 0.7).to_bits(), want);
                assert_eq!(flat.normal_force(elastic, q, approach, 9.0).to_bits(), want);
                assert_eq!(
                    fast.tangential_factor(q, 0.7).to_bits(),
                    plain.tangential_factor(q, 0.0).to_bits()
                );
            }
        }
    }

    #[test]
    fn the_clamped_table_matches_the_solved_mapping() {
        let law = VelocityDependent::new(1.0e6, 4.0e5, 0.6, 0.5, 0.25, 0.05, true, true);
        for v in [0.8, 2.0, 5.0, 40.0] {
            let e = law.restitution_at(v);
            let exact = damping_factor(restitution::beta_for(e, true, true));
            assert!(
                (law.factor(v) / exact - 1.0).abs() < 2e-3,
                "v {v}: table {} vs solved {exact}",
                law.factor(v)
            );
        }
        assert_eq!(law.restitution_at(1e6), 0.05);
    }
}
