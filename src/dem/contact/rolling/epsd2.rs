//! Elastic–plastic spring rolling resistance (LIGGGHTS `epsd2`): a rolling spring torque
//! M_r += −k_r ω_roll Δt with k_r = k_t R*², capped at μ_r R* |F_n|, equal and opposite on the
//! two particles. Unlike the constant torque it lets a pile come to rest without chattering.
//!
//! `rolling_history = "rotated"` (default) turns the stored torque onto the current tangent
//! plane each step, keeping its magnitude, as the tangential spring does; `"accumulated"`
//! adds increments without turning them, as LIGGGHTS does (used by the side-by-side
//! benchmark).

use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{
    rotate_onto_plane, ContactForce, ContactGeometry, ContactHistory, LawContext, ParamReader,
    RollingLaw, RollingTorques,
};

/// Elastic–plastic rolling spring.
#[derive(Clone, Debug)]
pub struct Epsd2 {
    /// Coefficient of rolling friction μ_r.
    pub coefficient: f64,
    /// Turn the stored torque onto the tangent plane each step.
    pub rotate_history: bool,
}

impl Epsd2 {
    /// The law with coefficient μ_r and the rotated history.
    pub fn new(coefficient: f64) -> Self {
        Self {
            coefficient,
            rotate_history: true,
        }
    }
}

impl RollingLaw for Epsd2 {
    fn name(&self) -> &'static str {
        "epsd2"
    }

    #[inline]
    fn torques(
        &self,
        g: &ContactGeometry,
        contact: &ContactForce,
        history: &mut ContactHistory,
    ) -> RollingTorques {
        let n = g.normal;
        let w = g.omega_i - g.omega_j;
        let rolling = w - n * w.dot(n);
        let r = g.effective_radius;
        let kr = contact.tangential_stiffness * r * r;
        let stored = if self.rotate_history {
            rotate_onto_plane(history.rolling, n)
        } else {
            history.rolling
        };
        let mut m = stored - rolling * (kr * g.dt);
        let cap = self.coefficient * r * contact.normal_force.abs();
        let m2 = m.length_squared();
        if m2 > cap * cap {
            m *= cap / m2.sqrt();
        }
        history.rolling = m;
        RollingTorques::applied(m, -m)
    }
}

fn build(_ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn RollingLaw>, String> {
    let coefficient = p.number_in("rolling_friction", 0.0, false, f64::INFINITY)?;
    let history = p.choice_or("rolling_history", "rotated", &["rotated", "accumulated"])?;
    Ok(Box::new(Epsd2 {
        coefficient,
        rotate_history: history == "rotated",
    }))
}

inventory::submit! {
    SubModel {
        name: "epsd2",
        summary: "elastic-plastic rolling spring k_r = k_t R*^2, capped at mu_r R* |Fn|",
        build: Builder::Rolling(build),
    }
}
