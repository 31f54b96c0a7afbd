//! The viscoelastic damper of the commercial code of the study (after Tsuji et al. 1992),
//! `damping = "viscoelastic"` (the default), from the coefficient of restitution
//! `restitution`:
//!
//! F_n^d = −2 √(5/6) β √(S_n m*) v_n,   F_t^d = −2 √(5/6) β √(S_t m*) v_t,
//!
//! with S_n = 2E*a, S_t = 8G*a and β from e ([`crate::dem::contact::restitution`]).
//!
//! One choice is an explicit parameter because it changes results:
//! `normal_force = "free" | "clamped"`, whether the damped normal force may turn tensile as
//! the pair separates. "free" (default) returns the requested restitution with the commercial
//! β; "clamped" needs a re-solved β ([`crate::dem::contact::restitution::beta_for`]), used
//! unless `restitution_mapping = "commercial"` asks for the commercial β as it is. With an
//! adhesion the clamp acts on the repulsive part, before the attraction is added.
//!
//! ```
//! use dibble::dem::contact::damping::viscoelastic::Viscoelastic;
//! use dibble::dem::contact::damping::Damping;
//! let free = Viscoelastic::new(1.0e6, 4.0e5, 0.5);
//! // Separating fast, the free damper pulls; the clamped one stops at zero.
//! assert!(free.normal_force(1e-3, 1e-4, -10.0, 0.0) < 0.0);
//! assert_eq!(free.clamped(true).normal_force(1e-3, 1e-4, -10.0, 0.0), 0.0);
//! ```

use super::{damped_normal, damping_factor, Damping, DampingModel};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{restitution, LawContext, ParamReader};

/// The viscoelastic normal and tangential dampers for one pair of materials.
#[derive(Clone, Debug, PartialEq)]
pub struct Viscoelastic {
    restitution: f64,
    /// −2 √(5/6) β, positive for e < 1.
    damping_factor: f64,
    /// √(2 E*) and √(8 G*): √(S_n m*) = √(2E*) q and √(S_t m*) = √(8G*) q.
    sqrt_2e: f64,
    sqrt_8g: f64,
    clamp_tensile: bool,
}

impl Viscoelastic {
    /// Dampers for restitution e between materials of effective moduli E* and G*, the normal
    /// force left free.
    pub fn new(effective_youngs: f64, effective_shear: f64, restitution: f64) -> Self {
        Self {
            restitution,
            damping_factor: damping_factor(restitution::beta_for(restitution, false, true)),
            sqrt_2e: (2.0 * effective_youngs).sqrt(),
            sqrt_8g: (8.0 * effective_shear).sqrt(),
            clamp_tensile: false,
        }
    }

    /// Clamps the normal force at zero; `honour_restitution` re-solves β so that e is kept.
    pub fn clamped(mut self, honour_restitution: bool) -> Self {
        self.clamp_tensile = true;
        self.damping_factor = damping_factor(restitution::beta_for(
            self.restitution,
            true,
            honour_restitution,
        ));
        self
    }
}

impl Damping for Viscoelastic {
    fn name(&self) -> &'static str {
        "viscoelastic"
    }

    #[inline(always)]
    fn normal_force(&self, elastic: f64, q: f64, approach: f64, _impact_speed: f64) -> f64 {
        damped_normal(
            elastic,
            self.damping_factor,
            self.sqrt_2e,
            q,
            approach,
            self.clamp_tensile,
        )
    }

    #[inline(always)]
    fn tangential_factor(&self, q: f64, _impact_speed: f64) -> f64 {
        -self.damping_factor * self.sqrt_8g * q
    }

    fn restitution(&self) -> Option<f64> {
        Some(self.restitution)
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<DampingModel, String> {
    let e = p.number_in("restitution", 0.0, true, 1.0)?;
    let normal = p.choice_or("normal_force", "free", &["free", "clamped"])?;
    let mapping = p.choice_or("restitution_mapping", "honour", &["honour", "commercial"])?;
    let mut damping =
        Viscoelastic::new(ctx.elastic.effective_youngs, ctx.elastic.effective_shear, e);
    if normal == "clamped" {
        damping = damping.clamped(mapping == "honour");
    }
    Ok(damping.into())
}

inventory::submit! {
    SubModel {
        name: "viscoelastic",
        summary: "viscous normal and tangential dampers scaled by sqrt(S m*), beta from restitution; normal_force free or clamped",
        build: Builder::Damping(build),
    }
}
