//! Elastic–plastic spring–dashpot rolling resistance (Ai et al. 2011, LIGGGHTS `epsd`
//! damping): the epsd2 spring (k_r = k_t R*², capped at μ_r R* |F_n|) plus a rolling dashpot
//! C_r = 2 η_r √(I_r k_r) that acts while the spring is below its cap. I_r is the pair's
//! rotational inertia about the contact, 1/I_r = 1/(I_i + m_i r_i²) + 1/(I_j + m_j r_j²).
//!
//! The dashpot is what lets a resting bed lose its last rotational energy: epsd2's undamped
//! spring keeps particles rocking in place with a small, persistent spin. With
//! `rolling_torsion = true` (default) spring and dashpot act on the whole relative rotation,
//! twist about the normal included (LIGGGHTS' `torsionTorque`): otherwise a sphere resting on
//! a single contact keeps spinning about the normal for ever, since nothing resists that.

use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{
    rotate_onto_plane, ContactForce, ContactGeometry, ContactHistory, LawContext, ParamReader,
    RollingLaw, RollingTorques,
};

/// Elastic–plastic rolling spring with a viscous rolling dashpot.
#[derive(Clone, Debug)]
pub struct Epsd {
    /// Coefficient of rolling friction μ_r.
    pub coefficient: f64,
    /// Rolling damping ratio η_r (0: no dashpot, as epsd2).
    pub damping_ratio: f64,
    /// Resist twist about the normal as well as rolling.
    pub torsion: bool,
}

impl RollingLaw for Epsd {
    fn name(&self) -> &'static str {
        "epsd"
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
        let rolling = if self.torsion { w } else { w - n * w.dot(n) };
        let r = g.effective_radius;
        let kr = contact.tangential_stiffness * r * r;
        let stored = if self.torsion {
            history.rolling
        } else {
            rotate_onto_plane(history.rolling, n)
        };
        let mut spring = stored - rolling * (kr * g.dt);
        let cap = self.coefficient * r * contact.normal_force.abs();
        let s2 = spring.length_squared();
        let torque = if s2 > cap * cap {
            // Fully mobilised: the spring slides at its cap and the dashpot is off.
            spring *= cap / s2.sqrt();
            spring
        } else {
            let about_contact =
                |inertia: f64, mass: f64, lever: f64| inertia + mass * lever * lever;
            let inv_ir = 1.0 / about_contact(g.inertia_i, g.mass_i, g.lever_i)
                + if g.inertia_j.is_finite() {
                    1.0 / about_contact(g.inertia_j, g.mass_j, g.lever_j)
                } else {
                    0.0
                };
            let cr = 2.0 * self.damping_ratio * (kr / inv_ir).sqrt();
            spring - rolling * cr
        };
        history.rolling = spring;
        RollingTorques::applied(torque, -torque)
    }
}

fn build(_ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn RollingLaw>, String> {
    let coefficient = p.number_in("rolling_friction", 0.0, false, f64::INFINITY)?;
    let damping_ratio = p.number_in_or("rolling_damping", 0.3, 0.0, false, f64::INFINITY)?;
    let torsion = p.bool_or("rolling_torsion", true)?;
    Ok(Box::new(Epsd {
        coefficient,
        damping_ratio,
        torsion,
    }))
}

inventory::submit! {
    SubModel {
        name: "epsd",
        summary: "elastic-plastic rolling spring k_r = k_t R*^2 with a rolling dashpot 2 eta_r sqrt(I_r k_r)",
        build: Builder::Rolling(build),
    }
}
