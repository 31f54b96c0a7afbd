//! The driver configuration of a mechanism: the TOML table a scenario embeds as
//! `[mechanism]`, with `[mechanism.cams.<name>]` and `[mechanism.joints.<name>]` tables.
//! Every table refuses unknown keys; units are in the key names. What the keys mean, and how
//! they are checked against the URDF, is in [`super::drive`].
//!
//! ```toml
//! [mechanism]
//! urdf = "../models/duckbill-planter.urdf"   # relative to the file that embeds this table
//! root_xyz_m = [0.0, 0.0, 0.442]             # where the URDF root sits in the world
//! start_time_s = 5.0                         # scheduled motion starts here
//! rotor_joint = "rotor"
//! tips = ["cup0_tip", "cup1_tip", "cup2_tip", "cup3_tip", "cup4_tip", "cup5_tip"]
//!
//! [mechanism.cams.duckbill]                  # (cup angle, opening) in degrees
//! profile = [[0.0, 0.0], [82.0, 0.0], [90.0, 13.0], [140.0, 13.0], [155.0, 0.0]]
//!
//! [mechanism.joints.carriage]
//! mode = "kinematic"
//! speed_kmh = 1.25
//!
//! [mechanism.joints.rotor]
//! mode = "kinematic"
//! lambda = 1.0                               # λ = R ω / v
//! radius_m = 0.286
//! travel_joint = "carriage"
//!
//! [mechanism.joints.cup0_jaw_front]          # its rear twin mimics it
//! mode = "motor"
//! cam = "duckbill"
//! cam_joint = "rotor"
//! phase_deg = 0.0                            # the cup's mount angle on the rotor
//! stiffness_nm_per_rad = 40.0
//! damping_nms_per_rad = 0.2
//! ```

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The key under which scenarios embed the configuration; error paths start with it.
pub const CONFIG_KEY: &str = "mechanism";

/// The driver configuration of a mechanism (see the module docs for the TOML form).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MechanismConfig {
    /// The URDF file, relative to the directory given to [`super::Mechanism::new`].
    #[serde(default)]
    pub urdf: String,
    /// Position of the URDF root frame in the world, m.
    #[serde(default)]
    pub root_xyz_m: [f64; 3],
    /// Orientation of the URDF root frame (URDF roll, pitch, yaw), degrees.
    #[serde(default)]
    pub root_rpy_deg: [f64; 3],
    /// Gravity, m/s² (z up by default).
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: [f64; 3],
    /// Mechanism clock when built, s.
    #[serde(default)]
    pub initial_time_s: f64,
    /// When scheduled motion starts (each joint may start later or earlier), s.
    #[serde(default)]
    pub start_time_s: f64,
    /// Velocity iterations of rapier's constraint solver per step.
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    /// The joint whose position [`super::Mechanism::rotor_angle`] reports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_joint: Option<String>,
    /// Links whose frame origins are the tips [`super::Mechanism::tip_position`] reports.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tips: Vec<String>,
    /// Cam profiles by name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub cams: BTreeMap<String, CamConfig>,
    /// Drivers by joint name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub joints: BTreeMap<String, JointDriveConfig>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

fn default_solver_iterations() -> usize {
    4
}

impl Default for MechanismConfig {
    fn default() -> Self {
        Self {
            urdf: String::new(),
            root_xyz_m: [0.0; 3],
            root_rpy_deg: [0.0; 3],
            gravity_m_s2: default_gravity(),
            initial_time_s: 0.0,
            start_time_s: 0.0,
            solver_iterations: default_solver_iterations(),
            rotor_joint: None,
            tips: Vec::new(),
            cams: BTreeMap::new(),
            joints: BTreeMap::new(),
        }
    }
}

/// A cam profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CamConfig {
    /// `(angle_deg, opening_deg)` points, angles strictly increasing within one turn.
    pub profile: Vec<[f64; 2]>,
}

/// How a joint is driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    /// Follows its schedule exactly.
    Kinematic,
    /// Held to its schedule by a force-based spring–damper motor.
    Motor,
    /// Passive.
    Free,
}

/// The driver of one joint (see the module docs). Units are in the key names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDriveConfig {
    /// kinematic, motor or free.
    pub mode: DriveMode,
    /// Initial angle of an angular joint, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_deg: Option<f64>,
    /// Initial position of a prismatic joint, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_m: Option<f64>,
    /// When this joint's motion starts, s (default: the mechanism's `start_time_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_time_s: Option<f64>,
    /// Constant speed of a prismatic joint, km/h.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_kmh: Option<f64>,
    /// Constant speed of a prismatic joint, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_m_s: Option<f64>,
    /// Constant rate of an angular joint, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_rad_s: Option<f64>,
    /// Constant rate of an angular joint, revolutions per minute.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_rpm: Option<f64>,
    /// Kinematic ratio λ = R ω / v (needs `radius_m` and `travel_joint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// The radius R in λ, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// Plant spacing S for ω = 2π v / (Z S), m (needs `cups` and `travel_joint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_spacing_m: Option<f64>,
    /// Number of cups Z on the rotor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cups: Option<u32>,
    /// The prismatic joint of constant speed v that `lambda` or `plant_spacing_m` refer to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub travel_joint: Option<String>,
    /// Name of a cam profile in `[mechanism.cams]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cam: Option<String>,
    /// The angular joint whose scheduled angle the cam is read at.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cam_joint: Option<String>,
    /// Added to the cam joint's angle before reading the profile, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_deg: Option<f64>,
    /// Motor stiffness of an angular joint, N·m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Motor (or free-joint) damping of an angular joint, N·m·s/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_nms_per_rad: Option<f64>,
    /// Motor torque cap of an angular joint, N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_torque_nm: Option<f64>,
    /// Motor stiffness of a prismatic joint, N/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_n_per_m: Option<f64>,
    /// Motor (or free-joint) damping of a prismatic joint, N·s/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ns_per_m: Option<f64>,
    /// Motor force cap of a prismatic joint, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_force_n: Option<f64>,
}

impl JointDriveConfig {
    /// A driver of `mode` with nothing else set.
    pub fn new(mode: DriveMode) -> Self {
        Self {
            mode,
            initial_deg: None,
            initial_m: None,
            start_time_s: None,
            speed_kmh: None,
            speed_m_s: None,
            rate_rad_s: None,
            rate_rpm: None,
            lambda: None,
            radius_m: None,
            plant_spacing_m: None,
            cups: None,
            travel_joint: None,
            cam: None,
            cam_joint: None,
            phase_deg: None,
            stiffness_nm_per_rad: None,
            damping_nms_per_rad: None,
            max_torque_nm: None,
            stiffness_n_per_m: None,
            damping_ns_per_m: None,
            max_force_n: None,
        }
    }
}
