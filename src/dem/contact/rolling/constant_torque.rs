//! Rolling friction "type A": a constant torque −μ_r |F_n| R_i ω̂_i opposing each particle's
//! own spin (the commercial code's default). Near ω = 0 it would flip the spin every step and
//! chatter, so the world limits the sum of these torques on a particle to what stops its spin
//! within one step (see [`RollingTorques::resisting_i`]).

use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{
    ContactForce, ContactGeometry, ContactHistory, LawContext, ParamReader, RollingLaw,
    RollingTorques,
};

/// Constant directional rolling torque.
#[derive(Clone, Debug)]
pub struct ConstantTorque {
    /// Coefficient of rolling friction μ_r (dimensionless, a lever arm in radii).
    pub coefficient: f64,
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
    ) -> RollingTorques {
        let base = self.coefficient * contact.normal_force.abs();
        RollingTorques {
            resisting_i: base * g.lever_i,
            // A wall (lever 0) does not spin.
            resisting_j: base * g.lever_j.max(0.0),
            ..RollingTorques::default()
        }
    }
}

fn build(_ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn RollingLaw>, String> {
    let coefficient = p.number_in("rolling_friction", 0.0, false, f64::INFINITY)?;
    Ok(Box::new(ConstantTorque { coefficient }))
}

inventory::submit! {
    SubModel {
        name: "constant_torque",
        summary: "type A: constant torque mu_r |Fn| R opposing each particle's spin",
        build: Builder::Rolling(build),
    }
}
