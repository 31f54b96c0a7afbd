//! The solver's physics against analytic results: contact laws (Hertz–Mindlin, restitution,
//! JKR, elasto-plastic, hysteretic, rolling), bonds, the step (energy, determinism, walls,
//! history), the guards and sleeping particles.

#[path = "../common/mod.rs"]
mod common;

mod bonds;
mod contact_laws;
mod elasto_plastic;
mod guards;
mod hysteretic;
mod jkr;
mod sleeping;
mod solver;
