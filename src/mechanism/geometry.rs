//! Collision geometry of URDF links as parry shapes: `<box>`, `<cylinder>`, `<sphere>`,
//! `<capsule>` and `<mesh>` (STL, with `scale`).
//!
//! Every shape is a solid: a coupling may treat a point inside it as inside the material. That
//! is why a mesh must be a closed surface: it becomes an oriented triangle mesh whose inside
//! is known from its pseudo-normals, wound outward whatever the file's winding (a mirroring
//! `scale` such as `-1 1 1` turns it inside out; the signed volume puts it right).
//!
//! Parry's cylinder stands along its local y axis, URDF's along z: the returned local pose
//! carries the quarter turn that reconciles them, so callers never see the difference.

use parry3d_f64::math::{Pose, Rotation, Vector as Vec3};
use parry3d_f64::shape::{SharedShape, TriMeshFlags};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Which URDF primitive a collider came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeometryKind {
    /// `<box size>`.
    Box,
    /// `<cylinder radius length>`, axis along the local z of its origin.
    Cylinder,
    /// `<sphere radius>`.
    Sphere,
    /// `<capsule radius length>`, axis along local z.
    Capsule,
    /// `<mesh filename scale>`: a closed STL surface.
    Mesh,
}

/// A shape and where it sits relative to the URDF `<origin>` of its `<collision>`.
pub(crate) struct BuiltShape {
    pub shape: SharedShape,
    /// Pose of the parry shape frame in the collision origin frame (a quarter turn for
    /// cylinders, identity otherwise).
    pub correction: Pose,
    pub kind: GeometryKind,
}

/// Builds the parry shape of one URDF `<geometry>`; `mesh_dir` is where relative mesh paths
/// start (the URDF file's directory). Errors are plain messages; the caller names the element.
pub(crate) fn build_shape(
    geometry: &urdf_rs::Geometry,
    mesh_dir: &Path,
) -> Result<BuiltShape, String> {
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{what} must be positive, got {v}"))
        }
    };
    let identity = Pose::IDENTITY;
    Ok(match geometry {
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = size.0;
            BuiltShape {
                shape: SharedShape::cuboid(
                    positive("<box> size x", x)? / 2.0,
                    positive("<box> size y", y)? / 2.0,
                    positive("<box> size z", z)? / 2.0,
                ),
                correction: identity,
                kind: GeometryKind::Box,
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => BuiltShape {
            shape: SharedShape::cylinder(
                positive("<cylinder> length", *length)? / 2.0,
                positive("<cylinder> radius", *radius)?,
            ),
            // Parry's +y onto URDF's +z.
            correction: Pose::from_rotation(Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2)),
            kind: GeometryKind::Cylinder,
        },
        urdf_rs::Geometry::Sphere { radius } => BuiltShape {
            shape: SharedShape::ball(positive("<sphere> radius", *radius)?),
            correction: identity,
            kind: GeometryKind::Sphere,
        },
        urdf_rs::Geometry::Capsule { radius, length } => BuiltShape {
            shape: SharedShape::capsule_z(
                positive("<capsule> length", *length)? / 2.0,
                positive("<capsule> radius", *radius)?,
            ),
            correction: identity,
            kind: GeometryKind::Capsule,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let scale = scale.map(|s| s.0).unwrap_or([1.0, 1.0, 1.0]);
            for (axis, s) in ["x", "y", "z"].iter().zip(scale) {
                if !s.is_finite() || s == 0.0 {
                    return Err(format!(
                        "<mesh> scale {axis} must be finite and non-zero, got {s}"
                    ));
                }
            }
            let path = resolve_mesh_path(filename, mesh_dir)?;
            BuiltShape {
                shape: load_stl(&path, Vec3::from_array(scale))?,
                correction: identity,
                kind: GeometryKind::Mesh,
            }
        }
    })
}

/// A mesh `filename` as a path: relative names start at `mesh_dir`, `file://` is stripped.
fn resolve_mesh_path(filename: &str, mesh_dir: &Path) -> Result<PathBuf, String> {
    if filename.starts_with("package://") {
        return Err(format!(
            "mesh `{filename}`: package:// names need a ROS package path; give the path relative to the URDF file"
        ));
    }
    let name = filename.strip_prefix("file://").unwrap_or(filename);
    let path = Path::new(name);
    Ok(if path.is_absolute() {
        path.to_path_buf()
    } else {
        mesh_dir.join(path)
    })
}

/// Reads an STL file (ASCII or binary) into a solid, oriented triangle mesh scaled by `scale`.
pub fn load_stl(path: &Path, scale: Vec3) -> Result<SharedShape, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read mesh file {shown}: {e}"))?;
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
        .map_err(|e| format!("mesh file {shown} is not a readable STL: {e}"))?;
    // STL repeats a vertex in every facet; merge equal coordinates so edges can be paired.
    let mut index_of: HashMap<[u64; 3], u32> = HashMap::new();
    let mut vertices: Vec<Vec3> = Vec::new();
    let mut remap = Vec::with_capacity(mesh.vertices.len());
    for v in &mesh.vertices {
        let p = Vec3::new(v.0[0] as f64, v.0[1] as f64, v.0[2] as f64) * scale;
        let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let next = vertices.len() as u32;
        let k = *index_of.entry(key).or_insert_with(|| {
            vertices.push(p);
            next
        });
        remap.push(k);
    }
    let mut triangles: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .map(|f| f.vertices.map(|i| remap[i]))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0])
        .collect();
    if triangles.is_empty() {
        return Err(format!("mesh file {shown} has no triangles"));
    }
    check_closed(&triangles).map_err(|e| format!("mesh file {shown}: {e}"))?;
    let volume: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum();
    let (lo, hi) = vertices
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    // A closed surface folded flat: no inside for a solid.
    if volume.abs() <= 1e-9 * (hi - lo).length().powi(3) {
        return Err(format!("mesh file {shown} encloses no volume"));
    }
    if volume < 0.0 {
        for t in &mut triangles {
            t.swap(1, 2);
        }
    }
    let flags = TriMeshFlags::ORIENTED
        | TriMeshFlags::HALF_EDGE_TOPOLOGY
        | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
    SharedShape::trimesh_with_flags(vertices, triangles, flags)
        .map_err(|e| format!("mesh file {shown}: {e}"))
}

/// Every edge must be used once in each direction: a closed, consistently wound surface.
fn check_closed(triangles: &[[u32; 3]]) -> Result<(), String> {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &directed {
        let back = directed.get(&(b, a)).copied().unwrap_or(0);
        if count != 1 || back != 1 {
            return Err(format!(
                "not a closed surface with consistent winding (the edge between vertices {a} and {b} bounds {} triangle(s) one way and {back} the other); a collision mesh must be a solid",
                count
            ));
        }
    }
    Ok(())
}
