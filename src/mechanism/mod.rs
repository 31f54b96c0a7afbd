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
//! ## The duckbill planter model
//! `models/duckbill-planter.urdf` (written by `models/duckbill-planter.py`, which computes
//! the inertias from the solid geometry): a `world` root; the `frame` on the prismatic
//! `carriage` joint along +x; the `rotor` (5 kg, two discs) on a continuous joint about +y
//! through the frame origin; six cups (0.5 kg tubes, 56 mm inside) hanging at R = 0.286 m,
//! mount angle 60°·k, on `cupK_hanger` joints that mimic the rotor with multiplier −1, so
//! they stay upright; under each cup two 0.2 kg jaws 120 mm long, hinged across the travel
//! at the tube's bottom, `cupK_jaw_front` (positive opens) and `cupK_jaw_rear` (a mimic with
//! multiplier −1, mirrored); closed, they form a wedge pointing down to the tip frame
//! `cupK_tip`, 0.236 m below the pivot. Cup k's angle on the rotor is the rotor angle plus
//! 60°·k, 90° at the lowest point: every point of an upright cup follows x = v t + R cos θ,
//! z = z₀ − R sin θ, with z₀ the rotor axis height less the point's depth below the pivot.
//!
//! Its collision walls and jaws are solid boxes and closed meshes 4 mm thick: twice the
//! diameter of a 1 mm particle and at least the diameter of a 2 mm one, so a particle that a
//! DEM step moves by a fraction of its radius meets the wall's face before it could reach
//! the far one, and a solid shape pushes one that got inside back out through the nearer
//! face instead of letting it through.
//!
//! ## One coupled step
//! ```
//! use dibble::mechanism::{DriveMode, JointDriveConfig, Mechanism, MechanismConfig};
//! let mut config: MechanismConfig = toml::from_str(
//!     r#"
//!     urdf = "models/duckbill-planter.urdf"
//!     root_xyz_m = [0.0, 0.0, 0.442]
//!     [cams.duckbill]
//!     profile = [[0.0, 0.0], [82.0, 0.0], [90.0, 13.0], [140.0, 13.0], [155.0, 0.0]]
//!     [joints.carriage]
//!     mode = "kinematic"
//!     speed_kmh = 1.25
//!     [joints.rotor]
//!     mode = "kinematic"
//!     lambda = 1.0
//!     radius_m = 0.286
//!     travel_joint = "carriage"
//!     "#,
//! )
//! .unwrap();
//! // The front jaws on the cam at their cups' phases; the rear ones mimic them.
//! for k in 0..6 {
//!     let mut jaw = JointDriveConfig::new(DriveMode::Kinematic);
//!     jaw.cam = Some("duckbill".into());
//!     jaw.cam_joint = Some("rotor".into());
//!     jaw.phase_deg = Some(60.0 * k as f64);
//!     config.joints.insert(format!("cup{k}_jaw_front"), jaw);
//! }
//! let mut planter = Mechanism::new(&config, env!("CARGO_MANIFEST_DIR").as_ref()).unwrap();
//! // Once: one wall per collider, of `c.shape` (an `Arc<dyn Shape>`, shared, not copied).
//! assert_eq!(planter.colliders().len(), 63);
//! let dt = 1e-5;
//! for _ in 0..10 {
//!     planter.step(dt);
//!     for k in 0..planter.colliders().len() {
//!         let wall = planter.collider_motion(k);
//!         // wall k: prescribe_next(wall.pose, wall.linear_velocity, wall.angular_velocity)
//!     }
//!     // … the particle step; then, per collider, its wall's force and its torque about
//!     // the link origin go back: planter.apply_load(link, force, torque)
//! }
//! ```
//! The loads of one particle step act on the mechanism's next step: the usual one-step lag
//! of a staggered coupling, small when both take the particle solver's step.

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
