//! The damping role: the normal damper added to the elastic normal force (and what may clamp
//! their sum), and the tangential damper the tangential spring adds to its force.
//!
//! Both dampers scale with q = √(a m*), a the contact radius the normal curve gave and m* the
//! effective mass: the normal stiffness of a Hertzian contact is S_n = 2E*a and the tangential
//! S_t = 8G*a, so √(S m*) is √(2E*) q and √(8G*) q.
//!
//! Built in: [`viscoelastic`] (default), [`velocity_dependent`] (a restitution that falls
//! with the impact speed).

pub mod velocity_dependent;
pub mod viscoelastic;

use std::sync::Arc;

/// −2 √(5/6) β: the normal damper's coefficient per √(S_n m*) for the damping ratio β of
/// a restitution.
pub fn damping_factor(beta: f64) -> f64 {
    -2.0 * (5.0f64 / 6.0).sqrt() * beta
}

/// The elastic force plus the normal damper `factor` √(2E*) q v_approach, clamped at zero
/// when `clamp_tensile`.
#[inline(always)]
pub fn damped_normal(
    elastic: f64,
    factor: f64,
    sqrt_2e: f64,
    q: f64,
    approach: f64,
    clamp_tensile: bool,
) -> f64 {
    let fnorm = elastic + factor * sqrt_2e * q * approach;
    if clamp_tensile && fnorm < 0.0 {
        0.0
    } else {
        fnorm
    }
}

/// Normal and tangential dampers.
pub trait Damping: Send + Sync + std::fmt::Debug {
    /// The name model files use (`damping = "..."`).
    fn name(&self) -> &'static str;
    /// The normal force (repulsive positive) from the elastic force `elastic`, q = √(a m*),
    /// the approach speed (relative normal velocity, positive approaching) and the speed
    /// at which the contact began (0 unless [`Damping::uses_impact_speed`]).
    fn normal_force(&self, elastic: f64, q: f64, approach: f64, impact_speed: f64) -> f64;
    /// The tangential damping force on i per unit relative tangential velocity, for
    /// q = √(a m*) and the contact's impact speed.
    fn tangential_factor(&self, q: f64, impact_speed: f64) -> f64;
    /// Whether the damping depends on the impact speed, so that the contact must record it.
    fn uses_impact_speed(&self) -> bool {
        false
    }
    /// The coefficient of restitution asked for, if the damping has one.
    fn restitution(&self) -> Option<f64>;
}

/// The damping of one interaction: the built-in one, or one registered elsewhere.
#[derive(Clone, Debug)]
pub enum DampingModel {
    /// The viscoelastic damper from a coefficient of restitution.
    Viscoelastic(viscoelastic::Viscoelastic),
    /// A damping registered elsewhere.
    Other(Arc<dyn Damping>),
}

impl DampingModel {
    /// A damping that is not built in.
    pub fn other(damping: impl Damping + 'static) -> Self {
        Self::Other(Arc::new(damping))
    }

    /// The damping as a trait object.
    pub fn get(&self) -> &dyn Damping {
        match self {
            Self::Viscoelastic(d) => d,
            Self::Other(d) => d.as_ref(),
        }
    }

    /// The name model files use.
    pub fn name(&self) -> &'static str {
        self.get().name()
    }

    /// See [`Damping::restitution`].
    pub fn restitution(&self) -> Option<f64> {
        self.get().restitution()
    }
}

impl From<viscoelastic::Viscoelastic> for DampingModel {
    fn from(d: viscoelastic::Viscoelastic) -> Self {
        Self::Viscoelastic(d)
    }
}
