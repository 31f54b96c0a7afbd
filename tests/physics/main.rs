//! The solver's physics against analytic results: contact laws (Hertz–Mindlin, restitution,
//! JKR, elasto-plastic, hysteretic, rolling) and their composition by role, bonds, the step
//! (energy, determinism, walls, history), the adaptive step, the guards and sleeping particles.

#[path = "../common/mod.rs"]
mod common;

mod adaptive_step;
mod bonds;
mod contact_laws;
mod contact_roles;
mod driven_walls;
mod elasto_plastic;
mod guards;
mod hysteretic;
mod jkr;
mod multiple_time_stepping;
mod reference;
mod sleeping;
mod solver;
