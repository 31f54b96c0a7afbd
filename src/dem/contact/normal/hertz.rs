//! The Hertz normal curve (Hertz 1882): F_n = 4/3 E* √R* δ^{3/2}, written as
//! F_n = 2/3 S_n δ with the normal stiffness S_n = 2E*a and the contact radius a = √(R*δ).
//! No history. The default normal curve (`normal = "hertz"`).
//!
//! ```
//! use dibble::dem::contact::normal::hertz::Hertz;
//! use dibble::dem::contact::normal::{NormalCurve, NormalState};
//! use dibble::dem::contact::ContactHistory;
//! let (e_star, r, overlap) = (1.0e6, 1e-3, 1e-5);
//! let state = Hertz::new(e_star).state(overlap, r, &mut ContactHistory::default());
//! let NormalState::Pressed { elastic, contact_radius } = state else { panic!() };
//! let expected = 4.0 / 3.0 * e_star * r.sqrt() * overlap.powf(1.5);
//! assert!((elastic / expected - 1.0).abs() < 1e-12);
//! assert!((contact_radius - (r * overlap).sqrt()).abs() < 1e-18);
//! ```

use super::{NormalCurve, NormalModel, NormalState};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{ContactHistory, LawContext, ParamReader};

/// The Hertz curve of effective Young's modulus E*.
#[derive(Clone, Debug, PartialEq)]
pub struct Hertz {
    effective_youngs: f64,
}

impl Hertz {
    /// The curve for effective Young's modulus E* (Pa).
    pub fn new(effective_youngs: f64) -> Self {
        Self { effective_youngs }
    }

    /// The effective Young's modulus E*.
    pub fn effective_youngs(&self) -> f64 {
        self.effective_youngs
    }

    /// The pressed state at `overlap` > 0: F = 2/3 (2E*√(R*δ)) δ and a = √(R*δ).
    #[inline(always)]
    pub fn pressed(&self, overlap: f64, effective_radius: f64) -> NormalState {
        let sqrt_rd = (effective_radius * overlap).sqrt();
        let sn = 2.0 * self.effective_youngs * sqrt_rd;
        NormalState::Pressed {
            elastic: 2.0 / 3.0 * sn * overlap,
            contact_radius: sqrt_rd,
        }
    }
}

impl NormalCurve for Hertz {
    fn name(&self) -> &'static str {
        "hertz"
    }

    #[inline(always)]
    fn state(&self, overlap: f64, effective_radius: f64, _: &mut ContactHistory) -> NormalState {
        if overlap <= 0.0 {
            return NormalState::Apart;
        }
        self.pressed(overlap, effective_radius)
    }

    fn loading_force(&self, overlap: f64, effective_radius: f64) -> f64 {
        4.0 / 3.0 * self.effective_youngs * (effective_radius * overlap).sqrt() * overlap
    }
}

fn build(ctx: &LawContext, _: &mut ParamReader) -> Result<NormalModel, String> {
    Ok(Hertz::new(ctx.elastic.effective_youngs).into())
}

inventory::submit! {
    SubModel {
        name: "hertz",
        summary: "Hertz: F = 4/3 E* sqrt(R*) delta^(3/2), contact radius sqrt(R* delta)",
        build: Builder::Normal(build),
    }
}
