//! The discrete-element solver: particles, neighbour search, contact laws, walls and time
//! integration. It knows nothing of planters, pots or calibration; experiments compose it.
//!
//! Data path of one step (see [`world::World::step`]): half kick and drift → wall motion →
//! neighbour-list refresh (only when something moved more than half the skin) → pair forces
//! into a pair buffer (parallel) → wall contacts (parallel) → gather per particle in a fixed
//! order and second half kick (parallel). Because every sum is taken in an order that does not
//! depend on the thread count, a run is bitwise identical on any number of threads.

pub mod bonds;
pub mod contact;
pub mod material;
pub mod neighbours;
pub mod particles;
pub mod slow;
pub mod timestep;
pub mod walls;
pub mod world;

/// The vector type used throughout the solver (double precision, shared with parry).
pub type Vec3 = parry3d_f64::math::Vector;

/// Builds a [`Vec3`] from an array, the form used in input files.
pub fn vec3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}
