//! The adhesion role: whether a pair interacts at all, the overlap its normal curve sees, and
//! the attraction added to the normal force.
//!
//! Before the normal curve, [`Adhesion::engage`] decides whether the pair interacts this step
//! (`None`: it does not, and its history is forgotten) and hands over the overlap at which the
//! normal curve is evaluated. After the curve, the damping and the tangential spring,
//! [`Adhesion::attraction`] is subtracted from the normal force. The Coulomb cap therefore
//! bounds the tangential force by the repulsive part alone, and a clamp of the normal force
//! (`normal_force = "clamped"`) clamps that part, the attraction added after. Where the normal
//! curve has parted ([`super::normal::NormalState::Parted`]), the attraction acts alone: the
//! surfaces still hold by adhesion until the adhesion lets go, so that the attraction does the
//! same work on the way out as on the way in (an adhesion that let go with the repulsion
//! would give energy back that it never took).
//!
//! Built in: [`none`] (default) and [`jkr`] (`surface_energy`).

pub mod jkr;
pub mod none;

use super::normal::NormalModel;
use super::ContactHistory;
use std::sync::Arc;

/// What an engaged adhesion hands to the rest of the contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Engaged {
    /// The overlap at which the normal curve is evaluated, m.
    pub overlap: f64,
    /// The adhesion's own contact radius (JKR's a), m; 0 without adhesion.
    pub contact_radius: f64,
}

/// Attraction between surfaces.
pub trait Adhesion: Send + Sync + std::fmt::Debug {
    /// The name model files use (`adhesion = "..."`).
    fn name(&self) -> &'static str;
    /// Whether the pair at geometric `overlap` interacts, and the overlap its normal curve
    /// sees; may keep flags in `history` (JKR's [`ContactHistory::TOUCHED`]).
    fn engage(
        &self,
        overlap: f64,
        effective_radius: f64,
        history: &mut ContactHistory,
    ) -> Option<Engaged>;
    /// Whether [`Adhesion::attraction`] can be other than zero; without it nothing is added
    /// to the force.
    fn attracts(&self) -> bool;
    /// The attraction (N, ≥ 0) of an engaged contact, subtracted from the normal force.
    fn attraction(&self, engaged: &Engaged) -> f64;
    /// The pull-off force (N, ≥ 0) of a pair of effective radius `effective_radius`: the
    /// most tensile net normal force its curve reaches, from which the friction cap counts
    /// the normal load (see [`crate::dem::contact::tangential::mindlin`]); 0 without
    /// attraction.
    fn pull_off(&self, _effective_radius: f64) -> f64 {
        0.0
    }
    /// Largest gap (m) at which a pair of particles up to `max_radius` still interacts.
    fn max_gap(&self, max_radius: f64) -> f64;
    /// Upper bound of the kinetic energy (J) one contact between particles up to
    /// `max_radius` can gain from the adhesion, with `normal` as its normal curve.
    fn energy_bound(&self, normal: &NormalModel, max_radius: f64) -> f64;
}

/// The adhesion of one interaction: a built-in one, or one registered elsewhere.
#[derive(Clone, Debug)]
pub enum AdhesionModel {
    /// No adhesion.
    None(none::NoAdhesion),
    /// JKR.
    Jkr(jkr::Jkr),
    /// An adhesion registered elsewhere.
    Other(Arc<dyn Adhesion>),
}

impl AdhesionModel {
    /// An adhesion that is not built in.
    pub fn other(adhesion: impl Adhesion + 'static) -> Self {
        Self::Other(Arc::new(adhesion))
    }

    /// The adhesion as a trait object.
    pub fn get(&self) -> &dyn Adhesion {
        match self {
            Self::None(a) => a,
            Self::Jkr(a) => a,
            Self::Other(a) => a.as_ref(),
        }
    }

    /// The name model files use.
    pub fn name(&self) -> &'static str {
        self.get().name()
    }

    /// See [`Adhesion::max_gap`].
    pub fn max_gap(&self, max_radius: f64) -> f64 {
        self.get().max_gap(max_radius)
    }

    /// See [`Adhesion::energy_bound`].
    pub fn energy_bound(&self, normal: &NormalModel, max_radius: f64) -> f64 {
        self.get().energy_bound(normal, max_radius)
    }
}

impl From<none::NoAdhesion> for AdhesionModel {
    fn from(a: none::NoAdhesion) -> Self {
        Self::None(a)
    }
}

impl From<jkr::Jkr> for AdhesionModel {
    fn from(a: jkr::Jkr) -> Self {
        Self::Jkr(a)
    }
}
