//! The rolling role: rolling resistance as a [`RollingLaw`] of its own, which the world asks
//! after the contact law, with the contact's force (`rolling = "..."`, "none" by default).
//!
//! Built in: [`constant_torque`] (type A), [`epsd2`] (elastic–plastic spring) and [`epsd`]
//! (spring and dashpot). Twist about the normal has no role of its own: `epsd` resists it
//! along with rolling (`rolling_torsion`, on by default); the other laws leave it free.

pub mod constant_torque;
pub mod epsd;
pub mod epsd2;

#[cfg(doc)]
use super::RollingLaw;
