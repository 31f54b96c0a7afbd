//! Rolling friction "type A": a constant torque −μ_r |F_n| R_i ω̂_i opposing each particle's
//! own spin (the commercial code's default). Near ω = 0 it would flip the spin every step and
//! chatter, so the torque is limited to what stops the spin within one step.

use super::{
    ContactForce, ContactGeometry, ContactHistory, LawContext, ParamReader, RollingLaw,
    RollingLawFactory,
};
use crate::dem::Vec3;

/// Constant directional rolling torque.
#[derive(Clone, Debug)]
pub struct ConstantTorque {
    /// Coefficient of rolling friction μ_r (dimensionless, a lever arm in radii).
    pub coefficient: f64,
}

#[inline]
fn opposing(omega: Vec3, magnitude: f64, inertia: f64, dt: f64) -> Vec3 {
    let w = omega.length();
    if w == 0.0 || magnitude == 0.0 {
        return Vec3::ZERO;
    }
    // Never more than the torque that brings this spin to rest in one step.
    let limited = magnitude.min(inertia * w / dt);
    omega * (-limited / w)
}

impl RollingLaw for ConstantTorque {
    fn name(&self) -> &'static str {
        "constant_torque"
    }

    #[inline]
    fn torques(
        &self,
        g: &ContactGeometry,
        contact: &ContactForce,
        _history: &mut ContactHistory,
    ) -> (Vec3, Vec3) {
        let base = self.coefficient * contact.normal_force.abs();
        let ti = opposing(g.omega_i, base * g.lever_i, g.inertia_i, g.dt);
        let tj = if g.lever_j > 0.0 {
            opposing(g.omega_j, base * g.lever_j, g.inertia_j, g.dt)
        } else {
            Vec3::ZERO
        };
        (ti, tj)
    }
}

fn build(_ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn RollingLaw>, String> {
    let coefficient = p.number_in("rolling_friction", 0.0, false, f64::INFINITY)?;
    Ok(Box::new(ConstantTorque { coefficient }))
}

inventory::submit! {
    RollingLawFactory {
        name: "constant_torque",
        summary: "type A: constant torque mu_r |Fn| R opposing each particle's spin",
        build,
    }
}
