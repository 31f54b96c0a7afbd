//! Forward kinematics of the URDF tree: from joint positions and velocities to every link's
//! world pose, the velocity of its frame origin and its angular velocity; and back, a joint's
//! position and velocity measured from the motions of its two links.
//!
//! A joint moves its child link frame relative to the joint frame (the parent link frame
//! times `<origin>`): a rotation by `q` about the axis through the joint frame origin, or a
//! translation by `q` along the axis. Velocities compose outward from the root:
//! ω_child = ω_parent + axis·q̇ (angular joints), v_child = v_parent + ω_parent × (p_child −
//! p_parent) + axis·q̇ (prismatic joints); a rotation leaves the child origin on the joint
//! origin, so it adds no linear term. Mimic joints take q = multiplier·q_leader + offset and
//! q̇ = multiplier·q̇_leader ([`UrdfModel::apply_mimic`]).

use super::urdf::{JointKind, UrdfModel};
use parry3d_f64::math::{Pose, Rotation, Vector as Vec3};

/// Where a link is and how it moves, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkMotion {
    /// Pose of the link frame.
    pub pose: Pose,
    /// Velocity of the link frame origin, m/s.
    pub linear_velocity: Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vec3,
}

impl LinkMotion {
    /// A link at `pose`, not moving.
    pub fn at_rest(pose: Pose) -> Self {
        Self {
            pose,
            linear_velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
        }
    }

    /// Velocity of the material point of the link that is at world point `point`.
    pub fn velocity_at(&self, point: Vec3) -> Vec3 {
        self.linear_velocity + self.angular_velocity.cross(point - self.pose.translation)
    }
}

impl UrdfModel {
    /// The motion a joint adds at position `q` (rad or m), in the joint frame.
    pub fn joint_motion(&self, joint: usize, q: f64) -> Pose {
        let spec = &self.joints[joint];
        match spec.kind {
            JointKind::Fixed => Pose::IDENTITY,
            JointKind::Revolute | JointKind::Continuous => {
                Pose::from_rotation(Rotation::from_axis_angle(spec.axis, q))
            }
            JointKind::Prismatic => Pose::from_translation(spec.axis * q),
        }
    }

    /// Pose of the joint's child link frame in its parent link frame at position `q`.
    pub fn joint_transform(&self, joint: usize, q: f64) -> Pose {
        self.joints[joint].origin * self.joint_motion(joint, q)
    }

    /// Overwrites the position and velocity of every mimic joint from its leader's.
    pub fn apply_mimic(&self, positions: &mut [f64], velocities: &mut [f64]) {
        for &j in &self.mimic_order {
            let m = self.joints[j]
                .mimic
                .expect("mimic_order holds mimic joints");
            positions[j] = m.multiplier * positions[m.leader] + m.offset;
            velocities[j] = m.multiplier * velocities[m.leader];
        }
    }

    /// Every link's motion for the root link's motion `root` and the joint positions and
    /// velocities (indexed by joint; mimic joints are read as given, see
    /// [`UrdfModel::apply_mimic`]).
    pub fn forward_kinematics(
        &self,
        root: LinkMotion,
        positions: &[f64],
        velocities: &[f64],
    ) -> Vec<LinkMotion> {
        let mut motions = vec![root; self.links.len()];
        for &j in &self.joint_order {
            let spec = &self.joints[j];
            let parent = motions[spec.parent];
            motions[spec.child] = self.child_motion(j, &parent, positions[j], velocities[j]);
        }
        motions
    }

    /// The motion of joint `joint`'s child link, given its parent link's motion.
    pub fn child_motion(&self, joint: usize, parent: &LinkMotion, q: f64, qd: f64) -> LinkMotion {
        let spec = &self.joints[joint];
        let joint_frame = parent.pose * spec.origin;
        let pose = joint_frame * self.joint_motion(joint, q);
        let axis = joint_frame.rotation * spec.axis;
        let mut linear = parent.velocity_at(pose.translation);
        let mut angular = parent.angular_velocity;
        match spec.kind {
            JointKind::Fixed => {}
            JointKind::Revolute | JointKind::Continuous => angular += axis * qd,
            JointKind::Prismatic => linear += axis * qd,
        }
        LinkMotion {
            pose,
            linear_velocity: linear,
            angular_velocity: angular,
        }
    }

    /// The position of `joint` read from the poses of its parent and child links: the angle
    /// in (−π, π] for revolute and continuous joints, the displacement for prismatic ones.
    pub fn measure_joint(&self, joint: usize, parent: &Pose, child: &Pose) -> f64 {
        let spec = &self.joints[joint];
        let relative = (*parent * spec.origin).inverse() * *child;
        match spec.kind {
            JointKind::Fixed => 0.0,
            JointKind::Prismatic => relative.translation.dot(spec.axis),
            JointKind::Revolute | JointKind::Continuous => {
                let r = relative.rotation;
                let along = Vec3::new(r.x, r.y, r.z).dot(spec.axis);
                let angle = 2.0 * along.atan2(r.w);
                // 2·atan2 spans (−2π, 2π]: fold into one turn.
                if angle > std::f64::consts::PI {
                    angle - std::f64::consts::TAU
                } else if angle <= -std::f64::consts::PI {
                    angle + std::f64::consts::TAU
                } else {
                    angle
                }
            }
        }
    }

    /// The velocity of `joint` read from the motions of its parent and child links.
    pub fn measure_joint_velocity(
        &self,
        joint: usize,
        parent: &LinkMotion,
        child: &LinkMotion,
    ) -> f64 {
        let spec = &self.joints[joint];
        let axis = (parent.pose * spec.origin).rotation * spec.axis;
        match spec.kind {
            JointKind::Fixed => 0.0,
            JointKind::Prismatic => {
                (child.linear_velocity - parent.velocity_at(child.pose.translation)).dot(axis)
            }
            JointKind::Revolute | JointKind::Continuous => {
                (child.angular_velocity - parent.angular_velocity).dot(axis)
            }
        }
    }
}
