//! The mechanism layer against analytic results: URDF loading and its errors, driver
//! configurations and theirs, forward kinematics (the trochoid of a cup tip, upright cups,
//! mimic jaws, velocities against finite differences), rapier dynamics (a free pendulum's
//! period, a motor jaw's deflection under load), collision geometry, and saved states that
//! continue bit for bit.

mod fixtures;

mod configuration;
mod dynamics;
mod geometry;
mod kinematics;
mod state;
mod urdf_errors;
