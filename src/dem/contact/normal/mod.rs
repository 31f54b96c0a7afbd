//! The normal-curve role: the elastic normal force against the overlap, and the contact
//! radius that the dampers and the tangential spring scale with.
//!
//! A curve sees the overlap the adhesion hands it (the geometric overlap without adhesion,
//! the Hertz-equivalent a²/R* with JKR) and may keep what it needs in the contact's history
//! ([`ContactHistory::max_overlap`] for the plastic curves). It answers with a
//! [`NormalState`]: apart (the contact ends and its history goes), parted (the surfaces have
//! let go at a permanent indentation although the spheres still overlap: no repulsion, the
//! indentation is kept), or pressed (an elastic force and a contact radius).
//!
//! Built in: [`hertz`] (default), [`plastic`] (Thornton, `yield_pressure`) and
//! [`hysteretic`] (Walton–Braun, `plastic_restitution`).

pub mod hertz;
pub mod hysteretic;
pub mod plastic;

use super::ContactHistory;
use std::sync::Arc;

/// What a normal curve says about one contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NormalState {
    /// Not in contact: no force, the history is forgotten.
    Apart,
    /// The surfaces have parted at a permanent indentation: no repulsion, no tangential
    /// spring; the indentation stays in the history.
    Parted,
    /// In contact.
    Pressed {
        /// Elastic normal force, repulsive positive, N.
        elastic: f64,
        /// Contact radius a, m: the dampers scale with √(2E*a m*), the Mindlin spring with
        /// 8G*a.
        contact_radius: f64,
    },
}

/// A normal force–overlap curve.
pub trait NormalCurve: Send + Sync + std::fmt::Debug {
    /// The name model files use (`normal = "..."`).
    fn name(&self) -> &'static str;
    /// The state at `overlap` (m) for effective radius `effective_radius`, updating what the
    /// curve keeps in `history`.
    fn state(
        &self,
        overlap: f64,
        effective_radius: f64,
        history: &mut ContactHistory,
    ) -> NormalState;
    /// The elastic force on first loading at `overlap` ≥ 0 (bounds of the adhesion energy).
    fn loading_force(&self, overlap: f64, effective_radius: f64) -> f64;
    /// How many times stiffer than the loading curve the curve can be at the same force (see
    /// [`crate::dem::contact::ContactLaw::stiffening`]); 1 for an elastic curve.
    fn unloading_stiffening(&self) -> f64 {
        1.0
    }
}

/// The normal curve of one interaction: a built-in curve, or one registered elsewhere.
#[derive(Clone, Debug)]
pub enum NormalModel {
    /// Hertz.
    Hertz(hertz::Hertz),
    /// Elastic–perfectly plastic (Thornton).
    Plastic(plastic::Plastic),
    /// Hysteretic (Walton–Braun).
    Hysteretic(hysteretic::Hysteretic),
    /// A curve registered elsewhere.
    Other(Arc<dyn NormalCurve>),
}

impl NormalModel {
    /// A curve that is not built in.
    pub fn other(curve: impl NormalCurve + 'static) -> Self {
        Self::Other(Arc::new(curve))
    }

    /// The curve as a trait object.
    pub fn get(&self) -> &dyn NormalCurve {
        match self {
            Self::Hertz(c) => c,
            Self::Plastic(c) => c,
            Self::Hysteretic(c) => c,
            Self::Other(c) => c.as_ref(),
        }
    }

    /// The name model files use.
    pub fn name(&self) -> &'static str {
        self.get().name()
    }

    /// See [`NormalCurve::loading_force`].
    pub fn loading_force(&self, overlap: f64, effective_radius: f64) -> f64 {
        self.get().loading_force(overlap, effective_radius)
    }
}

impl From<hertz::Hertz> for NormalModel {
    fn from(c: hertz::Hertz) -> Self {
        Self::Hertz(c)
    }
}

impl From<plastic::Plastic> for NormalModel {
    fn from(c: plastic::Plastic) -> Self {
        Self::Plastic(c)
    }
}

impl From<hysteretic::Hysteretic> for NormalModel {
    fn from(c: hysteretic::Hysteretic) -> Self {
        Self::Hysteretic(c)
    }
}

/// The state of a curve that depends on the largest overlap the contact has reached (the
/// plastic curves): `curve(δ, δ_max)` gives the elastic force and the contact radius, a radius
/// of 0 meaning that the surfaces have parted. δ_max is kept in the history, and forgotten
/// with it when the pair comes apart.
#[inline(always)]
pub fn with_largest_overlap(
    overlap: f64,
    history: &mut ContactHistory,
    curve: impl Fn(f64, f64) -> (f64, f64),
) -> NormalState {
    if overlap <= 0.0 {
        return NormalState::Apart;
    }
    let max_overlap = history.max_overlap.max(overlap);
    history.max_overlap = max_overlap;
    let (elastic, a) = curve(overlap, max_overlap);
    if a == 0.0 {
        return NormalState::Parted;
    }
    NormalState::Pressed {
        elastic,
        contact_radius: a,
    }
}
