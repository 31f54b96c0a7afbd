//! The mechanism layer: a machine read from URDF, its joints driven by schedules, its links
//! stepped as rigid bodies by rapier. It knows nothing of soil, particles or the DEM; a
//! coupling reads link poses and collision shapes from here, makes walls of them, and hands
//! the loads the particles put on them back through [`Mechanism::apply_load`].
//!
//! ## Pieces
//! - [`urdf`] — reads and checks a URDF file ([`UrdfModel`]): links, mass properties,
//!   collision shapes, joints, limits, `<mimic>`; errors name the file and the element.
//! - [`geometry`] — URDF collision geometry as solid parry shapes (boxes, cylinders,
//!   spheres, capsules, closed STL meshes with `scale`).
//! - [`tree`] — forward kinematics: joint positions and velocities to link poses and
//!   velocities ([`LinkMotion`]), and joint positions measured back from link poses.
//! - [`config`] — the driver configuration ([`MechanismConfig`]), embedded in a scenario as
//!   `[mechanism]` with `[mechanism.joints.<name>]` and `[mechanism.cams.<name>]` tables.
//! - [`drive`] — what it means, resolved against the URDF: the modes kinematic, motor and
//!   free, schedules (constant speed, rotor rate from λ or plant spacing, cam profiles),
//!   mimic joints and limits.
//! - [`machine`] — [`Mechanism`], the handle: rapier bodies and joints, `step`, link and
//!   collider motions, loads, joint positions, tips, and save/restore of the state.
//! - [`error`] — [`MechanismError`].
//!
//! ## Conventions
//! SI units throughout; configuration keys carry theirs in the name (`speed_kmh`,
//! `initial_deg`). The world frame is the surrounding simulation's: z up, gravity −z by
//! default; the planter model travels along +x with its rotor axis along y. A link's pose is
//! its URDF frame; velocities are of the frame origin, with the angular velocity, in world
//! coordinates — what a wall driven to a prescribed pose takes. Torques of loads are about
//! the link frame origin.
//!
//! ## One coupled step
//! ```no_run
//! # use dibble::mechanism::{Mechanism, MechanismConfig};
//! # fn run(config: &MechanismConfig, dt: f64) -> Result<(), dibble::mechanism::MechanismError> {
//! let mut planter = Mechanism::new(config, std::path::Path::new("scenarios"))?;
//! // once: one wall per collider, made of `c.shape` (shared, not copied) at `c.local_pose`
//! for c in planter.colliders() { let _ = (&c.shape, c.local_pose, c.link); }
//! loop {
//!     planter.step(dt);
//!     for k in 0..planter.colliders().len() {
//!         let m = planter.collider_motion(k); // → wall k: prescribe_next(m.pose, m.linear_velocity, m.angular_velocity)
//!         let _ = m;
//!     }
//!     // … the particle step; then for each collider's wall, its force F and its torque
//!     // about the link origin: planter.apply_load(link, F, T)
//!     # break;
//! }
//! # Ok(()) }
//! ```
//! The loads of one DEM step act on the mechanism's next step: the usual one-step lag of a
//! staggered coupling, small when both share the DEM's step.

pub mod config;
pub mod drive;
pub mod error;
pub mod geometry;
pub mod machine;
pub mod tree;
pub mod urdf;

pub use config::{CamConfig, DriveMode, JointDriveConfig, MechanismConfig};
pub use error::MechanismError;
pub use machine::{BodyKind, LinkCollider, Load, Mechanism};
pub use tree::LinkMotion;
pub use urdf::UrdfModel;
