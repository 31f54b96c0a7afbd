//! Walls of a scenario: planes, box containers and parry shapes (cuboid, cylinder, convex
//! mesh, triangle mesh) with their poses and motions; their checks and how they are built.

use super::validate::{increasing, unknown_material};
use crate::dem::material::MaterialTable;
use crate::dem::walls::Wall;
use crate::dem::{vec3, Vec3};
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Cylinder, TriMesh, TriMeshFlags};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A wall.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum WallSpec {
    /// Infinite plane through `point`, particles on the side of `normal`.
    Plane {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// A point of the plane.
        point: [f64; 3],
        /// Normal towards the particles.
        normal: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
    },
    /// Six inward planes bounding an axis-aligned box (named name.xmin … name.zmax).
    BoxContainer {
        /// Name prefix.
        name: String,
        /// Material name.
        material: String,
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
    /// A solid cuboid.
    Cuboid {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Centre.
        center: [f64; 3],
        /// Half extents along the local axes.
        half_extents: [f64; 3],
        /// Orientation as a rotation vector (axis × angle in radians).
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity of the centre, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity about the centre, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// A solid cylinder; its axis is the local y axis.
    Cylinder {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Centre.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Half of the height, m.
        half_height: f64,
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// The convex hull of a set of points.
    ConvexMesh {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Points, in the wall frame.
        points: Vec<[f64; 3]>,
        /// Frame origin.
        #[serde(default)]
        center: [f64; 3],
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
    /// A triangle mesh.
    TriangleMesh {
        /// Name in reports.
        name: String,
        /// Material name.
        material: String,
        /// Vertices, in the wall frame.
        vertices: Vec<[f64; 3]>,
        /// Triangles as vertex indices (counter-clockwise seen from outside).
        triangles: Vec<[u32; 3]>,
        /// A closed, outward-oriented mesh: spheres whose centre got inside are pushed out.
        #[serde(default)]
        solid: bool,
        /// Frame origin.
        #[serde(default)]
        center: [f64; 3],
        /// Orientation as a rotation vector.
        #[serde(default)]
        rotation: [f64; 3],
        /// Velocity, m/s.
        velocity: Option<[f64; 3]>,
        /// Angular velocity, rad/s.
        angular_velocity: Option<[f64; 3]>,
    },
}

impl WallSpec {
    /// Checks wall `k` against the material `table`; `err(key, message)` words an error.
    pub(super) fn validate(
        &self,
        k: usize,
        table: &MaterialTable,
        err: &dyn Fn(&str, &str) -> String,
    ) -> Result<(), String> {
        let material = match self {
            WallSpec::Plane {
                material, normal, ..
            } => {
                if vec3(*normal).length() == 0.0 {
                    return Err(err(
                        &format!("wall[{k}].normal"),
                        "expected a non-zero vector",
                    ));
                }
                material
            }
            WallSpec::BoxContainer {
                material, min, max, ..
            } => {
                if !increasing(*min, *max) {
                    return Err(err(
                        &format!("wall[{k}].max"),
                        &format!("found {max:?}, expected each coordinate > min {min:?}"),
                    ));
                }
                material
            }
            WallSpec::Cuboid {
                material,
                half_extents,
                ..
            } => {
                if !half_extents.iter().all(|h| h.is_finite() && *h > 0.0) {
                    return Err(err(
                        &format!("wall[{k}].half_extents"),
                        &format!("found {half_extents:?}, expected each > 0 (m)"),
                    ));
                }
                material
            }
            WallSpec::Cylinder {
                material,
                radius,
                half_height,
                ..
            } => {
                if !(*radius > 0.0 && *half_height > 0.0) {
                    return Err(err(
                        &format!("wall[{k}].radius"),
                        "expected radius > 0 and half_height > 0 (m)",
                    ));
                }
                material
            }
            WallSpec::ConvexMesh { material, .. } | WallSpec::TriangleMesh { material, .. } => {
                material
            }
        };
        if table.index_of(material).is_none() {
            return Err(err(
                &format!("wall[{k}].material"),
                &unknown_material(material, table),
            ));
        }
        Ok(())
    }
}

fn pose_of(center: [f64; 3], rotation: [f64; 3]) -> Pose {
    Pose::from_parts(vec3(center), Rotation::from_scaled_axis(vec3(rotation)))
}

pub(super) fn build_wall(
    w: &WallSpec,
    table: &MaterialTable,
    out: &mut Vec<Wall>,
) -> Result<(), String> {
    let mat = |name: &str| table.index_of(name).expect("validated");
    let moving = |wall: Wall, v: &Option<[f64; 3]>, w: &Option<[f64; 3]>| {
        wall.with_velocity(
            v.map(vec3).unwrap_or(Vec3::ZERO),
            w.map(vec3).unwrap_or(Vec3::ZERO),
        )
    };
    match w {
        WallSpec::Plane {
            name,
            material,
            point,
            normal,
            velocity,
        } => {
            out.push(moving(
                Wall::plane(name, mat(material), vec3(*point), vec3(*normal)),
                velocity,
                &None,
            ));
        }
        WallSpec::BoxContainer {
            name,
            material,
            min,
            max,
        } => {
            let (lo, hi) = (vec3(*min), vec3(*max));
            let m = mat(material);
            out.push(Wall::plane(&format!("{name}.xmin"), m, lo, Vec3::X));
            out.push(Wall::plane(&format!("{name}.xmax"), m, hi, -Vec3::X));
            out.push(Wall::plane(&format!("{name}.ymin"), m, lo, Vec3::Y));
            out.push(Wall::plane(&format!("{name}.ymax"), m, hi, -Vec3::Y));
            out.push(Wall::plane(&format!("{name}.zmin"), m, lo, Vec3::Z));
            out.push(Wall::plane(&format!("{name}.zmax"), m, hi, -Vec3::Z));
        }
        WallSpec::Cuboid {
            name,
            material,
            center,
            half_extents,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let shape = Arc::new(Cuboid::new(vec3(*half_extents)));
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    shape,
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::Cylinder {
            name,
            material,
            center,
            radius,
            half_height,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let shape = Arc::new(Cylinder::new(*half_height, *radius));
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    shape,
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::ConvexMesh {
            name,
            material,
            points,
            center,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let pts: Vec<Vec3> = points.iter().copied().map(vec3).collect();
            let shape = ConvexPolyhedron::from_convex_hull(&pts)
                .ok_or_else(|| format!("wall '{name}': key 'points': the points span no volume"))?;
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    Arc::new(shape),
                    true,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
        WallSpec::TriangleMesh {
            name,
            material,
            vertices,
            triangles,
            solid,
            center,
            rotation,
            velocity,
            angular_velocity,
        } => {
            let nv = vertices.len() as u32;
            if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i >= nv)) {
                return Err(format!(
                    "wall '{name}': key 'triangles': {t:?} names a vertex beyond the {nv} given"
                ));
            }
            let verts: Vec<Vec3> = vertices.iter().copied().map(vec3).collect();
            let flags = if *solid {
                TriMeshFlags::ORIENTED
            } else {
                TriMeshFlags::empty()
            };
            let shape = TriMesh::with_flags(verts, triangles.clone(), flags)
                .map_err(|e| format!("wall '{name}': invalid triangle mesh: {e:?}"))?;
            out.push(moving(
                Wall::shape(
                    name,
                    mat(material),
                    Arc::new(shape),
                    *solid,
                    pose_of(*center, *rotation),
                ),
                velocity,
                angular_velocity,
            ));
        }
    }
    Ok(())
}
