//! [`Mechanism`]: the handle a coupling holds. Built from a URDF model and a driver
//! configuration, it owns a rapier world with one rigid body per group of links joined by
//! fixed joints, steps it, and answers where every link and collider is and how it moves.
//!
//! Bodies: the root group is fixed; a group whose joint is kinematic is a position-based
//! kinematic body placed at its forward-kinematics pose every step; a group whose joint is a
//! motor or free is a dynamic body with the URDF mass properties of its links, hung on its
//! parent group by a rapier impulse joint (revolute or prismatic, with the URDF limits, and
//! for motors a force-based motor). Links carry no rapier colliders: the mechanism's parts do
//! not touch one another, and contact with the surroundings is the coupling's business.
//!
//! Velocities of links and colliders are those of the frame origin, with the angular
//! velocity, in world coordinates. After a step they are the velocities of that step's
//! motion, from the pose before it to the pose after it (displacement of the origin over dt;
//! rotation vector of the turn over dt), so that a wall given the new pose and these
//! velocities moves exactly as the link did. For a kinematic body rapier's own velocity is
//! the same; a dynamic body's rapier velocity leaves out the solver's position corrections
//! (joint drift, limit stops) and is available apart ([`Mechanism::link_body_velocity`]).
//! Before the first step they are the velocities the mechanism starts with.

use super::config::{MechanismConfig, CONFIG_KEY};
use super::drive::{Actuation, Drives};
use super::error::MechanismError;
use super::tree::LinkMotion;
use super::urdf::{urdf_pose, JointKind, UrdfModel};
use parry3d_f64::mass_properties::MassProperties;
use parry3d_f64::math::{Pose, Rotation, Vector as Vec3};
use parry3d_f64::shape::SharedShape;
use rapier3d_f64::dynamics::{
    GenericJoint, GenericJointBuilder, ImpulseJointHandle, JointAxesMask, JointAxis, MotorModel,
    RigidBodyBuilder, RigidBodyHandle,
};
use rapier3d_f64::pipeline::PhysicsWorld;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How a link's body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// Fixed to the root frame.
    Fixed,
    /// Moved by pose along its schedule; loads on it are only recorded.
    Kinematic,
    /// Simulated by rapier; loads on it act.
    Dynamic,
}

/// An external load on a link: a force and the torque about the link frame origin, world
/// coordinates (N, N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Load {
    /// Force, N.
    pub force: Vec3,
    /// Torque about the link frame origin, N·m.
    pub torque: Vec3,
}

/// One collision shape of a link, as a coupling needs it to make a wall.
#[derive(Clone)]
pub struct LinkCollider {
    /// Index of the link it belongs to.
    pub link: usize,
    /// `link/collision name`.
    pub name: String,
    /// The solid shape: an `Arc<dyn Shape>` shared with the model, not a copy.
    pub shape: SharedShape,
    /// Pose of the shape frame in the link frame.
    pub local_pose: Pose,
}

/// A group of links moving as one rigid body.
#[derive(Clone, Debug)]
struct Body {
    head: usize,
    kind: BodyKind,
    handle: RigidBodyHandle,
}

/// A rapier joint of a dynamic body and what drives it.
#[derive(Clone, Copy, Debug)]
struct DynamicJoint {
    joint: usize,
    handle: ImpulseJointHandle,
    axis: JointAxis,
}

/// A mechanism being simulated (see the module docs).
pub struct Mechanism {
    model: UrdfModel,
    drives: Drives,
    root_pose: Pose,
    bodies: Vec<Body>,
    /// For each link: its body and its pose in the body (head link) frame.
    link_body: Vec<(usize, Pose)>,
    /// Rapier joints of the dynamic bodies.
    dynamic_joints: Vec<DynamicJoint>,
    /// For each joint: the links it carries (its child and everything below).
    subtree: Vec<Vec<usize>>,
    colliders: Vec<LinkCollider>,
    rotor_joint: Option<usize>,
    tips: Vec<usize>,
    physics: PhysicsWorld,
    dynamic: DynamicState,
}

/// Everything that changes as the mechanism runs (what a saved state holds besides rapier's).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct DynamicState {
    time: f64,
    steps: u64,
    /// Joint positions, continuous joints unwrapped.
    positions: Vec<f64>,
    velocities: Vec<f64>,
    /// Loads added since the last step, by link: force then torque.
    pending: Vec<[f64; 6]>,
    /// Loads that acted during the last step.
    last: Vec<[f64; 6]>,
    /// Each body's pose before the last step: translation, then rotation (x, y, z, w).
    poses_before: Vec<[f64; 7]>,
    /// Length of the last step, s (0 before the first).
    last_dt: f64,
}

/// Version of the saved-state layout.
const STATE_FORMAT: u32 = 1;

#[derive(Serialize)]
struct SavedStateRef<'a> {
    format: u32,
    fingerprint: u64,
    dynamic: &'a DynamicState,
    physics: &'a PhysicsWorld,
}

#[derive(Deserialize)]
struct SavedState {
    format: u32,
    fingerprint: u64,
    dynamic: DynamicState,
    physics: PhysicsWorld,
}

fn load_to_array(load: Load) -> [f64; 6] {
    [
        load.force.x,
        load.force.y,
        load.force.z,
        load.torque.x,
        load.torque.y,
        load.torque.z,
    ]
}

fn pose_to_array(p: &Pose) -> [f64; 7] {
    let (t, r) = (p.translation, p.rotation);
    [t.x, t.y, t.z, r.x, r.y, r.z, r.w]
}

fn array_to_pose(a: &[f64; 7]) -> Pose {
    Pose::from_parts(
        Vec3::new(a[0], a[1], a[2]),
        Rotation::from_xyzw(a[3], a[4], a[5], a[6]),
    )
}

/// The constant velocities that carry a frame from `before` to `after` in `dt`: the origin's
/// displacement and the rotation vector of the turn, over `dt`.
fn motion_between(before: &Pose, after: Pose, dt: f64) -> LinkMotion {
    let mut turn = after.rotation * before.rotation.inverse();
    // q and −q are one rotation: take the short way round.
    if turn.w < 0.0 {
        turn = -turn;
    }
    LinkMotion {
        pose: after,
        linear_velocity: (after.translation - before.translation) / dt,
        angular_velocity: turn.to_scaled_axis() / dt,
    }
}

fn array_to_load(a: &[f64; 6]) -> Load {
    Load {
        force: Vec3::new(a[0], a[1], a[2]),
        torque: Vec3::new(a[3], a[4], a[5]),
    }
}

impl Mechanism {
    /// Loads the URDF `config.urdf` (relative to `base_dir`) and builds the mechanism.
    pub fn new(config: &MechanismConfig, base_dir: &Path) -> Result<Self, MechanismError> {
        if config.urdf.is_empty() {
            return Err(MechanismError::config(
                format!("{}.urdf", CONFIG_KEY),
                "give the URDF file of the mechanism",
            ));
        }
        let model = UrdfModel::load(&base_dir.join(&config.urdf))?;
        Self::from_model(model, config)
    }

    /// Builds the mechanism of a loaded URDF model (`config.urdf` is not read).
    pub fn from_model(model: UrdfModel, config: &MechanismConfig) -> Result<Self, MechanismError> {
        let drives = config.resolve(&model)?;
        let root_pose = urdf_pose(config.root_xyz_m, config.root_rpy_deg.map(f64::to_radians));
        let groups = group_links(&model, &drives)?;
        let masses = body_masses(&model, &groups)?;

        // Initial state: every joint at its target, links where forward kinematics puts them.
        let t0 = config.initial_time_s;
        let (q0, qd0) = drives.targets(&model, t0);
        let motions = model.forward_kinematics(LinkMotion::at_rest(root_pose), &q0, &qd0);

        let mut physics = PhysicsWorld::new();
        physics.gravity = Vec3::from_array(config.gravity_m_s2);
        physics.integration_parameters.num_solver_iterations = config.solver_iterations;
        let mut bodies = Vec::with_capacity(groups.kinds.len());
        for (b, &kind) in groups.kinds.iter().enumerate() {
            let head = groups.heads[b];
            let motion = motions[head];
            // Placed as the current pose (not a next kinematic pose): step 0 sees no jump.
            let builder = match kind {
                BodyKind::Fixed => RigidBodyBuilder::fixed(),
                BodyKind::Kinematic => RigidBodyBuilder::kinematic_position_based(),
                BodyKind::Dynamic => {
                    let centre = motion.pose * masses[b].local_com;
                    RigidBodyBuilder::dynamic()
                        .additional_mass_properties(masses[b])
                        .linvel(motion.velocity_at(centre))
                        .angvel(motion.angular_velocity)
                }
            };
            let handle = physics
                .bodies
                .insert(builder.pose(motion.pose).can_sleep(false));
            bodies.push(Body { head, kind, handle });
        }

        let mut dynamic_joints = Vec::new();
        for &j in &model.joint_order {
            let spec = &model.joints[j];
            let (child_body, _) = groups.link_body[spec.child];
            if !spec.kind.is_movable() || bodies[child_body].kind != BodyKind::Dynamic {
                continue;
            }
            let (parent_body, parent_offset) = groups.link_body[spec.parent];
            let (joint, axis) =
                rapier_joint(&model, j, parent_offset, drives.actuation[j], q0[j], qd0[j]);
            let handle = physics.impulse_joints.insert(
                bodies[parent_body].handle,
                bodies[child_body].handle,
                joint,
                true,
            );
            dynamic_joints.push(DynamicJoint {
                joint: j,
                handle,
                axis,
            });
        }

        let colliders = model
            .links
            .iter()
            .enumerate()
            .flat_map(|(l, link)| {
                link.colliders.iter().map(move |c| LinkCollider {
                    link: l,
                    name: c.name.clone(),
                    shape: c.shape.clone(),
                    local_pose: c.local_pose,
                })
            })
            .collect();
        // Both were checked against the model when the configuration was resolved.
        let rotor_joint = config
            .rotor_joint
            .as_ref()
            .and_then(|r| model.joint_index(r));
        let tips = config
            .tips
            .iter()
            .filter_map(|t| model.link_index(t))
            .collect();
        let dynamic = DynamicState {
            time: t0,
            steps: 0,
            positions: q0,
            velocities: qd0,
            pending: vec![[0.0; 6]; model.links.len()],
            last: vec![[0.0; 6]; model.links.len()],
            poses_before: vec![[0.0; 7]; bodies.len()],
            last_dt: 0.0,
        };
        Ok(Self {
            subtree: subtrees(&model),
            drives,
            root_pose,
            bodies,
            link_body: groups.link_body,
            dynamic_joints,
            colliders,
            rotor_joint,
            tips,
            physics,
            dynamic,
            model,
        })
    }

    /// Advances the mechanism by `dt` seconds: kinematic bodies move to their scheduled
    /// poses at the new time, motors pull towards their targets there, the loads added with
    /// [`Mechanism::apply_load`] act on the dynamic bodies, and rapier integrates.
    ///
    /// # Panics
    /// If `dt` is not positive and finite.
    pub fn step(&mut self, dt: f64) {
        assert!(
            dt > 0.0 && dt.is_finite(),
            "a mechanism step needs a positive dt, got {dt}"
        );
        let time = self.dynamic.time + dt;
        let (q, qd) = self.drives.targets(&self.model, time);
        let scheduled = self
            .model
            .forward_kinematics(LinkMotion::at_rest(self.root_pose), &q, &qd);
        for body in &self.bodies {
            if body.kind == BodyKind::Kinematic {
                self.physics.bodies[body.handle]
                    .set_next_kinematic_position(scheduled[body.head].pose);
            }
        }
        for dj in &self.dynamic_joints {
            if let Actuation::Motor(gains) = self.drives.actuation[dj.joint] {
                let kind = self.model.joints[dj.joint].kind;
                if let Some(joint) = self.physics.impulse_joints.get_mut(dj.handle, false) {
                    joint.data.set_motor(
                        dj.axis,
                        rapier_position(kind, q[dj.joint]),
                        qd[dj.joint],
                        gains.stiffness,
                        gains.damping,
                    );
                }
            }
        }
        self.apply_pending_loads();
        for (b, body) in self.bodies.iter().enumerate() {
            self.dynamic.poses_before[b] =
                pose_to_array(self.physics.bodies[body.handle].position());
        }
        self.physics.integration_parameters.dt = dt;
        self.physics.step();
        self.dynamic.time = time;
        self.dynamic.steps += 1;
        self.dynamic.last_dt = dt;
        let pending = std::mem::replace(
            &mut self.dynamic.pending,
            vec![[0.0; 6]; self.model.links.len()],
        );
        self.dynamic.last = pending;
        self.update_joint_state(&q, &qd);
    }

    /// Sums the pending loads of each dynamic body's links onto its centre of mass.
    fn apply_pending_loads(&mut self) {
        let mut per_body = vec![Load::default(); self.bodies.len()];
        for (l, load) in self.dynamic.pending.iter().enumerate() {
            let (b, _) = self.link_body[l];
            if self.bodies[b].kind != BodyKind::Dynamic {
                continue;
            }
            let load = array_to_load(load);
            let origin = self.link_motion(l).pose.translation;
            let centre = self.physics.bodies[self.bodies[b].handle].center_of_mass();
            per_body[b].force += load.force;
            per_body[b].torque += load.torque + (origin - centre).cross(load.force);
        }
        for (b, body) in self.bodies.iter().enumerate() {
            if body.kind != BodyKind::Dynamic {
                continue;
            }
            let rb = &mut self.physics.bodies[body.handle];
            // rapier keeps user forces until reset: each step carries only its own loads.
            rb.reset_forces(false);
            rb.reset_torques(false);
            rb.add_force(per_body[b].force, false);
            rb.add_torque(per_body[b].torque, false);
        }
    }

    /// Joint positions and velocities after a step: targets for kinematic joints, measured
    /// from the bodies for dynamic ones (continuous angles unwrapped from the last value).
    fn update_joint_state(&mut self, q: &[f64], qd: &[f64]) {
        for j in 0..self.model.joints.len() {
            let spec = &self.model.joints[j];
            let (child_body, _) = self.link_body[spec.child];
            if !spec.kind.is_movable() || self.bodies[child_body].kind != BodyKind::Dynamic {
                self.dynamic.positions[j] = if spec.kind.is_movable() { q[j] } else { 0.0 };
                self.dynamic.velocities[j] = if spec.kind.is_movable() { qd[j] } else { 0.0 };
                continue;
            }
            let parent = self.link_motion(spec.parent);
            let child = self.link_motion(spec.child);
            let measured = self.model.measure_joint(j, &parent.pose, &child.pose);
            let previous = self.dynamic.positions[j];
            self.dynamic.positions[j] = if spec.kind.is_angular() {
                previous + wrap_angle(measured - previous)
            } else {
                measured
            };
            self.dynamic.velocities[j] = self.model.measure_joint_velocity(j, &parent, &child);
        }
    }

    /// Adds an external load on `link` for the next step: `force` (N) and `torque` about the
    /// link frame origin (N·m), world coordinates. Loads added between two steps are summed;
    /// on a dynamic link they act during the next step, on a kinematic or fixed one they are
    /// only recorded ([`Mechanism::last_load`] either way).
    pub fn apply_load(&mut self, link: usize, force: Vec3, torque: Vec3) {
        let p = &mut self.dynamic.pending[link];
        let add = load_to_array(Load { force, torque });
        for k in 0..6 {
            p[k] += add[k];
        }
    }

    /// The load added to `link` since the last step.
    pub fn pending_load(&self, link: usize) -> Load {
        array_to_load(&self.dynamic.pending[link])
    }

    /// The load that acted on (or, for a kinematic link, was recorded for) `link` during the
    /// last step.
    pub fn last_load(&self, link: usize) -> Load {
        array_to_load(&self.dynamic.last[link])
    }

    /// The moment (N·m; for a prismatic joint the force, N) about the axis of `joint` of the
    /// last step's loads on every link it carries: what those loads ask of the joint's drive,
    /// leaving out the links' own inertia and weight. For the rotor, the drive torque the
    /// external loads demand; for a jaw, the load on its spring.
    pub fn load_about_joint(&self, joint: usize) -> f64 {
        let spec = &self.model.joints[joint];
        let parent = self.link_motion(spec.parent);
        let frame = parent.pose * spec.origin;
        let axis = frame.rotation * spec.axis;
        let mut total = 0.0;
        for &l in &self.subtree[joint] {
            let load = self.last_load(l);
            total += match spec.kind {
                JointKind::Prismatic => load.force.dot(axis),
                JointKind::Fixed => 0.0,
                _ => {
                    let origin = self.link_motion(l).pose.translation;
                    (load.torque + (origin - frame.translation).cross(load.force)).dot(axis)
                }
            };
        }
        total
    }

    /// The URDF model.
    pub fn model(&self) -> &UrdfModel {
        &self.model
    }

    /// The resolved drivers.
    pub fn drives(&self) -> &Drives {
        &self.drives
    }

    /// Mechanism clock, s.
    pub fn time(&self) -> f64 {
        self.dynamic.time
    }

    /// Steps taken since built.
    pub fn steps(&self) -> u64 {
        self.dynamic.steps
    }

    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Result<usize, MechanismError> {
        self.model
            .link_index(name)
            .ok_or_else(|| MechanismError::UnknownName {
                kind: "link",
                name: name.to_string(),
            })
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Result<usize, MechanismError> {
        self.model
            .joint_index(name)
            .ok_or_else(|| MechanismError::UnknownName {
                kind: "joint",
                name: name.to_string(),
            })
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.model.links.len()
    }

    /// Name of link `link`.
    pub fn link_name(&self, link: usize) -> &str {
        &self.model.links[link].name
    }

    /// How link `link` moves.
    pub fn link_kind(&self, link: usize) -> BodyKind {
        self.bodies[self.link_body[link].0].kind
    }

    /// Where link `link` is and how its frame origin moves: over the last step, or as it
    /// starts before the first (see the module docs).
    pub fn link_motion(&self, link: usize) -> LinkMotion {
        self.frame_motion(link, Pose::IDENTITY)
    }

    /// The motion of the frame at `local` in link `link`'s frame.
    fn frame_motion(&self, link: usize, local: Pose) -> LinkMotion {
        let (b, offset) = self.link_body[link];
        let rb = &self.physics.bodies[self.bodies[b].handle];
        let in_body = offset * local;
        let pose = *rb.position() * in_body;
        if self.dynamic.steps == 0 {
            let (linear, angular) = rigid_velocity(rb, pose.translation);
            return LinkMotion {
                pose,
                linear_velocity: linear,
                angular_velocity: angular,
            };
        }
        let before = array_to_pose(&self.dynamic.poses_before[b]) * in_body;
        motion_between(&before, pose, self.dynamic.last_dt)
    }

    /// Rapier's velocity of link `link`'s body, at the link frame origin: (linear, angular).
    /// For a dynamic body it leaves out the position corrections of the solver, which the
    /// pose change ([`Mechanism::link_motion`]) includes; for a kinematic body they agree.
    pub fn link_body_velocity(&self, link: usize) -> (Vec3, Vec3) {
        let (b, offset) = self.link_body[link];
        let rb = &self.physics.bodies[self.bodies[b].handle];
        rigid_velocity(rb, (*rb.position() * offset).translation)
    }

    /// Every link's motion, by link index.
    pub fn link_motions(&self) -> Vec<LinkMotion> {
        (0..self.link_count())
            .map(|l| self.link_motion(l))
            .collect()
    }

    /// Every link's motion at time `t` if every joint were exactly at its target (free
    /// joints at their initial positions): the mechanism as scheduled, from forward
    /// kinematics alone.
    pub fn scheduled_motion(&self, t: f64) -> Vec<LinkMotion> {
        let (q, qd) = self.drives.targets(&self.model, t);
        self.model
            .forward_kinematics(LinkMotion::at_rest(self.root_pose), &q, &qd)
    }

    /// The target positions and velocities of every joint at time `t`.
    pub fn scheduled_joints(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        self.drives.targets(&self.model, t)
    }

    /// The collision shapes of all links, each with its link and local pose.
    pub fn colliders(&self) -> &[LinkCollider] {
        &self.colliders
    }

    /// Where collider `collider` is and how its frame origin moves: the pose and
    /// velocities a wall made of it takes.
    pub fn collider_motion(&self, collider: usize) -> LinkMotion {
        let c = &self.colliders[collider];
        self.frame_motion(c.link, c.local_pose)
    }

    /// Position of joint `joint` (rad or m; continuous joints counted over many turns).
    pub fn joint_position(&self, joint: usize) -> f64 {
        self.dynamic.positions[joint]
    }

    /// Velocity of joint `joint` (rad/s or m/s).
    pub fn joint_velocity(&self, joint: usize) -> f64 {
        self.dynamic.velocities[joint]
    }

    /// Angle of the configured rotor joint, rad (`None` without `rotor_joint`).
    pub fn rotor_angle(&self) -> Option<f64> {
        self.rotor_joint.map(|j| self.dynamic.positions[j])
    }

    /// Number of configured tips.
    pub fn tip_count(&self) -> usize {
        self.tips.len()
    }

    /// Link index of tip `k` (in the order of the configuration's `tips`).
    pub fn tip_link(&self, k: usize) -> usize {
        self.tips[k]
    }

    /// World position of tip `k`: the origin of its link frame.
    pub fn tip_position(&self, k: usize) -> Vec3 {
        self.link_motion(self.tips[k]).pose.translation
    }

    /// The whole state of the mechanism as bytes: rapier's world (bodies, joints, solver
    /// caches), the clock, joint positions and loads. [`Mechanism::restore_state`] on a
    /// mechanism built from the same URDF and configuration continues bit for bit.
    pub fn save_state(&self) -> Vec<u8> {
        let saved = SavedStateRef {
            format: STATE_FORMAT,
            fingerprint: self.fingerprint(),
            dynamic: &self.dynamic,
            physics: &self.physics,
        };
        postcard::to_stdvec(&saved).expect("a mechanism state always serialises")
    }

    /// Puts back a state written by [`Mechanism::save_state`]; refused when it came from a
    /// mechanism of other links, joints or drivers.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), MechanismError> {
        let saved: SavedState = postcard::from_bytes(bytes)
            .map_err(|e| MechanismError::State(format!("unreadable saved state: {e}")))?;
        if saved.format != STATE_FORMAT {
            return Err(MechanismError::State(format!(
                "saved state format {} is not this build's {STATE_FORMAT}",
                saved.format
            )));
        }
        if saved.fingerprint != self.fingerprint() {
            return Err(MechanismError::State(
                "the saved state belongs to a mechanism of other links, joints or drivers".into(),
            ));
        }
        let n_links = self.model.links.len();
        let n_joints = self.model.joints.len();
        let d = &saved.dynamic;
        if d.positions.len() != n_joints
            || d.velocities.len() != n_joints
            || d.pending.len() != n_links
            || d.last.len() != n_links
            || d.poses_before.len() != self.bodies.len()
        {
            return Err(MechanismError::State(
                "the saved state's sizes do not match".into(),
            ));
        }
        self.dynamic = saved.dynamic;
        self.physics = saved.physics;
        Ok(())
    }

    /// A hash of what a saved state depends on: link and joint names, body kinds, drivers.
    fn fingerprint(&self) -> u64 {
        let mut text = String::new();
        for link in &self.model.links {
            text.push_str(&link.name);
            text.push('\n');
        }
        for (j, joint) in self.model.joints.iter().enumerate() {
            text.push_str(&format!(
                "{}:{:?}:{:?}\n",
                joint.name, joint.kind, self.drives.actuation[j]
            ));
        }
        for body in &self.bodies {
            text.push_str(&format!("{}:{:?}\n", body.head, body.kind));
        }
        crate::io::binary::fnv1a(text.as_bytes())
    }
}

/// How the links group into rigid bodies: a body is a link hung on a movable joint (or the
/// root) with every link fixed to it.
struct LinkGroups {
    /// For each link: its body and its pose in the body's (head link's) frame.
    link_body: Vec<(usize, Pose)>,
    /// For each body: how it moves.
    kinds: Vec<BodyKind>,
    /// For each body: its head link.
    heads: Vec<usize>,
}

/// Groups the links into bodies; refuses a kinematic joint carried by a dynamic body.
fn group_links(model: &UrdfModel, drives: &Drives) -> Result<LinkGroups, MechanismError> {
    let mut groups = LinkGroups {
        link_body: vec![(usize::MAX, Pose::IDENTITY); model.links.len()],
        kinds: vec![BodyKind::Fixed],
        heads: vec![model.root],
    };
    groups.link_body[model.root] = (0, Pose::IDENTITY);
    for &j in &model.joint_order {
        let spec = &model.joints[j];
        let (parent_body, parent_offset) = groups.link_body[spec.parent];
        if !spec.kind.is_movable() {
            groups.link_body[spec.child] = (parent_body, parent_offset * spec.origin);
            continue;
        }
        let kind = if drives.actuation[j].is_dynamic() {
            BodyKind::Dynamic
        } else {
            BodyKind::Kinematic
        };
        if kind == BodyKind::Kinematic && groups.kinds[parent_body] == BodyKind::Dynamic {
            return Err(MechanismError::config(
                format!("{CONFIG_KEY}.joints.{}.mode", spec.name),
                format!(
                    "joint `{}` is kinematic but its parent link `{}` moves dynamically; a joint carried by a motor or free joint must be a motor or free too",
                    spec.name, model.links[spec.parent].name
                ),
            ));
        }
        groups.link_body[spec.child] = (groups.kinds.len(), Pose::IDENTITY);
        groups.kinds.push(kind);
        groups.heads.push(spec.child);
    }
    Ok(groups)
}

/// The mass properties of each body, in its frame, from the URDF inertials of its links;
/// refuses a dynamic body without mass.
fn body_masses(
    model: &UrdfModel,
    groups: &LinkGroups,
) -> Result<Vec<MassProperties>, MechanismError> {
    let mut masses = vec![MassProperties::default(); groups.kinds.len()];
    let mut has_mass = vec![false; groups.kinds.len()];
    for (l, link) in model.links.iter().enumerate() {
        let (b, offset) = groups.link_body[l];
        if let Some(inertial) = link.inertial {
            let local = MassProperties::with_inertia_matrix(
                inertial.centre_of_mass,
                inertial.mass,
                inertial.inertia,
            );
            masses[b] += local.transform_by(&offset);
            has_mass[b] = true;
        }
    }
    for (b, &kind) in groups.kinds.iter().enumerate() {
        if kind == BodyKind::Dynamic && !has_mass[b] {
            let head = &model.links[groups.heads[b]];
            let joint = &model.joints[head.parent_joint.expect("dynamic bodies hang on joints")];
            return Err(MechanismError::urdf(
                &model.source,
                format!("<link name=\"{}\"> <inertial>", head.name),
                format!(
                    "link `{}` moves dynamically (joint `{}` is a motor or free) but it and the links fixed to it have no mass: give it a positive <mass> and <inertia>",
                    head.name, joint.name
                ),
            ));
        }
    }
    Ok(masses)
}

/// The rapier joint that hangs joint `j`'s dynamic child body on its parent body (whose
/// frame holds the parent link at `parent_offset`), and its free axis: a revolute or
/// prismatic joint along the URDF axis, with the URDF limits, and a force-based motor for a
/// motor (at the target `q`, `qd`) or a damped free joint.
fn rapier_joint(
    model: &UrdfModel,
    j: usize,
    parent_offset: Pose,
    actuation: Actuation,
    q: f64,
    qd: f64,
) -> (GenericJoint, JointAxis) {
    let spec = &model.joints[j];
    // Joint frames whose x axis is the URDF axis, rapier's free axis; at q = 0 the child's
    // frame is the joint frame, so rapier's joint position is q.
    let align = Pose::from_rotation(Rotation::from_rotation_arc(Vec3::X, spec.axis));
    let (locked, axis) = if spec.kind == JointKind::Prismatic {
        (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX)
    } else {
        (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX)
    };
    let mut joint = GenericJointBuilder::new(locked)
        .local_frame1(parent_offset * spec.origin * align)
        .local_frame2(align)
        .contacts_enabled(false);
    if let Some([lo, hi]) = spec.limits {
        // rapier reads angles within one turn: a wider range is no limit.
        let representable = spec.kind == JointKind::Prismatic || hi - lo < std::f64::consts::TAU;
        if lo.is_finite() && hi.is_finite() && representable {
            joint = joint.limits(axis, [lo, hi]);
        }
    }
    match actuation {
        Actuation::Motor(gains) => {
            joint = joint
                .motor_model(axis, MotorModel::ForceBased)
                .set_motor(
                    axis,
                    rapier_position(spec.kind, q),
                    qd,
                    gains.stiffness,
                    gains.damping,
                )
                .motor_max_force(axis, gains.max_effort);
        }
        // Viscous pivot friction: a motor with no spring and a zero target velocity.
        Actuation::Free { damping } if damping > 0.0 => {
            joint = joint
                .motor_model(axis, MotorModel::ForceBased)
                .set_motor(axis, 0.0, 0.0, 0.0, damping);
        }
        _ => {}
    }
    (joint.build(), axis)
}

/// For each joint, the links it carries (its child and all below), sorted.
fn subtrees(model: &UrdfModel) -> Vec<Vec<usize>> {
    (0..model.joints.len())
        .map(|j| {
            let mut links = Vec::new();
            let mut stack = vec![model.joints[j].child];
            while let Some(l) = stack.pop() {
                links.push(l);
                stack.extend(
                    model.links[l]
                        .child_joints
                        .iter()
                        .map(|&c| model.joints[c].child),
                );
            }
            links.sort_unstable();
            links
        })
        .collect()
}

/// The velocity of `body` at world point `point` and its angular velocity.
fn rigid_velocity(body: &rapier3d_f64::dynamics::RigidBody, point: Vec3) -> (Vec3, Vec3) {
    let angular = body.angvel();
    (
        body.linvel() + angular.cross(point - body.center_of_mass()),
        angular,
    )
}

/// A target as rapier's joint measures it: angles within one turn.
fn rapier_position(kind: JointKind, q: f64) -> f64 {
    if kind.is_angular() {
        wrap_angle(q)
    } else {
        q
    }
}

/// An angle folded into [−π, π).
fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}
