//! Elastic–perfectly plastic normal curve (Thornton 1997), `normal = "plastic"` with
//! `yield_pressure` (Pa): contacts that yield, so that a pot's wet substrate or a soil surface
//! keeps part of the indentation instead of giving all the energy back. The preset
//! `law = "hertz_mindlin_plastic"` is this curve with the default damping and tangential
//! spring.
//!
//! The contact is Hertzian until the mean contact pressure reaches the yield pressure p_y, at
//! the yield overlap δ_y = R* (π p_y / 2E*)² and force F_y = 4/3 E* √R* δ_y^{3/2}. Beyond it the
//! pressure stays at p_y over the growing contact and the force grows linearly:
//!
//! ```text
//! loading (δ = δ_max > δ_y):   F = F_y + π p_y R* (δ − δ_y)
//! unloading and reloading:     F = 4/3 E* √R_p (δ − δ_p)^{3/2},   0 below δ_p
//! R_p = (4E* / 3F_max) · ((2F_max + F_y) / 2π p_y)^{3/2}
//! δ_p = δ_max − (3F_max / 4E*√R_p)^{2/3}
//! ```
//!
//! Unloading is elastic along a Hertz curve of the flattened radius R_p from the largest
//! force F_max = F(δ_max) down to the plastic overlap δ_p, where the surfaces part although
//! the spheres still overlap geometrically; reloading retraces it up to F_max and then yields
//! again. The largest overlap δ_max is the contact's history
//! ([`ContactHistory::max_overlap`]). The energy lost is the area between loading and
//! unloading; a pair that yields rebounds with a restitution that falls with impact speed
//! (≈ v^{-1/4} well above yield), and its peak force grows as v rather than Hertz's v^{6/5}.
//!
//! The curve answers [`NormalState::Parted`] below δ_p. The damper, the tangential spring and
//! the Coulomb cap of the other roles act at the current contact radius a (√(R*δ) while
//! elastic, √(R_p (δ − δ_p)) after yield). With `restitution = 1` the plasticity alone
//! dissipates; with `yield_pressure = inf` the curve is Hertz's bit for bit and keeps no
//! history. With JKR adhesion the curve is evaluated at the Hertz-equivalent overlap (see
//! [`crate::dem::contact::adhesion::jkr`]).
//!
//! ```
//! use dibble::dem::contact::normal::plastic::Plastic;
//! let (e_star, r, p_y) = (1.0e6, 1e-3, 2.0e5);
//! let law = Plastic::new(e_star, p_y);
//! let dy = law.yield_overlap(r);
//! // Below yield: Hertz.
//! let (f, _) = law.elastic_force(0.5 * dy, 0.5 * dy, r);
//! assert!((f - 4.0 / 3.0 * e_star * r.sqrt() * (0.5 * dy).powf(1.5)).abs() < 1e-12);
//! // Loaded to 4 δ_y, then half unloaded: less force than on the way in, none at δ_p.
//! let (f_max, _) = law.elastic_force(4.0 * dy, 4.0 * dy, r);
//! let (f_back, _) = law.elastic_force(3.0 * dy, 4.0 * dy, r);
//! assert!(f_back < law.elastic_force(3.0 * dy, 3.0 * dy, r).0 && f_back < f_max);
//! let dp = law.plastic_overlap(4.0 * dy, r);
//! assert!(dp > 0.0 && law.elastic_force(dp, 4.0 * dy, r).0 == 0.0);
//! ```

use super::hertz::Hertz;
use super::{with_largest_overlap, NormalCurve, NormalModel, NormalState};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{ContactHistory, LawContext, ParamReader};
use std::f64::consts::PI;

/// A normal curve that yields at a mean contact pressure p_y.
#[derive(Clone, Debug, PartialEq)]
pub struct Plastic {
    hertz: Hertz,
    effective_youngs: f64,
    yield_pressure: f64,
}

impl Plastic {
    /// The curve of effective Young's modulus E* (Pa) yielding at the mean contact pressure
    /// `yield_pressure` (Pa; infinite: never).
    pub fn new(effective_youngs: f64, yield_pressure: f64) -> Self {
        Self {
            hertz: Hertz::new(effective_youngs),
            effective_youngs,
            yield_pressure,
        }
    }

    /// The yield pressure p_y, Pa.
    pub fn yield_pressure(&self) -> f64 {
        self.yield_pressure
    }

    /// δ_y = R* (π p_y / 2E*)², the overlap at which a contact of effective radius `r` yields.
    pub fn yield_overlap(&self, r: f64) -> f64 {
        let k = PI * self.yield_pressure / (2.0 * self.effective_youngs);
        r * k * k
    }

    fn hertz_force(&self, overlap: f64, r: f64) -> f64 {
        4.0 / 3.0 * self.effective_youngs * (r * overlap).sqrt() * overlap
    }

    /// Force on the loading curve at overlap δ (Hertz up to δ_y, linear beyond).
    pub fn loading_force(&self, overlap: f64, r: f64) -> f64 {
        let dy = self.yield_overlap(r);
        if overlap <= dy {
            self.hertz_force(overlap, r)
        } else {
            self.hertz_force(dy, r) + PI * self.yield_pressure * r * (overlap - dy)
        }
    }

    /// The unloading curve's radius R_p and plastic overlap δ_p after loading to `max_overlap`
    /// (beyond yield).
    fn unloading_curve(&self, max_overlap: f64, r: f64) -> (f64, f64) {
        let e = self.effective_youngs;
        let f_max = self.loading_force(max_overlap, r);
        let f_y = self.hertz_force(self.yield_overlap(r), r);
        let rp = 4.0 * e / (3.0 * f_max)
            * ((2.0 * f_max + f_y) / (2.0 * PI * self.yield_pressure)).powf(1.5);
        let dp = max_overlap - (3.0 * f_max / (4.0 * e * rp.sqrt())).powf(2.0 / 3.0);
        (rp, dp)
    }

    /// δ_p: the overlap at which a contact loaded to `max_overlap` stops pushing (0 while it
    /// has not yielded).
    pub fn plastic_overlap(&self, max_overlap: f64, r: f64) -> f64 {
        if max_overlap <= self.yield_overlap(r) {
            0.0
        } else {
            self.unloading_curve(max_overlap, r).1.max(0.0)
        }
    }

    /// Elastic normal force (repulsive positive) and contact radius at overlap δ for a contact
    /// whose largest overlap so far is `max_overlap` (≥ δ).
    pub fn elastic_force(&self, overlap: f64, max_overlap: f64, r: f64) -> (f64, f64) {
        if max_overlap <= self.yield_overlap(r) {
            let sqrt_rd = (r * overlap).sqrt();
            return (
                2.0 / 3.0 * (2.0 * self.effective_youngs * sqrt_rd) * overlap,
                sqrt_rd,
            );
        }
        let (rp, dp) = self.unloading_curve(max_overlap, r);
        let h = overlap - dp;
        if h <= 0.0 {
            return (0.0, 0.0);
        }
        let a = (rp * h).sqrt();
        if overlap >= max_overlap {
            // On the loading curve itself; equal to the unloading curve there.
            (self.loading_force(overlap, r), a)
        } else {
            (4.0 / 3.0 * self.effective_youngs * a * h, a)
        }
    }
}

impl NormalCurve for Plastic {
    fn name(&self) -> &'static str {
        "plastic"
    }

    #[inline(always)]
    fn state(
        &self,
        overlap: f64,
        effective_radius: f64,
        history: &mut ContactHistory,
    ) -> NormalState {
        if !self.yield_pressure.is_finite() {
            return self.hertz.state(overlap, effective_radius, history);
        }
        with_largest_overlap(overlap, history, |d, d_max| {
            self.elastic_force(d, d_max, effective_radius)
        })
    }

    fn loading_force(&self, overlap: f64, effective_radius: f64) -> f64 {
        Plastic::loading_force(self, overlap, effective_radius)
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<NormalModel, String> {
    let yield_pressure = p.number_in("yield_pressure", 0.0, true, f64::INFINITY)?;
    Ok(Plastic::new(ctx.elastic.effective_youngs, yield_pressure).into())
}

inventory::submit! {
    SubModel {
        name: "plastic",
        summary: "elastic-perfectly plastic (Thornton): yields at a mean pressure yield_pressure (Pa), unloads along a flattened Hertz curve",
        build: Builder::Normal(build),
    }
}
