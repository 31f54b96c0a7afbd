//! What the driver configuration ([`super::config`]) means, resolved against the URDF:
//! each joint's actuation (kinematic, motor, free) and target (its own schedule, its mimic
//! leader's, or none), and the schedules themselves.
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
//! `plant_spacing_m` and `cups`: ω = 2π v / (Z S), a rotor geared to the ground wheel, so
//! λ = 2π R / (Z S)); or a cam (`cam`, `cam_joint`, `phase_deg`): the position in degrees is the cam profile read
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
//! `mode = "kinematic"`, or `mode = "motor"` with its own gains (the target still mimics the
//! leader), or `mode = "free"` (the mimic is dropped and the joint is passive). A mimic of a free joint has no
//! target and must be made free itself.
//!
//! ## Joint limits
//! Targets are clamped to the URDF limits (a carriage stops at the end of its travel, with
//! zero velocity there); dynamic joints get the limits as rapier joint limits. A cam profile
//! that leaves the limits is refused when the mechanism is built: no cam should ask a joint
//! for what it cannot do.

use super::config::{DriveMode, JointDriveConfig, MechanismConfig, CONFIG_KEY};
use super::error::MechanismError;
use super::urdf::{JointKind, Mimic, UrdfModel};
use std::collections::BTreeMap;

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
        check_values(spec.kind, &spec.name, cfg, &path)?;
        let keys = UnitKeys::of(spec.kind);
        let motion_keys = cfg.motion_keys();
        let initial = if spec.kind.is_angular() {
            cfg.initial_deg.map(f64::to_radians)
        } else {
            cfg.initial_m
        };

        let actuation = match cfg.mode {
            DriveMode::Kinematic => {
                if let Some(key) = cfg.gain_keys(&keys).first() {
                    return fail(
                        &path,
                        key,
                        "a kinematic joint has no motor gains (use mode = \"motor\")".into(),
                    );
                }
                Actuation::Kinematic
            }
            DriveMode::Motor => {
                let Some(stiffness) = cfg.stiffness_nm_per_rad.or(cfg.stiffness_n_per_m) else {
                    return fail(
                        &path,
                        keys.stiffness,
                        "a motor needs its stiffness (0 for a pure damper)".into(),
                    );
                };
                Actuation::Motor(MotorGains {
                    stiffness,
                    damping: cfg
                        .damping_nms_per_rad
                        .or(cfg.damping_ns_per_m)
                        .unwrap_or(0.0),
                    max_effort: cfg
                        .max_torque_nm
                        .or(cfg.max_force_n)
                        .or(spec.effort)
                        .unwrap_or(f64::MAX),
                })
            }
            DriveMode::Free => {
                let scheduled = motion_keys
                    .iter()
                    .chain(cfg.travel_joint.as_ref().map(|_| &"travel_joint"))
                    .chain(cfg.start_time_s.as_ref().map(|_| &"start_time_s"))
                    .next();
                if let Some(key) = scheduled {
                    return fail(&path, key, "a free joint follows no schedule".into());
                }
                let gains = cfg.gain_keys(&keys);
                if let Some(key) = gains.iter().find(|&&k| k != keys.damping) {
                    return fail(
                        &path,
                        key,
                        "a free joint has no motor (only damping)".into(),
                    );
                }
                let damping = cfg.damping_nms_per_rad.or(cfg.damping_ns_per_m);
                return Ok((
                    Actuation::Free {
                        damping: damping.unwrap_or(0.0),
                    },
                    Target::Passive {
                        initial: initial.unwrap_or(0.0),
                    },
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
                    keys.initial,
                    "a mimic joint's position comes from its leader".into(),
                );
            }
            return Ok((actuation, Target::Mimic(mimic)));
        }

        let motion = self.resolve_motion(model, j, cfg, &motion_keys, cams, resolved)?;
        if matches!(motion, Motion::Cam { .. }) {
            if initial.is_some() {
                return fail(
                    &path,
                    keys.initial,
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
        }
        Ok((
            actuation,
            Target::Schedule(Schedule {
                initial: initial.unwrap_or(0.0),
                start_time: cfg.start_time_s.unwrap_or(self.start_time_s),
                motion,
            }),
        ))
    }

    /// The motion of a scheduled joint from its motion keys (at most one).
    fn resolve_motion(
        &self,
        model: &UrdfModel,
        j: usize,
        cfg: &JointDriveConfig,
        motion_keys: &[&'static str],
        cams: &BTreeMap<&str, CamProfile>,
        resolved: &[Target],
    ) -> Result<Motion, MechanismError> {
        let spec = &model.joints[j];
        let path = format!("{CONFIG_KEY}.joints.{}", spec.name);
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
        let motion = motion_keys.first().copied();
        // Keys that only go with one motion.
        for (key, set, owners) in [
            ("radius_m", cfg.radius_m.is_some(), &["lambda"][..]),
            ("cups", cfg.cups.is_some(), &["plant_spacing_m"][..]),
            ("cam_joint", cfg.cam_joint.is_some(), &["cam"][..]),
            ("phase_deg", cfg.phase_deg.is_some(), &["cam"][..]),
            (
                "travel_joint",
                cfg.travel_joint.is_some(),
                &["lambda", "plant_spacing_m"][..],
            ),
        ] {
            if set && !motion.is_some_and(|m| owners.contains(&m)) {
                let names: Vec<String> = owners.iter().map(|o| format!("`{o}`")).collect();
                return fail(&path, key, format!("only used with {}", names.join(" or ")));
            }
        }
        Ok(match motion {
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
            Some(_) => cam_motion(model, j, cfg, cams, &path)?,
        })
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

/// The unit-bearing keys of one kind of joint.
struct UnitKeys {
    initial: &'static str,
    stiffness: &'static str,
    damping: &'static str,
    cap: &'static str,
}

impl UnitKeys {
    fn of(kind: JointKind) -> Self {
        if kind.is_angular() {
            Self {
                initial: "initial_deg",
                stiffness: "stiffness_nm_per_rad",
                damping: "damping_nms_per_rad",
                cap: "max_torque_nm",
            }
        } else {
            Self {
                initial: "initial_m",
                stiffness: "stiffness_n_per_m",
                damping: "damping_ns_per_m",
                cap: "max_force_n",
            }
        }
    }
}

impl JointDriveConfig {
    /// The motion keys given, in a fixed order.
    fn motion_keys(&self) -> Vec<&'static str> {
        [
            ("speed_kmh", self.speed_kmh.is_some()),
            ("speed_m_s", self.speed_m_s.is_some()),
            ("rate_rad_s", self.rate_rad_s.is_some()),
            ("rate_rpm", self.rate_rpm.is_some()),
            ("lambda", self.lambda.is_some()),
            ("plant_spacing_m", self.plant_spacing_m.is_some()),
            ("cam", self.cam.is_some()),
        ]
        .into_iter()
        .filter_map(|(key, set)| set.then_some(key))
        .collect()
    }

    /// The motor keys given (of the joint's own units: the others are refused earlier).
    fn gain_keys(&self, keys: &UnitKeys) -> Vec<&'static str> {
        let set = [
            self.stiffness_nm_per_rad.is_some() || self.stiffness_n_per_m.is_some(),
            self.damping_nms_per_rad.is_some() || self.damping_ns_per_m.is_some(),
            self.max_torque_nm.is_some() || self.max_force_n.is_some(),
        ];
        [keys.stiffness, keys.damping, keys.cap]
            .into_iter()
            .zip(set)
            .filter_map(|(key, set)| set.then_some(key))
            .collect()
    }
}

/// Refuses keys of the other kind of joint (angles on a slider, speeds on a hinge) and
/// values out of range.
fn check_values(
    kind: JointKind,
    name: &str,
    cfg: &JointDriveConfig,
    path: &str,
) -> Result<(), MechanismError> {
    let angular = kind.is_angular();
    let linear_keys = [
        ("initial_m", cfg.initial_m.is_some()),
        ("speed_kmh", cfg.speed_kmh.is_some()),
        ("speed_m_s", cfg.speed_m_s.is_some()),
        ("stiffness_n_per_m", cfg.stiffness_n_per_m.is_some()),
        ("damping_ns_per_m", cfg.damping_ns_per_m.is_some()),
        ("max_force_n", cfg.max_force_n.is_some()),
    ];
    let angular_keys = [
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
    ];
    let foreign: &[(&str, bool)] = if angular { &linear_keys } else { &angular_keys };
    if let Some((key, _)) = foreign.iter().find(|(_, set)| *set) {
        let kind_name = match kind {
            JointKind::Prismatic => "prismatic",
            JointKind::Revolute => "revolute",
            _ => "continuous",
        };
        return fail(
            path,
            key,
            format!(
                "`{name}` is a {kind_name} joint: this key is for {} joints",
                if angular { "prismatic" } else { "angular" }
            ),
        );
    }
    // (key, value, lower bound: None any finite value, Some(false) ≥ 0, Some(true) > 0)
    let values = [
        ("initial_deg", cfg.initial_deg, None),
        ("initial_m", cfg.initial_m, None),
        ("start_time_s", cfg.start_time_s, None),
        ("speed_kmh", cfg.speed_kmh, None),
        ("speed_m_s", cfg.speed_m_s, None),
        ("rate_rad_s", cfg.rate_rad_s, None),
        ("rate_rpm", cfg.rate_rpm, None),
        ("phase_deg", cfg.phase_deg, None),
        ("lambda", cfg.lambda, Some(true)),
        ("radius_m", cfg.radius_m, Some(true)),
        ("plant_spacing_m", cfg.plant_spacing_m, Some(true)),
        (
            "stiffness_nm_per_rad",
            cfg.stiffness_nm_per_rad,
            Some(false),
        ),
        ("stiffness_n_per_m", cfg.stiffness_n_per_m, Some(false)),
        ("damping_nms_per_rad", cfg.damping_nms_per_rad, Some(false)),
        ("damping_ns_per_m", cfg.damping_ns_per_m, Some(false)),
        ("max_torque_nm", cfg.max_torque_nm, Some(true)),
        ("max_force_n", cfg.max_force_n, Some(true)),
    ];
    for (key, value, bound) in values {
        let Some(v) = value else { continue };
        match bound {
            _ if !v.is_finite() => return fail(path, key, format!("must be finite, got {v}")),
            Some(true) if v <= 0.0 => return fail(path, key, format!("must be positive, got {v}")),
            Some(false) if v < 0.0 => {
                return fail(path, key, format!("must not be negative, got {v}"))
            }
            _ => {}
        }
    }
    if cfg.cups == Some(0) {
        return fail(path, "cups", "must be at least 1".into());
    }
    Ok(())
}

/// A cam motion: the profile named by `cam`, read at `cam_joint`'s angle plus `phase_deg`,
/// refused when it leaves the joint's limits.
fn cam_motion(
    model: &UrdfModel,
    j: usize,
    cfg: &JointDriveConfig,
    cams: &BTreeMap<&str, CamProfile>,
    path: &str,
) -> Result<Motion, MechanismError> {
    let spec = &model.joints[j];
    let name = cfg.cam.as_deref().unwrap_or_default();
    let Some(profile) = cams.get(name) else {
        return fail(
            path,
            "cam",
            format!("no cam `{name}` in [{CONFIG_KEY}.cams]"),
        );
    };
    let Some(cam_joint) = &cfg.cam_joint else {
        return fail(
            path,
            "cam_joint",
            "a cam needs the joint whose angle it is read at".into(),
        );
    };
    let leader = match model.joint_index(cam_joint) {
        Some(l) if model.joints[l].kind.is_angular() => l,
        Some(_) => {
            return fail(
                path,
                "cam_joint",
                format!("`{cam_joint}` is not a revolute or continuous joint"),
            )
        }
        None => {
            return fail(
                path,
                "cam_joint",
                format!("the URDF {} has no joint `{cam_joint}`", model.source),
            )
        }
    };
    if let Some([lo, hi]) = spec.limits {
        let (min, max) = profile.range();
        if min.to_radians() < lo || max.to_radians() > hi {
            return fail(
                path,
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
    Ok(Motion::Cam {
        profile: profile.clone(),
        cam_joint: leader,
        phase_deg: cfg.phase_deg.unwrap_or(0.0),
    })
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
