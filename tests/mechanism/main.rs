//! The mechanism layer against analytic results: URDF loading and its errors, driver
//! configurations and theirs, forward kinematics (the trochoid of a cup tip, upright cups,
//! mimic jaws, velocities against finite differences), rapier dynamics (a free pendulum's
//! period, a motor jaw's deflection under load), collision geometry, saved states that
//! continue bit for bit, and the coupling to the DEM (surface velocity, loads handed back).

#[path = "../common/mod.rs"]
mod common;
mod fixtures;

mod configuration;
mod coupling;
mod dynamics;
mod geometry;
mod kinematics;
mod state;
mod urdf_errors;
