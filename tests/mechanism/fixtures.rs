//! Shared fixtures: the duckbill planter with a λ = 1 schedule, and small URDFs written inline.

use dibble::mechanism::{Mechanism, MechanismConfig, MechanismError, UrdfModel};
use std::path::Path;

/// The repository root (where `models/` is).
pub fn root_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The planter's radius of the hanger pivots, m.
pub const R: f64 = 0.286;
/// Forward speed of the planter fixtures, km/h.
pub const SPEED_KMH: f64 = 1.25;
/// Where the URDF root (the rotor axis) sits, m.
pub const AXIS_Z: f64 = 0.5;

/// The cam of the planter fixtures: (cup angle, opening) in degrees, the lowest point at 90°.
pub const CAM: &str = "[[0.0, 0.0], [82.0, 0.0], [90.0, 13.0], [140.0, 13.0], [155.0, 0.0]]";

/// The planter configuration as TOML (the body of a `[mechanism]` table): carriage at
/// 1.25 km/h, rotor at λ = 1, every front jaw on the cam with the mode `jaw_mode` and
/// `jaw_extra` lines, `extra` appended.
pub fn planter_toml(jaw_mode: &str, jaw_extra: &str, extra: &str) -> String {
    let mut text = format!(
        "urdf = \"models/duckbill-planter.urdf\"\n\
         root_xyz_m = [0.0, 0.0, {AXIS_Z}]\n\
         rotor_joint = \"rotor\"\n\
         tips = [\"cup0_tip\", \"cup1_tip\", \"cup2_tip\", \"cup3_tip\", \"cup4_tip\", \"cup5_tip\"]\n\
         [cams.duckbill]\nprofile = {CAM}\n\
         [joints.carriage]\nmode = \"kinematic\"\nspeed_kmh = {SPEED_KMH}\n\
         [joints.rotor]\nmode = \"kinematic\"\nlambda = 1.0\nradius_m = {R}\ntravel_joint = \"carriage\"\n"
    );
    for k in 0..6 {
        text += &format!(
            "[joints.cup{k}_jaw_front]\nmode = \"{jaw_mode}\"\ncam = \"duckbill\"\ncam_joint = \"rotor\"\nphase_deg = {}\n{jaw_extra}\n",
            60 * k
        );
    }
    text + extra
}

/// A configuration from TOML text.
pub fn config(text: &str) -> MechanismConfig {
    toml::from_str(text).unwrap_or_else(|e| panic!("configuration parses: {e}\n{text}"))
}

/// The planter built from TOML text.
pub fn planter(text: &str) -> Mechanism {
    Mechanism::new(&config(text), root_dir()).unwrap_or_else(|e| panic!("planter builds: {e}"))
}

/// The planter with kinematic jaws.
pub fn kinematic_planter() -> Mechanism {
    planter(&planter_toml("kinematic", "", ""))
}

/// Forward speed, m/s.
pub fn speed() -> f64 {
    SPEED_KMH / 3.6
}

/// Rotor rate at λ = 1, rad/s.
pub fn omega() -> f64 {
    speed() / R
}

/// A URDF model from text (source `test.urdf`, meshes looked up in `models/`).
pub fn model(text: &str) -> Result<UrdfModel, MechanismError> {
    UrdfModel::parse(text, "test.urdf", &root_dir().join("models"))
}

/// `<inertial>` of a box-like body: mass, centre of mass, principal moments.
pub fn inertial(mass: f64, com: [f64; 3], moments: [f64; 3]) -> String {
    format!(
        "<inertial><origin xyz=\"{} {} {}\"/><mass value=\"{mass}\"/><inertia ixx=\"{}\" ixy=\"0\" ixz=\"0\" iyy=\"{}\" iyz=\"0\" izz=\"{}\"/></inertial>",
        com[0], com[1], com[2], moments[0], moments[1], moments[2]
    )
}

/// A one-joint URDF: `world` → joint `pivot` of `joint_attrs` (type and children) → `arm`
/// with the `<inertial>` given.
pub fn one_joint_urdf(joint_type: &str, joint_body: &str, arm_inertial: &str) -> String {
    format!(
        "<robot name=\"one\"><link name=\"world\"/><link name=\"arm\">{arm_inertial}</link>\
         <joint name=\"pivot\" type=\"{joint_type}\"><parent link=\"world\"/><child link=\"arm\"/>{joint_body}</joint></robot>"
    )
}

/// The rotation angle of a quaternion, rad.
pub fn rotation_angle(q: parry3d_f64::math::Rotation) -> f64 {
    let v = (q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
    2.0 * v.atan2(q.w.abs())
}
