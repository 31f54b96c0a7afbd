//! Elastic–plastic spring rolling resistance (LIGGGHTS `epsd2`): a rolling spring torque
//! M_r += −k_r ω_roll Δt with k_r = k_t R*², capped at μ_r R* |F_n|, equal and opposite on the
//! two particles. Unlike the constant torque it lets a pile come to rest without chattering.

use super::{
    rotate_onto_plane, ContactForce, ContactGeometry, ContactHistory, LawContext, ParamReader,
    RollingLaw, RollingLawFactory,
};
use crate::dem::Vec3;

/// Elastic–plastic rolling spring.
#[derive(Clone, Debug)]
pub struct Epsd2 {
    /// Coefficient of rolling friction μ_r.
    pub coefficient: f64,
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
    ) -> (Vec3, Vec3) {
        let n = g.normal;
        let w = g.omega_i - g.omega_j;
        let rolling = w - n * w.dot(n);
        let r = g.effective_radius;
        let kr = contact.tangential_stiffness * r * r;
        let mut m = rotate_onto_plane(history.rolling, n) - rolling * (kr * g.dt);
        let cap = self.coefficient * r * contact.normal_force.abs();
        let m2 = m.length_squared();
        if m2 > cap * cap {
            m *= cap / m2.sqrt();
        }
        history.rolling = m;
        (m, -m)
    }
}

fn build(_ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn RollingLaw>, String> {
    let coefficient = p.number_in("rolling_friction", 0.0, false, f64::INFINITY)?;
    Ok(Box::new(Epsd2 { coefficient }))
}

inventory::submit! {
    RollingLawFactory {
        name: "epsd2",
        summary: "elastic-plastic rolling spring k_r = k_t R*^2, capped at mu_r R* |Fn|",
        build,
    }
}
