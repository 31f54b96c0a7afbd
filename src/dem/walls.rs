//! Walls: infinite planes and any parry shape (cuboid, cylinder, convex mesh, triangle mesh),
//! each with a pose and a linear and angular velocity, so a moving mechanism part can be one.
//! The force and torque the particles exert on each wall are accumulated every step.
//!
//! A wall moves in one of two ways. By default it advances by its velocity each step. An
//! outside driver (a mechanism link, a servo) instead prescribes the wall's pose after the
//! next step with [`Wall::prescribe_next`]: the step places the wall exactly there, with the
//! velocities given (the contacts of that step see them), and the driver reads the load the
//! particles put on it after the step ([`Wall::force`], [`Wall::torque_about`]). A step
//! without a prescription advances the wall by its velocity.
//!
//! Sphere–wall contacts are found through a per-wall candidate list refreshed together with
//! the neighbour list (same skin), so a step costs one point query per nearby particle.

use super::contact::ContactHistory;
use super::particles::Particles;
use super::Vec3;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::Shape;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::sync::Arc;

/// The geometry of a wall, in its own frame.
#[derive(Clone)]
pub enum WallGeometry {
    /// Half-space boundary through the frame origin; particles live on the side `normal`
    /// (local frame) points to.
    Plane {
        /// Outward normal in the wall frame.
        normal: Vec3,
    },
    /// A parry shape. With `solid`, a sphere whose centre got inside is pushed out through
    /// the nearest face; otherwise the shape is a surface touched from either side.
    Shape {
        /// The shape.
        shape: Arc<dyn Shape>,
        /// Whether the inside is solid.
        solid: bool,
    },
}

/// A sphere–wall contact point.
#[derive(Clone, Copy, Debug)]
pub struct WallHit {
    /// Unit normal from the sphere centre towards the wall.
    pub normal: Vec3,
    /// Overlap (negative: a gap).
    pub overlap: f64,
    /// The nearest point of the wall surface.
    pub point: Vec3,
}

/// One wall.
#[derive(Clone)]
pub struct Wall {
    /// Name used in reports.
    pub name: String,
    /// Material index.
    pub material: u16,
    /// Geometry in the wall frame.
    pub geometry: WallGeometry,
    /// Current pose of the wall frame.
    pub pose: Pose,
    /// Velocity of the frame origin, m/s.
    pub linear_velocity: Vec3,
    /// Angular velocity about the frame origin, rad/s.
    pub angular_velocity: Vec3,
    /// Force the particles exert on the wall in the last step, N.
    pub force: Vec3,
    /// Torque the particles exert on the wall about its frame origin in the last step, N m.
    pub torque: Vec3,
    /// Bound on how far any wall point near the particles moved since the last list refresh.
    pub(crate) moved: f64,
    /// Distance from the frame origin within which particle contacts can occur (for the
    /// rotation part of `moved`).
    pub(crate) extent: f64,
    /// A plane's normal in world coordinates, refreshed whenever the pose changes.
    plane_normal: Vec3,
    /// Where an outside driver puts the wall at the next step, with its velocities.
    next: Option<(Pose, Vec3, Vec3)>,
}

impl Wall {
    /// An infinite plane through `point` with unit outward `normal` (towards the particles).
    pub fn plane(name: &str, material: u16, point: Vec3, normal: Vec3) -> Self {
        let n = normal.normalize();
        // Frame: origin at `point`, local +Z along the normal.
        let rotation = Rotation::from_rotation_arc(Vec3::Z, n);
        Self::new(
            name,
            material,
            WallGeometry::Plane { normal: Vec3::Z },
            Pose::from_parts(point, rotation),
        )
    }

    /// A parry shape at `pose`.
    pub fn shape(
        name: &str,
        material: u16,
        shape: Arc<dyn Shape>,
        solid: bool,
        pose: Pose,
    ) -> Self {
        Self::new(name, material, WallGeometry::Shape { shape, solid }, pose)
    }

    fn new(name: &str, material: u16, geometry: WallGeometry, pose: Pose) -> Self {
        let extent = match &geometry {
            WallGeometry::Plane { .. } => 0.0,
            WallGeometry::Shape { shape, .. } => {
                let aabb = shape.compute_local_aabb();
                aabb.mins.length().max(aabb.maxs.length())
            }
        };
        Self {
            name: name.to_string(),
            material,
            geometry,
            pose,
            linear_velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            force: Vec3::ZERO,
            torque: Vec3::ZERO,
            moved: 0.0,
            extent,
            plane_normal: Vec3::Z,
            next: None,
        }
        .with_pose_refreshed()
    }

    fn with_pose_refreshed(mut self) -> Self {
        self.refresh_pose();
        self
    }

    fn refresh_pose(&mut self) {
        if let WallGeometry::Plane { normal } = &self.geometry {
            self.plane_normal = self.pose.rotation * *normal;
        }
    }

    /// Sets a constant linear and angular velocity (builder style).
    pub fn with_velocity(mut self, linear: Vec3, angular: Vec3) -> Self {
        self.linear_velocity = linear;
        self.angular_velocity = angular;
        self
    }

    /// Velocity of the wall material at world point `p`.
    #[inline]
    pub fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.linear_velocity + self.angular_velocity.cross(p - self.pose.translation)
    }

    /// Prescribes the wall's pose after the next step, and its linear velocity (of the frame
    /// origin) and angular velocity during that step: the step places it at `pose` exactly.
    /// The velocities should be those of the motion from the current pose to `pose` (the
    /// contacts use them); they stay the wall's until changed.
    pub fn prescribe_next(&mut self, pose: Pose, linear: Vec3, angular: Vec3) {
        self.next = Some((pose, linear, angular));
    }

    /// Torque the particles exerted on the wall in the last step about the point `point`
    /// (a link's centre of mass, say), N m; [`Wall::torque`] is about the frame origin.
    pub fn torque_about(&self, point: Vec3) -> Vec3 {
        self.torque + (self.pose.translation - point).cross(self.force)
    }

    /// Moves the wall over one step of `dt`: to the pose an outside driver prescribed for
    /// it, else by its velocity.
    pub fn advance(&mut self, dt: f64) {
        if let Some((pose, linear, angular)) = self.next.take() {
            self.set_motion(pose, linear, angular);
            return;
        }
        let lin = self.linear_velocity.length();
        let ang = self.angular_velocity.length();
        if lin == 0.0 && ang == 0.0 {
            return;
        }
        self.pose.translation += self.linear_velocity * dt;
        if ang > 0.0 {
            let turn = Rotation::from_scaled_axis(self.angular_velocity * dt);
            self.pose.rotation = (turn * self.pose.rotation).normalize();
            self.refresh_pose();
        }
        self.moved += (lin + ang * self.extent) * dt;
    }

    /// Places the wall at `pose` with the given velocities (a mechanism driving it).
    pub fn set_motion(&mut self, pose: Pose, linear: Vec3, angular: Vec3) {
        let shift = (pose.translation - self.pose.translation).length();
        let turn = (pose.rotation * self.pose.rotation.inverse())
            .to_scaled_axis()
            .length();
        self.moved += shift + turn * self.extent;
        self.pose = pose;
        self.linear_velocity = linear;
        self.angular_velocity = angular;
        self.refresh_pose();
    }

    /// The contact of a sphere (centre `c`, radius `r`) with this wall, if the gap is at
    /// most `reach`.
    #[inline]
    pub fn hit(&self, c: Vec3, r: f64, reach: f64) -> Option<WallHit> {
        match &self.geometry {
            WallGeometry::Plane { .. } => {
                let n = self.plane_normal;
                let d = (c - self.pose.translation).dot(n);
                if d - r > reach {
                    return None;
                }
                Some(WallHit {
                    normal: -n,
                    overlap: r - d,
                    point: c - n * d,
                })
            }
            WallGeometry::Shape { shape, solid } => {
                let proj = shape.project_point(&self.pose, c, false);
                let delta = proj.point - c;
                let dist = delta.length();
                if dist == 0.0 {
                    return None;
                }
                if proj.is_inside && *solid {
                    Some(WallHit {
                        normal: -delta / dist,
                        overlap: r + dist,
                        point: proj.point,
                    })
                } else {
                    if dist - r > reach {
                        return None;
                    }
                    Some(WallHit {
                        normal: delta / dist,
                        overlap: r - dist,
                        point: proj.point,
                    })
                }
            }
        }
    }

    /// Cheap rejection before [`Wall::hit`] during list refresh.
    fn may_touch(&self, c: Vec3, r: f64, reach: f64, aabb: &Option<(Vec3, Vec3)>) -> bool {
        match aabb {
            None => true,
            Some((lo, hi)) => {
                let m = r + reach;
                c.x >= lo.x - m
                    && c.y >= lo.y - m
                    && c.z >= lo.z - m
                    && c.x <= hi.x + m
                    && c.y <= hi.y + m
                    && c.z <= hi.z + m
            }
        }
    }

    /// A bound on the speed of any point of the wall: its frame's speed and its turning at
    /// the farthest point of its shape from the frame's origin, m/s.
    pub fn speed_bound(&self) -> f64 {
        self.linear_velocity.length() + self.angular_velocity.length() * self.extent
    }

    /// The wall's bounding box in world coordinates at its current pose (lower and upper
    /// corner); none for a plane.
    pub fn world_aabb(&self) -> Option<(Vec3, Vec3)> {
        match &self.geometry {
            WallGeometry::Plane { .. } => None,
            WallGeometry::Shape { shape, .. } => {
                let aabb = shape.compute_aabb(&self.pose);
                Some((aabb.mins, aabb.maxs))
            }
        }
    }
}

/// Force and torques of one sphere–wall contact in the last step.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallContactLoad {
    /// Force on the particle.
    pub force: Vec3,
    /// Torque on the particle about its centre.
    pub torque: Vec3,
    /// Torque on the wall about its frame origin.
    pub wall_torque: Vec3,
}

/// Candidate sphere–wall pairs, sorted by particle index, with their history and loads.
#[derive(Clone, Default)]
pub struct WallContacts {
    /// (particle index, wall index) of each candidate.
    pub entries: Vec<(u32, u16)>,
    /// Contact history of each candidate.
    pub history: Vec<ContactHistory>,
    /// Loads of each candidate in the last step.
    pub loads: Vec<WallContactLoad>,
    /// `offsets[p]..offsets[p + 1]` are particle p's candidates.
    pub offsets: Vec<u32>,
}

impl WallContacts {
    /// Histories worth keeping, keyed by (particle id, wall), before particles are reordered.
    pub fn take_history(&mut self, ids: &[u32]) -> FxHashMap<(u32, u16), ContactHistory> {
        let mut map = FxHashMap::default();
        for (k, &(p, w)) in self.entries.iter().enumerate() {
            let h = self.history[k];
            if !h.is_empty() {
                map.insert((ids[p as usize], w), h);
            }
        }
        map
    }

    /// Rebuilds the candidate list for particles within `reach` of a wall.
    pub fn rebuild(
        &mut self,
        particles: &Particles,
        walls: &mut [Wall],
        reach: f64,
        old: &FxHashMap<(u32, u16), ContactHistory>,
    ) {
        let aabbs: Vec<_> = walls.iter().map(|w| w.world_aabb()).collect();
        let n = particles.len();
        let walls_ref: &[Wall] = walls;
        let chunks: Vec<Vec<(u32, u16)>> = (0..n)
            .into_par_iter()
            .with_min_len(2048)
            .fold(Vec::new, |mut acc, p| {
                let c = particles.position[p];
                let r = particles.radius[p];
                for (w, wall) in walls_ref.iter().enumerate() {
                    if wall.may_touch(c, r, reach, &aabbs[w]) && wall.hit(c, r, reach).is_some() {
                        acc.push((p as u32, w as u16));
                    }
                }
                acc
            })
            .collect();
        // Folds run over contiguous ascending ranges, so concatenation keeps particle order.
        self.entries = chunks.concat();
        self.history = self
            .entries
            .iter()
            .map(|&(p, w)| {
                old.get(&(particles.id[p as usize], w))
                    .copied()
                    .unwrap_or_default()
            })
            .collect();
        self.loads = vec![WallContactLoad::default(); self.entries.len()];
        self.offsets = vec![0; n + 1];
        for &(p, _) in &self.entries {
            self.offsets[p as usize + 1] += 1;
        }
        for k in 0..n {
            self.offsets[k + 1] += self.offsets[k];
        }
        for wall in walls.iter_mut() {
            wall.moved = 0.0;
        }
    }
}

/// Sets each plane's rotation extent from the region the particles occupy, so that a
/// rotating plane's displacement bound covers every point a particle may touch.
pub fn update_plane_extents(walls: &mut [Wall], lo: Vec3, hi: Vec3) {
    for wall in walls.iter_mut() {
        if let WallGeometry::Plane { .. } = wall.geometry {
            let o = wall.pose.translation;
            let mut far: f64 = 0.0;
            for corner in 0..8 {
                let p = Vec3::new(
                    if corner & 1 == 0 { lo.x } else { hi.x },
                    if corner & 2 == 0 { lo.y } else { hi.y },
                    if corner & 4 == 0 { lo.z } else { hi.z },
                );
                far = far.max((p - o).length());
            }
            wall.extent = far;
        }
    }
}
