//! The coupling of a mechanism to the DEM: the one module that knows both. Every collision
//! shape of every link becomes a solid DEM wall (the same parry shape, shared, not copied);
//! each DEM step the mechanism is advanced first, every collider wall is prescribed the pose
//! and velocities its link has at the end of the step, and after the particle step the loads
//! the particles put on each link's walls are summed and handed back to the mechanism
//! ([`Mechanism::apply_load`]), where they act during its next step (a staggered coupling
//! with a lag of one step).
//!
//! The per-link loads of the last step are kept here as well, for the measures the planter
//! studies report: the draft (−x force on the whole machine), the vertical force, the moment
//! about any joint axis (a jaw's opening load, the rotor's drive torque).

use crate::dem::walls::{Wall, WallGeometry};
use crate::dem::world::World;
use crate::dem::Vec3;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::mechanism::urdf::JointKind;
use crate::mechanism::{Load, Mechanism};
use std::path::Path;

/// A mechanism stepped together with a DEM world, one wall per link collider.
pub struct PlanterCoupling {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// Index in `world.walls` of the wall of collider 0; collider k's wall follows.
    first_wall: usize,
    /// Per link: the particles' load on it in the last DEM step, torque about the link
    /// origin.
    loads: Vec<Load>,
}

impl PlanterCoupling {
    /// The walls of `mechanism`'s colliders at their present poses and velocities, of DEM
    /// material `material`, named `link/collider`. Add them to the world's walls in this
    /// order, starting at index `first_wall` of [`PlanterCoupling::new`].
    pub fn walls(mechanism: &Mechanism, material: u16) -> Vec<Wall> {
        mechanism
            .colliders()
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let m = mechanism.collider_motion(k);
                let name = format!("{}/{}", mechanism.link_name(c.link), c.name);
                // At rest until the first prescribed step: a wall with a velocity would drift
                // through any steps taken before the coupled ones (a bed's relaxation).
                Wall::shape(&name, material, c.shape.0.clone(), true, m.pose)
            })
            .collect()
    }

    /// Couples `mechanism` to the walls made by [`PlanterCoupling::walls`], which sit in the
    /// world from index `first_wall` on.
    pub fn new(mechanism: Mechanism, first_wall: usize) -> Self {
        let loads = vec![Load::default(); mechanism.link_count()];
        Self {
            mechanism,
            first_wall,
            loads,
        }
    }

    /// Index in the world's walls of collider `k`'s wall.
    pub fn wall_index(&self, k: usize) -> usize {
        self.first_wall + k
    }

    /// The indices in the world's walls of all the colliders' walls.
    pub fn wall_range(&self) -> std::ops::Range<usize> {
        self.first_wall..self.first_wall + self.mechanism.colliders().len()
    }

    /// Before a DEM step of `dt`: the mechanism steps to the end of it, and every collider
    /// wall is told where it will be then and how it moves on the way.
    pub fn before_step(&mut self, world: &mut World, dt: f64) {
        self.mechanism.step(dt);
        for k in 0..self.mechanism.colliders().len() {
            let m = self.mechanism.collider_motion(k);
            world.walls[self.first_wall + k].prescribe_next(
                m.pose,
                m.linear_velocity,
                m.angular_velocity,
            );
        }
    }

    /// After the DEM step: the particles' loads on each link (force, and torque about the
    /// link origin), summed over its collider walls in collider order, recorded and handed to
    /// the mechanism for its next step.
    pub fn after_step(&mut self, world: &World) {
        for load in &mut self.loads {
            *load = Load::default();
        }
        for (k, c) in self.mechanism.colliders().iter().enumerate() {
            let wall = &world.walls[self.first_wall + k];
            let origin = self.mechanism.link_motion(c.link).pose.translation;
            let load = &mut self.loads[c.link];
            load.force += wall.force;
            load.torque += wall.torque_about(origin);
        }
        for (link, load) in self.loads.iter().enumerate() {
            if load.force != Vec3::ZERO || load.torque != Vec3::ZERO {
                self.mechanism.apply_load(link, load.force, load.torque);
            }
        }
    }

    /// The particles' load on `link` in the last DEM step (torque about the link origin).
    pub fn link_load(&self, link: usize) -> Load {
        self.loads[link]
    }

    /// The particles' total force on the whole mechanism in the last DEM step, N.
    pub fn total_force(&self) -> Vec3 {
        self.loads.iter().map(|l| l.force).sum()
    }

    /// The draft: the particles' force on the mechanism against the travel (−x), N.
    pub fn draft(&self) -> f64 {
        -self.total_force().x
    }

    /// The moment about the axis of `joint` of the last DEM step's particle loads on every
    /// link the joint carries, N·m (for a prismatic joint the force along it, N): for a jaw
    /// hinge the opening load on the jaw (positive opens it), for the rotor the torque the
    /// soil asks of the drive (negative resists a positive turn).
    pub fn load_about_joint(&self, joint: usize) -> f64 {
        let model = self.mechanism.model();
        let spec = &model.joints[joint];
        let frame = self.mechanism.link_motion(spec.parent).pose * spec.origin;
        let axis = frame.rotation * spec.axis;
        let mut total = 0.0;
        for link in 0..model.links.len() {
            if !carried_by(model, link, joint) {
                continue;
            }
            let load = self.loads[link];
            total += match spec.kind {
                JointKind::Prismatic => load.force.dot(axis),
                JointKind::Fixed => 0.0,
                _ => {
                    let origin = self.mechanism.link_motion(link).pose.translation;
                    (load.torque + (origin - frame.translation).cross(load.force)).dot(axis)
                }
            };
        }
        total
    }

    /// Writes the mechanism's state and the loads of the last step.
    pub fn save(&self, out: &mut Encoder) {
        self.mechanism.save_state().save(out);
        let flat: Vec<[f64; 6]> = self
            .loads
            .iter()
            .map(|l| {
                [
                    l.force.x, l.force.y, l.force.z, l.torque.x, l.torque.y, l.torque.z,
                ]
            })
            .collect();
        flat.save(out);
    }

    /// Puts back what [`PlanterCoupling::save`] wrote.
    pub fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        let bytes: Vec<u8> = Persist::load(input)?;
        self.mechanism
            .restore_state(&bytes)
            .map_err(|e| e.to_string())?;
        let flat: Vec<[f64; 6]> = Persist::load(input)?;
        if flat.len() != self.loads.len() {
            return Err(format!(
                "the checkpoint holds loads of {} links, the mechanism has {}",
                flat.len(),
                self.loads.len()
            ));
        }
        for (load, f) in self.loads.iter_mut().zip(flat) {
            load.force = Vec3::new(f[0], f[1], f[2]);
            load.torque = Vec3::new(f[3], f[4], f[5]);
        }
        Ok(())
    }

    /// The surfaces of the mechanism's colliders, posed as they are now: the points, the
    /// triangles (indices into the points) and the link of each triangle.
    pub fn surfaces(&self) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<u32>) {
        let mut points = Vec::new();
        let mut triangles = Vec::new();
        let mut links = Vec::new();
        for (k, c) in self.mechanism.colliders().iter().enumerate() {
            let pose = self.mechanism.collider_motion(k).pose;
            let (vertices, faces) = surface_of(&*c.shape.0);
            let base = points.len() as u32;
            points.extend(vertices.into_iter().map(|v| pose * v));
            for f in faces {
                triangles.push([f[0] + base, f[1] + base, f[2] + base]);
                links.push(c.link as u32);
            }
        }
        (points, triangles, links)
    }

    /// Writes the mechanism's colliders, posed as they are now, as one ParaView file of
    /// triangles with the link index of each (`link` cell data).
    pub fn write_vtu(&self, path: &Path) -> Result<(), String> {
        let (points, triangles, links) = self.surfaces();
        crate::io::vtk::write_triangles_vtu(path, &points, &triangles, &links)
    }
}

/// Whether `joint` carries `link`: the joint's child is `link` or one of its ancestors.
fn carried_by(model: &crate::mechanism::UrdfModel, link: usize, joint: usize) -> bool {
    let mut at = link;
    while let Some(j) = model.links[at].parent_joint {
        if j == joint {
            return true;
        }
        at = model.joints[j].parent;
    }
    false
}

/// The surface of a collision shape as triangles in its own frame (round shapes faceted).
fn surface_of(shape: &dyn parry3d_f64::shape::Shape) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    use parry3d_f64::shape::TypedShape;
    match shape.as_typed_shape() {
        TypedShape::Cuboid(s) => s.to_trimesh(),
        TypedShape::Cylinder(s) => s.to_trimesh(24),
        TypedShape::Ball(s) => s.to_trimesh(12, 12),
        TypedShape::Capsule(s) => s.to_trimesh(12, 6),
        TypedShape::TriMesh(s) => (s.vertices().to_vec(), s.indices().to_vec()),
        TypedShape::ConvexPolyhedron(s) => s.to_trimesh(),
        _ => (Vec::new(), Vec::new()),
    }
}

/// The first particle (id, wall name, depth in m) whose centre lies inside a solid collider
/// wall of the coupling too deep, if one does: the check that no particle got through a
/// link's surface. A centre just inside is a deep contact, pushed back out through the face
/// it came in by; one past the wall's middle would be pushed out the other side. Too deep
/// is deeper than `allowed_depth_ratio` × its radius (the overlap the run permits beyond one
/// radius, as between particles) or than a quarter of the wall's thickness (its smallest
/// extent), whichever is less: half-way to the middle.
pub fn particle_inside_link(
    world: &World,
    coupling: &PlanterCoupling,
    allowed_depth_ratio: f64,
) -> Option<(u32, String, f64)> {
    let p = &world.particles;
    for (k, collider) in coupling.mechanism.colliders().iter().enumerate() {
        let wall = &world.walls[coupling.wall_index(k)];
        let WallGeometry::Shape { shape, .. } = &wall.geometry else {
            continue;
        };
        let local = collider.shape.compute_local_aabb();
        let size = local.maxs - local.mins;
        let quarter_thickness = 0.25 * size.x.min(size.y).min(size.z);
        let aabb = shape.compute_aabb(&wall.pose);
        for i in 0..p.len() {
            let c = p.position[i];
            if c.cmplt(aabb.mins).any() || c.cmpgt(aabb.maxs).any() {
                continue;
            }
            if !shape.contains_point(&wall.pose, c) {
                continue;
            }
            let depth = (shape.project_point(&wall.pose, c, false).point - c).length();
            if depth > quarter_thickness.min(allowed_depth_ratio * p.radius[i]) {
                return Some((p.id[i], wall.name.clone(), depth));
            }
        }
    }
    None
}

/// The first particle (stable id, wall name) among those `selected` by id that touches one
/// of `walls` (a sphere closer to its solid shape than its radius), if any.
pub fn particle_touching_link(
    particles: &crate::dem::particles::Particles,
    walls: &[Wall],
    selected: impl Fn(u32) -> bool,
) -> Option<(u32, String)> {
    for wall in walls {
        let WallGeometry::Shape { shape, .. } = &wall.geometry else {
            continue;
        };
        let aabb = shape.compute_aabb(&wall.pose);
        for k in 0..particles.len() {
            let (c, r) = (particles.position[k], particles.radius[k]);
            if !selected(particles.id[k]) || (c - c.clamp(aabb.mins, aabb.maxs)).length() > r {
                continue;
            }
            if shape.distance_to_point(&wall.pose, c, true) < r {
                return Some((particles.id[k], wall.name.clone()));
            }
        }
    }
    None
}
