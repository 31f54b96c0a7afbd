//! How each joint moves: the driver configuration (a TOML-friendly table a scenario embeds
//! as `[mechanism]`) and the schedules it resolves to.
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
//!
//! ## Modes
//! - `kinematic`: the joint follows its schedule exactly; the links it carries are moved
//!   by pose (rapier kinematic bodies). External loads on them are only recorded.
//! - `motor`: the child link is a dynamic body held to the schedule by a force-based joint
//!   motor, `τ = k (q_target − q) + c (q̇_target − q̇)` with k and c in N·m/rad and N·m·s/rad
//!   (N/m and N·s/m for prismatic joints), capped at `max_torque_nm` (`max_force_n`), else
//!   at the URDF `<limit effort>`, else uncapped. An external load deflects it by load/k.
//! - `free`: a passive joint (a cup swinging on its pivot), optionally with viscous damping.
//!
//! A kinematic joint must not sit on a link that moves dynamically (its parent's pose is not
//! known before the step), so below a motor or free joint every joint is a motor or free.
//!
//! ## Schedules (kinematic and motor joints)
//! At most one of: a constant speed (`speed_kmh` or `speed_m_s` for prismatic joints,
//! `rate_rad_s` or `rate_rpm` for angular ones); a rotor rate tied to a travel joint of
//! constant speed v (`travel_joint` with `lambda` and `radius_m`: ω = λ v / R; or with
//! `plant_spacing_m` and `cups`: ω = 2π v / (Z S), the ground-wheel gearing of planter.md);
//! or a cam (`cam`, `cam_joint`, `phase_deg`): the position in degrees is the cam profile read
//! at the cam joint's scheduled angle plus the phase, wrapped into one turn. Without any the
//! joint holds its initial position (`initial_deg` or `initial_m`, default 0). Motion starts
//! at `start_time_s` (the joint's own, else the mechanism's); before it the joint holds its
//! initial position. Positive rates turn an angular joint positively about its URDF axis:
//! for the planter's rotor about +y, the way a wheel rolling forward along +x turns.
//!
//! Cam profiles are `(angle_deg, opening_deg)` points with strictly increasing angles spanning
//! at most one turn, interpolated linearly and periodically (the last point joins the first
//! one turn later).
//!
//! ## Mimic joints
//! A URDF `<mimic>` joint needs no table: it follows its leader (q = multiplier·q_leader +
//! offset) in the leader's mode, a motor with the leader's gains. A table for it may give
//! `mode = "motor"` with its own gains (the target still mimics the leader), or `mode =
//! "free"` (the mimic is dropped and the joint is passive). A mimic of a free joint has no
//! target and must be made free itself.
//!
//! ## Joint limits
//! Targets are clamped to the URDF limits (a carriage stops at the end of its travel, with
//! zero velocity there); dynamic joints get the limits as rapier joint limits. A cam profile
//! that leaves the limits is refused when the mechanism is built: no cam should ask a joint
//! for what it cannot do.

use super::error::MechanismError;
use super::urdf::{JointKind, Mimic, UrdfModel};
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
#[allow(missing_docs)]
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

/// Gains of a force-based joint motor, SI (N·m/rad, N·m·s/rad, N·m; or N/m, N·s/m, N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorGains {
    /// Spring constant.
    pub stiffness: f64,
    /// Damping constant.
    pub damping: f64,
    /// Largest torque or force the motor gives.
    pub max_effort: f64,
}

/// How a joint acts, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Actuation {
    /// A URDF fixed joint.
    Fixed,
    /// Moved exactly to its target.
    Kinematic,
    /// Held to its target by a motor.
    Motor(MotorGains),
    /// Passive, with viscous damping (N·m·s/rad or N·s/m; 0 for none).
    Free {
        /// Damping constant.
        damping: f64,
    },
}

impl Actuation {
    /// Whether the joint's child is simulated as a dynamic body.
    pub fn is_dynamic(&self) -> bool {
        matches!(self, Actuation::Motor(_) | Actuation::Free { .. })
    }
}

/// Where a joint is meant to be, resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// A fixed joint: nowhere to go.
    None,
    /// Its own schedule.
    Schedule(Schedule),
    /// Its URDF leader's target, mimicked.
    Mimic(Mimic),
    /// A free joint: only where it starts.
    Passive {
        /// Initial position, rad or m.
        initial: f64,
    },
}

/// A joint's schedule: q(t) and q̇(t).
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// Position held before the start, rad or m.
    pub initial: f64,
    /// When the motion starts, s.
    pub start_time: f64,
    /// The motion after the start.
    pub motion: Motion,
}

/// The motion part of a schedule.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Stays at the initial position.
    Hold,
    /// Moves at a constant rate (rad/s or m/s) from the start.
    Rate(f64),
    /// Reads a cam profile at another joint's target angle.
    Cam {
        /// The profile.
        profile: CamProfile,
        /// The joint whose angle is read.
        cam_joint: usize,
        /// Added to that angle, degrees.
        phase_deg: f64,
    },
}

/// A periodic, piecewise-linear cam profile over one turn, degrees to degrees.
#[derive(Clone, Debug, PartialEq)]
pub struct CamProfile {
    points: Vec<[f64; 2]>,
}

impl CamProfile {
    /// Checks a profile; the error is a plain message.
    pub fn new(points: Vec<[f64; 2]>) -> Result<Self, String> {
        if points.len() < 2 {
            return Err("a cam profile needs at least two (angle_deg, opening_deg) points".into());
        }
        if points.iter().flatten().any(|v| !v.is_finite()) {
            return Err("cam profile values must be finite".into());
        }
        for pair in points.windows(2) {
            if pair[1][0] <= pair[0][0] {
                return Err(format!(
                    "cam profile angles must increase strictly, but {} follows {}",
                    pair[1][0], pair[0][0]
                ));
            }
        }
        let (first, last) = (points[0], points[points.len() - 1]);
        let span = last[0] - first[0];
        if span > 360.0 {
            return Err(format!(
                "a cam profile spans at most one turn, this one {span}° ({}° to {}°)",
                first[0], last[0]
            ));
        }
        if span == 360.0 && first[1] != last[1] {
            return Err(format!(
                "the profile is periodic, so the openings one turn apart ({}° at {}°, {}° at {}°) must agree",
                first[1], first[0], last[1], last[0]
            ));
        }
        Ok(Self { points })
    }

    /// The opening (degrees) and its slope (degrees per degree) at cam angle `angle_deg`.
    pub fn eval(&self, angle_deg: f64) -> (f64, f64) {
        let p = &self.points;
        let first = p[0][0];
        let a = first + (angle_deg - first).rem_euclid(360.0);
        // Segment k runs from point k to point k+1; the last one wraps to the first point.
        let k = p.partition_point(|q| q[0] <= a).saturating_sub(1);
        let (start, end) = if k + 1 < p.len() {
            (p[k], p[k + 1])
        } else {
            (p[k], [p[0][0] + 360.0, p[0][1]])
        };
        let width = end[0] - start[0];
        if width <= 0.0 {
            return (start[1], 0.0);
        }
        let slope = (end[1] - start[1]) / width;
        (start[1] + slope * (a - start[0]), slope)
    }

    /// The smallest and largest opening, degrees.
    pub fn range(&self) -> (f64, f64) {
        self.points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q[1]), hi.max(q[1]))
            })
    }
}

/// The resolved driving of every joint.
#[derive(Clone, Debug)]
pub struct Drives {
    /// How each joint acts, by joint index.
    pub actuation: Vec<Actuation>,
    /// Where each joint is meant to be, by joint index.
    pub target: Vec<Target>,
    /// Joint indices ordered so that every joint comes after those its target reads.
    pub target_order: Vec<usize>,
}

impl Drives {
    /// Every joint's target position and velocity at time `t` (fixed joints 0; free joints
    /// their initial position), clamped to the joint limits.
    pub fn targets(&self, model: &UrdfModel, t: f64) -> (Vec<f64>, Vec<f64>) {
        let n = model.joints.len();
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        for &j in &self.target_order {
            let (p, v) = match &self.target[j] {
                Target::None => (0.0, 0.0),
                Target::Passive { initial } => (*initial, 0.0),
                Target::Mimic(m) => (
                    m.multiplier * q[m.leader] + m.offset,
                    m.multiplier * qd[m.leader],
                ),
                Target::Schedule(s) => match &s.motion {
                    Motion::Hold => (s.initial, 0.0),
                    Motion::Rate(rate) if t > s.start_time => {
                        (s.initial + rate * (t - s.start_time), *rate)
                    }
                    Motion::Rate(_) => (s.initial, 0.0),
                    Motion::Cam {
                        profile,
                        cam_joint,
                        phase_deg,
                    } => {
                        let (opening, slope) = profile.eval(q[*cam_joint].to_degrees() + phase_deg);
                        (opening.to_radians(), slope * qd[*cam_joint])
                    }
                },
            };
            let (p, v) = clamp_to_limits(model.joints[j].limits, p, v);
            q[j] = p;
            qd[j] = v;
        }
        (q, qd)
    }
}

/// `q` clamped into `[lower, upper]`, with zero velocity when held at a limit.
fn clamp_to_limits(limits: Option<[f64; 2]>, q: f64, qd: f64) -> (f64, f64) {
    match limits {
        Some([lo, _]) if q < lo => (lo, 0.0),
        Some([_, hi]) if q > hi => (hi, 0.0),
        _ => (q, qd),
    }
}

impl MechanismConfig {
    /// Checks the global fields and resolves every joint's driver against the URDF model.
    pub fn resolve(&self, model: &UrdfModel) -> Result<Drives, MechanismError> {
        let field = |name: &str| format!("{CONFIG_KEY}.{name}");
        let finite = |name: &str, values: &[f64]| {
            if values.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(MechanismError::config(field(name), "must be finite"))
            }
        };
        finite("root_xyz_m", &self.root_xyz_m)?;
        finite("root_rpy_deg", &self.root_rpy_deg)?;
        finite("gravity_m_s2", &self.gravity_m_s2)?;
        finite("initial_time_s", &[self.initial_time_s])?;
        finite("start_time_s", &[self.start_time_s])?;
        if self.solver_iterations == 0 {
            return Err(MechanismError::config(
                field("solver_iterations"),
                "must be at least 1",
            ));
        }
        if let Some(rotor) = &self.rotor_joint {
            match model.joint_index(rotor) {
                Some(j) if model.joints[j].kind.is_angular() => {}
                Some(_) => {
                    return Err(MechanismError::config(
                        field("rotor_joint"),
                        format!("`{rotor}` is not a revolute or continuous joint"),
                    ))
                }
                None => {
                    return Err(MechanismError::config(
                        field("rotor_joint"),
                        format!("the URDF {} has no joint `{rotor}`", model.source),
                    ))
                }
            }
        }
        for (k, tip) in self.tips.iter().enumerate() {
            if model.link_index(tip).is_none() {
                return Err(MechanismError::config(
                    format!("{}[{k}]", field("tips")),
                    format!("the URDF {} has no link `{tip}`", model.source),
                ));
            }
        }
        let mut cams = BTreeMap::new();
        for (name, cam) in &self.cams {
            let profile = CamProfile::new(cam.profile.clone()).map_err(|message| {
                MechanismError::config(format!("{}.{name}.profile", field("cams")), message)
            })?;
            cams.insert(name.as_str(), profile);
        }
        for name in self.joints.keys() {
            let path = format!("{}.{name}", field("joints"));
            match model.joint_index(name) {
                None => {
                    return Err(MechanismError::config(
                        path,
                        format!("the URDF {} has no joint `{name}`", model.source),
                    ))
                }
                Some(j) if !model.joints[j].kind.is_movable() => {
                    return Err(MechanismError::config(
                        path,
                        "a fixed joint has nothing to drive",
                    ))
                }
                Some(_) => {}
            }
        }

        let n = model.joints.len();
        let mut actuation = vec![Actuation::Fixed; n];
        let mut target = vec![Target::None; n];
        // Own tables first; the travel joints that rotor rates refer to must be resolved
        // before those rates, so resolve the schedules without travel references first.
        let mut pending = Vec::new();
        for (j, spec) in model.joints.iter().enumerate() {
            if !spec.kind.is_movable() {
                continue;
            }
            let Some(cfg) = self.joints.get(&spec.name) else {
                if spec.mimic.is_none() {
                    return Err(MechanismError::config(
                        format!("{}.{}", field("joints"), spec.name),
                        format!(
                            "joint `{}` has no driver: add a [{}.joints.{}] table with mode = \"kinematic\", \"motor\" or \"free\"",
                            spec.name, CONFIG_KEY, spec.name
                        ),
                    ));
                }
                continue;
            };
            if cfg.travel_joint.is_some() {
                pending.push(j);
                continue;
            }
            let (a, t) = self.resolve_joint(model, j, cfg, &cams, &target)?;
            actuation[j] = a;
            target[j] = t;
        }
        for j in pending {
            let cfg = &self.joints[&model.joints[j].name];
            let (a, t) = self.resolve_joint(model, j, cfg, &cams, &target)?;
            actuation[j] = a;
            target[j] = t;
        }
        // Mimic joints without a table take their leader's mode.
        for &j in &model.mimic_order {
            let spec = &model.joints[j];
            if self.joints.contains_key(&spec.name) {
                continue;
            }
            let mimic = spec.mimic.expect("mimic_order holds mimic joints");
            let leader = &model.joints[mimic.leader];
            actuation[j] = match actuation[mimic.leader] {
                Actuation::Free { .. } => {
                    return Err(MechanismError::config(
                        format!("{}.{}", field("joints"), spec.name),
                        format!(
                            "joint `{}` mimics `{}`, which is free and so has no target to mimic: give `{}` a table with mode = \"free\"",
                            spec.name, leader.name, spec.name
                        ),
                    ))
                }
                Actuation::Fixed => unreachable!("a mimic leader is movable"),
                leader_actuation => leader_actuation,
            };
            target[j] = Target::Mimic(mimic);
        }

        self.check_targets(model, &target)?;
        let target_order = order_targets(model, &target).map_err(|j| {
            MechanismError::config(
                format!("{}.{}", field("joints"), model.joints[j].name),
                "its target depends on itself through cams and mimics",
            )
        })?;
        Ok(Drives {
            actuation,
            target,
            target_order,
        })
    }

    /// Resolves one joint's own table; `resolved` holds the targets resolved so far.
    fn resolve_joint(
        &self,
        model: &UrdfModel,
        j: usize,
        cfg: &JointDriveConfig,
        cams: &BTreeMap<&str, CamProfile>,
        resolved: &[Target],
    ) -> Result<(Actuation, Target), MechanismError> {
        let spec = &model.joints[j];
        let path = format!("{CONFIG_KEY}.joints.{}", spec.name);
        let angular = spec.kind.is_angular();
        let kind_name = match spec.kind {
            JointKind::Prismatic => "prismatic",
            JointKind::Revolute => "revolute",
            _ => "continuous",
        };

        // Keys of the other kind of joint.
        let wrong_unit: &[(&str, bool)] = if angular {
            &[
                ("initial_m", cfg.initial_m.is_some()),
                ("speed_kmh", cfg.speed_kmh.is_some()),
                ("speed_m_s", cfg.speed_m_s.is_some()),
                ("stiffness_n_per_m", cfg.stiffness_n_per_m.is_some()),
                ("damping_ns_per_m", cfg.damping_ns_per_m.is_some()),
                ("max_force_n", cfg.max_force_n.is_some()),
            ]
        } else {
            &[
                ("initial_deg", cfg.initial_deg.is_some()),
                ("rate_rad_s", cfg.rate_rad_s.is_some()),
                ("rate_rpm", cfg.rate_rpm.is_some()),
                ("lambda", cfg.lambda.is_some()),
                ("radius_m", cfg.radius_m.is_some()),
                ("plant_spacing_m", cfg.plant_spacing_m.is_some()),
                ("cups", cfg.cups.is_some()),
                ("travel_joint", cfg.travel_joint.is_some()),
                ("cam", cfg.cam.is_some()),
                ("cam_joint", cfg.cam_joint.is_some()),
                ("phase_deg", cfg.phase_deg.is_some()),
                ("stiffness_nm_per_rad", cfg.stiffness_nm_per_rad.is_some()),
                ("damping_nms_per_rad", cfg.damping_nms_per_rad.is_some()),
                ("max_torque_nm", cfg.max_torque_nm.is_some()),
            ]
        };
        if let Some((key, _)) = wrong_unit.iter().find(|(_, set)| *set) {
            return fail(
                &path,
                key,
                format!(
                    "`{}` is a {kind_name} joint: this key is for {} joints",
                    spec.name,
                    if angular { "prismatic" } else { "angular" }
                ),
            );
        }
        let check = |key: &str, value: Option<f64>, positive: bool| -> Result<(), MechanismError> {
            match value {
                Some(v) if !v.is_finite() => fail(&path, key, format!("must be finite, got {v}")),
                Some(v) if positive && v <= 0.0 => {
                    fail(&path, key, format!("must be positive, got {v}"))
                }
                Some(v) if v < 0.0 => fail(&path, key, format!("must not be negative, got {v}")),
                _ => Ok(()),
            }
        };
        for (key, value) in [
            ("initial_deg", cfg.initial_deg),
            ("initial_m", cfg.initial_m),
            ("start_time_s", cfg.start_time_s),
            ("speed_kmh", cfg.speed_kmh),
            ("speed_m_s", cfg.speed_m_s),
            ("rate_rad_s", cfg.rate_rad_s),
            ("rate_rpm", cfg.rate_rpm),
            ("phase_deg", cfg.phase_deg),
        ] {
            if let Some(v) = value {
                if !v.is_finite() {
                    return fail(&path, key, format!("must be finite, got {v}"));
                }
            }
        }
        check("lambda", cfg.lambda, true)?;
        check("radius_m", cfg.radius_m, true)?;
        check("plant_spacing_m", cfg.plant_spacing_m, true)?;
        check("stiffness_nm_per_rad", cfg.stiffness_nm_per_rad, false)?;
        check("stiffness_n_per_m", cfg.stiffness_n_per_m, false)?;
        check("damping_nms_per_rad", cfg.damping_nms_per_rad, false)?;
        check("damping_ns_per_m", cfg.damping_ns_per_m, false)?;
        check("max_torque_nm", cfg.max_torque_nm, true)?;
        check("max_force_n", cfg.max_force_n, true)?;
        if cfg.cups == Some(0) {
            return fail(&path, "cups", "must be at least 1".into());
        }

        let (stiffness_key, damping_key, cap_key) = if angular {
            (
                "stiffness_nm_per_rad",
                "damping_nms_per_rad",
                "max_torque_nm",
            )
        } else {
            ("stiffness_n_per_m", "damping_ns_per_m", "max_force_n")
        };
        let stiffness = cfg.stiffness_nm_per_rad.or(cfg.stiffness_n_per_m);
        let damping = cfg.damping_nms_per_rad.or(cfg.damping_ns_per_m);
        let cap = cfg.max_torque_nm.or(cfg.max_force_n);
        let motion_keys: Vec<&str> = [
            ("speed_kmh", cfg.speed_kmh.is_some()),
            ("speed_m_s", cfg.speed_m_s.is_some()),
            ("rate_rad_s", cfg.rate_rad_s.is_some()),
            ("rate_rpm", cfg.rate_rpm.is_some()),
            ("lambda", cfg.lambda.is_some()),
            ("plant_spacing_m", cfg.plant_spacing_m.is_some()),
            ("cam", cfg.cam.is_some()),
        ]
        .iter()
        .filter(|(_, set)| *set)
        .map(|(key, _)| *key)
        .collect();
        let initial = if angular {
            cfg.initial_deg.map(f64::to_radians)
        } else {
            cfg.initial_m
        };
        let initial_key = if angular { "initial_deg" } else { "initial_m" };

        let actuation = match cfg.mode {
            DriveMode::Kinematic => {
                for (key, set) in [
                    (stiffness_key, stiffness.is_some()),
                    (damping_key, damping.is_some()),
                    (cap_key, cap.is_some()),
                ] {
                    if set {
                        return fail(
                            &path,
                            key,
                            "a kinematic joint has no motor gains (use mode = \"motor\")".into(),
                        );
                    }
                }
                Actuation::Kinematic
            }
            DriveMode::Motor => {
                let Some(stiffness) = stiffness else {
                    return fail(
                        &path,
                        stiffness_key,
                        "a motor needs its stiffness (0 for a pure damper)".into(),
                    );
                };
                Actuation::Motor(MotorGains {
                    stiffness,
                    damping: damping.unwrap_or(0.0),
                    max_effort: cap.or(spec.effort).unwrap_or(f64::MAX),
                })
            }
            DriveMode::Free => {
                if let Some(key) = motion_keys.first() {
                    return fail(&path, key, "a free joint follows no schedule".into());
                }
                for (key, set) in [
                    (stiffness_key, stiffness.is_some()),
                    (cap_key, cap.is_some()),
                    ("start_time_s", cfg.start_time_s.is_some()),
                ] {
                    if set {
                        return fail(&path, key, "a free joint has no motor or schedule".into());
                    }
                }
                if cfg.travel_joint.is_some() {
                    return fail(
                        &path,
                        "travel_joint",
                        "a free joint follows no schedule".into(),
                    );
                }
                let target = Target::Passive {
                    initial: initial.unwrap_or(0.0),
                };
                return Ok((
                    Actuation::Free {
                        damping: damping.unwrap_or(0.0),
                    },
                    target,
                ));
            }
        };

        // A mimic joint with its own table keeps mimicking (kinematic or motor).
        if let Some(mimic) = spec.mimic {
            if let Some(key) = motion_keys.first() {
                return fail(
                &path,
                    key,
                    format!(
                        "`{}` mimics `{}` in the URDF; its target comes from there (mode = \"free\" drops the mimic)",
                        spec.name, model.joints[mimic.leader].name
                    ),
                );
            }
            if initial.is_some() {
                return fail(
                    &path,
                    initial_key,
                    "a mimic joint's position comes from its leader".into(),
                );
            }
            return Ok((actuation, Target::Mimic(mimic)));
        }

        if motion_keys.len() > 1 {
            return fail(
                &path,
                motion_keys[1],
                format!(
                    "give one motion, not both `{}` and `{}`",
                    motion_keys[0], motion_keys[1]
                ),
            );
        }
        let start_time = cfg.start_time_s.unwrap_or(self.start_time_s);
        let initial_value = initial.unwrap_or(0.0);
        // Keys that belong to one motion only.
        let belongs = |key: &str, set: bool, owner: &str| -> Result<(), MechanismError> {
            if set && motion_keys.first() != Some(&owner) {
                return fail(&path, key, format!("only used with `{owner}`"));
            }
            Ok(())
        };
        belongs("radius_m", cfg.radius_m.is_some(), "lambda")?;
        belongs("cups", cfg.cups.is_some(), "plant_spacing_m")?;
        belongs("cam_joint", cfg.cam_joint.is_some(), "cam")?;
        belongs("phase_deg", cfg.phase_deg.is_some(), "cam")?;
        if cfg.travel_joint.is_some()
            && !matches!(
                motion_keys.first(),
                Some(&"lambda") | Some(&"plant_spacing_m")
            )
        {
            return fail(
                &path,
                "travel_joint",
                "only used with `lambda` or `plant_spacing_m`".into(),
            );
        }

        let motion = match motion_keys.first().copied() {
            None => Motion::Hold,
            Some("speed_kmh") => Motion::Rate(cfg.speed_kmh.unwrap_or(0.0) / 3.6),
            Some("speed_m_s") => Motion::Rate(cfg.speed_m_s.unwrap_or(0.0)),
            Some("rate_rad_s") => Motion::Rate(cfg.rate_rad_s.unwrap_or(0.0)),
            Some("rate_rpm") => {
                Motion::Rate(cfg.rate_rpm.unwrap_or(0.0) * std::f64::consts::TAU / 60.0)
            }
            Some(owner @ ("lambda" | "plant_spacing_m")) => {
                let Some(travel) = &cfg.travel_joint else {
                    return fail(
                        &path,
                        "travel_joint",
                        format!("`{owner}` needs the travel joint whose speed v it refers to"),
                    );
                };
                let v = self.travel_speed(model, &path, travel, resolved)?;
                if owner == "lambda" {
                    let Some(radius) = cfg.radius_m else {
                        return fail(
                            &path,
                            "radius_m",
                            "`lambda` needs the radius R of λ = R ω / v".into(),
                        );
                    };
                    Motion::Rate(cfg.lambda.unwrap_or(0.0) * v / radius)
                } else {
                    let Some(cups) = cfg.cups else {
                        return fail(
                            &path,
                            "cups",
                            "`plant_spacing_m` needs the number of cups Z".into(),
                        );
                    };
                    let spacing = cfg.plant_spacing_m.unwrap_or(1.0);
                    Motion::Rate(std::f64::consts::TAU * v / (cups as f64 * spacing))
                }
            }
            Some(_) => {
                let name = cfg.cam.as_deref().unwrap_or_default();
                let Some(profile) = cams.get(name) else {
                    return fail(
                        &path,
                        "cam",
                        format!("no cam `{name}` in [{CONFIG_KEY}.cams]"),
                    );
                };
                let Some(cam_joint) = &cfg.cam_joint else {
                    return fail(
                        &path,
                        "cam_joint",
                        "a cam needs the joint whose angle it is read at".into(),
                    );
                };
                let leader = match model.joint_index(cam_joint) {
                    Some(l) if model.joints[l].kind.is_angular() => l,
                    Some(_) => {
                        return fail(
                            &path,
                            "cam_joint",
                            format!("`{cam_joint}` is not a revolute or continuous joint"),
                        )
                    }
                    None => {
                        return fail(
                            &path,
                            "cam_joint",
                            format!("the URDF {} has no joint `{cam_joint}`", model.source),
                        )
                    }
                };
                if initial.is_some() {
                    return fail(
                        &path,
                        initial_key,
                        "a cam-driven joint's position comes from its cam".into(),
                    );
                }
                if cfg.start_time_s.is_some() {
                    return fail(
                        &path,
                        "start_time_s",
                        "a cam-driven joint moves when its cam joint does".into(),
                    );
                }
                if let Some([lo, hi]) = spec.limits {
                    let (min, max) = profile.range();
                    let scale = if angular { 1f64.to_radians() } else { 1.0 };
                    if min * scale < lo || max * scale > hi {
                        return fail(
                &path,
                            "cam",
                            format!(
                                "cam `{name}` opens from {min}° to {max}°, outside the limits of `{}` ({:.4}° to {:.4}°)",
                                spec.name,
                                lo.to_degrees(),
                                hi.to_degrees()
                            ),
                        );
                    }
                }
                Motion::Cam {
                    profile: profile.clone(),
                    cam_joint: leader,
                    phase_deg: cfg.phase_deg.unwrap_or(0.0),
                }
            }
        };
        Ok((
            actuation,
            Target::Schedule(Schedule {
                initial: initial_value,
                start_time,
                motion,
            }),
        ))
    }

    /// The constant speed of the travel joint `name`, m/s.
    fn travel_speed(
        &self,
        model: &UrdfModel,
        path: &str,
        name: &str,
        resolved: &[Target],
    ) -> Result<f64, MechanismError> {
        let Some(j) = model.joint_index(name) else {
            return fail(
                path,
                "travel_joint",
                format!("the URDF {} has no joint `{name}`", model.source),
            );
        };
        if model.joints[j].kind != JointKind::Prismatic {
            return fail(
                path,
                "travel_joint",
                format!("`{name}` is not a prismatic joint"),
            );
        }
        match &resolved[j] {
            Target::Schedule(Schedule {
                motion: Motion::Rate(v),
                ..
            }) => Ok(*v),
            _ => fail(path, "travel_joint", format!(
                "`{name}` must move at a constant speed (speed_kmh or speed_m_s) for a rate to refer to it"
            )),
        }
    }

    /// A cam or mimic target needs its leader to have a target of its own.
    fn check_targets(&self, model: &UrdfModel, target: &[Target]) -> Result<(), MechanismError> {
        for (j, t) in target.iter().enumerate() {
            let (leader, key) = match t {
                Target::Mimic(m) => (m.leader, "mode"),
                Target::Schedule(Schedule {
                    motion: Motion::Cam { cam_joint, .. },
                    ..
                }) => (*cam_joint, "cam_joint"),
                _ => continue,
            };
            if matches!(target[leader], Target::Passive { .. }) {
                let name = &model.joints[j].name;
                return Err(MechanismError::config(
                    format!("{CONFIG_KEY}.joints.{name}.{key}"),
                    format!(
                        "`{name}` follows `{}`, a free joint without a target",
                        model.joints[leader].name
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The error for field `key` of the joint table at `path`.
fn fail<T>(path: &str, key: &str, message: String) -> Result<T, MechanismError> {
    Err(MechanismError::config(format!("{path}.{key}"), message))
}

/// Joints ordered so that each comes after the joints its target reads; on a circle, one
/// joint on it.
fn order_targets(model: &UrdfModel, target: &[Target]) -> Result<Vec<usize>, usize> {
    let reads = |j: usize| match &target[j] {
        Target::Mimic(m) => Some(m.leader),
        Target::Schedule(Schedule {
            motion: Motion::Cam { cam_joint, .. },
            ..
        }) => Some(*cam_joint),
        _ => None,
    };
    let n = model.joints.len();
    // 0 unvisited, 1 on the chain being followed, 2 placed
    let mut state = vec![0u8; n];
    let mut order = Vec::with_capacity(n);
    for start in 0..n {
        let mut path = Vec::new();
        let mut j = start;
        loop {
            match state[j] {
                2 => break,
                1 => return Err(j),
                _ => {}
            }
            state[j] = 1;
            path.push(j);
            match reads(j) {
                Some(next) => j = next,
                None => break,
            }
        }
        for &p in path.iter().rev() {
            state[p] = 2;
            order.push(p);
        }
    }
    Ok(order)
}
