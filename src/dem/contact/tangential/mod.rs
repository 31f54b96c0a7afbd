//! The tangential role: the tangential spring of a contact, kept in the contact's history,
//! with its damper (from the damping role) and its friction cap.
//!
//! Built in: [`mindlin`] (default), the Mindlin no-slip spring with a Coulomb cap.

pub mod mindlin;

use super::{ContactGeometry, ContactHistory, Vec3};
use std::sync::Arc;

/// A tangential spring with its friction cap.
pub trait Tangential: Send + Sync + std::fmt::Debug {
    /// The name model files use (`tangential = "..."`).
    fn name(&self) -> &'static str;
    /// Tangential force on i and tangential stiffness, updating the spring in `history`:
    /// `contact_radius` is the normal curve's a, `damping_factor` the tangential damping force
    /// per unit relative tangential velocity, `normal_force` the repulsive normal force
    /// (elastic and damping, without an adhesion's attraction) and `adhesive_support` what
    /// an adhesion adds to the load that bounds friction (its pull-off less its attraction;
    /// 0 without adhesion).
    fn force(
        &self,
        g: &ContactGeometry,
        contact_radius: f64,
        damping_factor: f64,
        normal_force: f64,
        adhesive_support: f64,
        history: &mut ContactHistory,
    ) -> (Vec3, f64);
}

/// The tangential spring of one interaction: the built-in one, or one registered elsewhere.
#[derive(Clone, Debug)]
pub enum TangentialModel {
    /// Mindlin's spring with a Coulomb cap.
    Mindlin(mindlin::Mindlin),
    /// A tangential spring registered elsewhere.
    Other(Arc<dyn Tangential>),
}

impl TangentialModel {
    /// A tangential spring that is not built in.
    pub fn other(tangential: impl Tangential + 'static) -> Self {
        Self::Other(Arc::new(tangential))
    }

    /// The tangential spring as a trait object.
    pub fn get(&self) -> &dyn Tangential {
        match self {
            Self::Mindlin(t) => t,
            Self::Other(t) => t.as_ref(),
        }
    }

    /// The name model files use.
    pub fn name(&self) -> &'static str {
        self.get().name()
    }
}

impl From<mindlin::Mindlin> for TangentialModel {
    fn from(t: mindlin::Mindlin) -> Self {
        Self::Mindlin(t)
    }
}
