//! Hysteretic normal curve, `normal = "hysteretic"` with `plastic_restitution`: a Hertz
//! loading curve with a stiffer unloading curve that leaves a permanent indentation, so that a contact loses a fixed fraction of the work done on it
//! however slowly it is loaded. It stands for a compressible body (a wet peat plug, a loose
//! soil) that compacts where it is pressed: in the nonlinear form of Walton and Braun's
//! hysteretic spring.
//!
//! A viscous damper dissipates in proportion to the rate of deformation, so it works on a
//! binary collision but hardly on the slow bulk deformation of a packed, bonded body, whose
//! contacts are compressed over many of their own periods. A hysteretic contact loses energy
//! per load cycle instead, at any rate.
//!
//! With δ_max the largest overlap the contact has reached (its history,
//! [`ContactHistory::max_overlap`]) and λ the plastic fraction:
//!
//! ```text
//! loading (δ = δ_max):             F = 4/3 E* √R* δ^{3/2}                 (Hertz)
//! unloading and reloading (δ < δ_max):
//!                                  F = F_max ((δ − δ_p) / (δ_max − δ_p))^{3/2},   0 below δ_p
//! δ_p = λ δ_max,   F_max = 4/3 E* √R* δ_max^{3/2}
//! ```
//!
//! The unloading curve is a Hertz curve of the larger radius R_u = R* / (1 − λ)³ shifted to
//! start at δ_p, so it meets the loading curve at δ_max. The work returned is (1 − λ) of the
//! work done, whatever δ_max is: a head-on collision with no viscous damping rebounds with
//! e = √(1 − λ) at every speed. The model file gives that restitution, `plastic_restitution`
//! e_p, and λ = 1 − e_p². Reloading below δ_max retraces the unloading curve without loss, so
//! a contact vibrating under a steady load is elastic; loading past δ_max yields again.
//!
//! Below δ_p the curve answers [`NormalState::Parted`]. The damper, the tangential spring and
//! the Coulomb cap of the other roles act at the contact radius of the current curve (√(R*δ)
//! while loading, √(R_u (δ − δ_p)) after), so that the damper follows the local normal
//! stiffness 2E*a. With `plastic_restitution = 1` the curve is Hertz's bit for bit and keeps
//! no history. The preset `law = "hertz_mindlin_hysteretic"` is this curve with the default
//! damping and tangential spring.
//!
//! The unloading stiffness is 1/(1 − λ) times the loading one: a small e_p makes stiff
//! contacts, and the time step must resolve them (the run's contact-time check uses Hertz).
//!
//! ```
//! use dibble::dem::contact::normal::hysteretic::Hysteretic;
//! let (e_star, r): (f64, f64) = (1.0e6, 1e-3);
//! let law = Hysteretic::new(e_star, 0.5);
//! let hertz = |d: f64| 4.0 / 3.0 * e_star * r.sqrt() * d.powf(1.5);
//! // Loading: Hertz.
//! assert!((law.elastic_force(2e-5, 2e-5, r).0 - hertz(2e-5)).abs() < 1e-15);
//! // Unloading from 2e-5 m: less force than on the way in, none at δ_p = 0.75 δ_max.
//! assert!(law.elastic_force(1.8e-5, 2e-5, r).0 < hertz(1.8e-5));
//! assert_eq!(law.elastic_force(1.5e-5, 2e-5, r).0, 0.0);
//! ```

use super::hertz::Hertz;
use super::{with_largest_overlap, NormalCurve, NormalModel, NormalState};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{ContactHistory, LawContext, ParamReader};

/// A Hertz loading curve that unloads along a stiffer one, keeping the plastic fraction λ of
/// the largest overlap.
#[derive(Clone, Debug, PartialEq)]
pub struct Hysteretic {
    hertz: Hertz,
    effective_youngs: f64,
    /// λ = 1 − e_p².
    plastic_fraction: f64,
    /// 1 / (1 − λ)³, the unloading curve's radius over R*.
    unloading_radius_ratio: f64,
}

impl Hysteretic {
    /// The curve of effective Young's modulus E* (Pa) unloading so that a load cycle returns
    /// the fraction `plastic_restitution`² of its work.
    ///
    /// # Panics
    /// If `plastic_restitution` is not in (0, 1].
    pub fn new(effective_youngs: f64, plastic_restitution: f64) -> Self {
        assert!(
            plastic_restitution > 0.0 && plastic_restitution <= 1.0,
            "plastic restitution must be in (0, 1], found {plastic_restitution}"
        );
        let plastic_fraction = 1.0 - plastic_restitution * plastic_restitution;
        Self {
            hertz: Hertz::new(effective_youngs),
            effective_youngs,
            plastic_fraction,
            unloading_radius_ratio: (1.0 - plastic_fraction).powi(-3),
        }
    }

    /// λ, the fraction of the largest overlap that stays as a permanent indentation.
    pub fn plastic_fraction(&self) -> f64 {
        self.plastic_fraction
    }

    /// Elastic normal force (repulsive positive) and contact radius at overlap δ for a contact
    /// of effective radius `r` whose largest overlap so far is `max_overlap` (≥ δ).
    pub fn elastic_force(&self, overlap: f64, max_overlap: f64, r: f64) -> (f64, f64) {
        if overlap >= max_overlap {
            let a = (r * overlap).sqrt();
            return (4.0 / 3.0 * self.effective_youngs * a * overlap, a);
        }
        let h = overlap - self.plastic_fraction * max_overlap;
        if h <= 0.0 {
            return (0.0, 0.0);
        }
        let a = (r * self.unloading_radius_ratio * h).sqrt();
        (4.0 / 3.0 * self.effective_youngs * a * h, a)
    }
}

impl NormalCurve for Hysteretic {
    fn name(&self) -> &'static str {
        "hysteretic"
    }

    #[inline(always)]
    fn state(
        &self,
        overlap: f64,
        effective_radius: f64,
        history: &mut ContactHistory,
    ) -> NormalState {
        if self.plastic_fraction == 0.0 {
            return self.hertz.state(overlap, effective_radius, history);
        }
        with_largest_overlap(overlap, history, |d, d_max| {
            self.elastic_force(d, d_max, effective_radius)
        })
    }

    fn loading_force(&self, overlap: f64, effective_radius: f64) -> f64 {
        self.hertz.loading_force(overlap, effective_radius)
    }

    /// 1/(1 − λ) = 1/e_p²: the unloading curve's stiffness over the loading one's at the
    /// largest force, where they meet.
    fn unloading_stiffening(&self) -> f64 {
        1.0 / (1.0 - self.plastic_fraction)
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<NormalModel, String> {
    let plastic_restitution = p.number_in("plastic_restitution", 0.0, true, 1.0)?;
    Ok(Hysteretic::new(ctx.elastic.effective_youngs, plastic_restitution).into())
}

inventory::submit! {
    SubModel {
        name: "hysteretic",
        summary: "Hertz loading, stiffer Hertz unloading that keeps a permanent indentation: each load cycle returns plastic_restitution^2 of its work at any rate (Walton-Braun, nonlinear)",
        build: Builder::Normal(build),
    }
}
