//! Reading a URDF file into a checked description of a mechanism: links with their mass
//! properties and collision shapes, joints (fixed, revolute, continuous, prismatic) with
//! origins, axes, limits and `<mimic>` couplings, arranged as one tree.
//!
//! urdf-rs parses the XML; everything a mechanism needs beyond well-formed XML is checked
//! here, and each failure names the file and the element: a joint whose parent or child link
//! is not defined, a link that is the child of two joints, joints that form a cycle, two
//! roots, a mesh file that cannot be read, a non-positive mass or inertia, an unsupported
//! joint type (floating, planar, spherical), a `<mimic>` of a joint that does not exist.
//!
//! A link with no `<inertial>` (mass and inertia all zero) is a massless frame: fine for the
//! root, for frames fixed to a moving link (a tip marker), and for links moved kinematically;
//! a link simulated dynamically must have mass, which [`super::Mechanism`] checks once the
//! drivers are known.

use super::error::MechanismError;
use super::geometry::{build_shape, GeometryKind};
use parry3d_f64::math::{Matrix, Pose, Rotation, SymmetricEigen3, Vector as Vec3};
use parry3d_f64::shape::SharedShape;
use std::collections::{HashMap, VecDeque};
use std::path::Path;

/// A URDF mechanism, checked: one tree of links and joints.
#[derive(Clone)]
pub struct UrdfModel {
    /// The `<robot name>`.
    pub name: String,
    /// Where it was read from (the file path, or a label for text), used in messages.
    pub source: String,
    /// The links, in file order.
    pub links: Vec<LinkSpec>,
    /// The joints, in file order.
    pub joints: Vec<JointSpec>,
    /// Index of the root link (the one link that is no joint's child).
    pub root: usize,
    /// Joint indices from the root outward: each joint after the joint of its parent link.
    pub joint_order: Vec<usize>,
    /// The mimic joints, each after its leader when the leader mimics too.
    pub mimic_order: Vec<usize>,
}

/// One `<link>`.
#[derive(Clone)]
pub struct LinkSpec {
    /// Its name.
    pub name: String,
    /// Its mass properties; `None` for a massless frame.
    pub inertial: Option<LinkInertial>,
    /// Its `<collision>` shapes.
    pub colliders: Vec<ColliderSpec>,
    /// The joint whose child it is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// The joints whose parent it is.
    pub child_joints: Vec<usize>,
}

/// Mass properties of a link, in the link frame.
#[derive(Clone, Copy, Debug)]
pub struct LinkInertial {
    /// Mass, kg (positive).
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub centre_of_mass: Vec3,
    /// Inertia tensor about the centre of mass, along the link frame axes, kg m² (positive
    /// definite).
    pub inertia: Matrix,
}

/// One `<collision>` of a link.
#[derive(Clone)]
pub struct ColliderSpec {
    /// `link/name` with the URDF collision name, or `link/collision<i>` without one.
    pub name: String,
    /// The solid shape (shared: handing it on copies no geometry).
    pub shape: SharedShape,
    /// Pose of the shape's own frame in the link frame.
    pub local_pose: Pose,
    /// Which URDF primitive it came from.
    pub kind: GeometryKind,
}

/// The joint types a mechanism supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid connection.
    Fixed,
    /// Rotation about the axis within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis within limits.
    Prismatic,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_movable(self) -> bool {
        self != JointKind::Fixed
    }

    /// Whether its position is an angle (revolute, continuous).
    pub fn is_angular(self) -> bool {
        matches!(self, JointKind::Revolute | JointKind::Continuous)
    }
}

/// One `<joint>`.
#[derive(Clone, Debug)]
pub struct JointSpec {
    /// Its name.
    pub name: String,
    /// Its type.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame (`<origin xyz rpy>`).
    pub origin: Pose,
    /// Unit axis in the joint frame (`<axis xyz>`, normalised).
    pub axis: Vec3,
    /// `[lower, upper]` for revolute and prismatic joints (rad or m; may be infinite in
    /// URDF 1.2 files that omit them).
    pub limits: Option<[f64; 2]>,
    /// `<limit effort>` when given, positive and finite (N m or N).
    pub effort: Option<f64>,
    /// The `<mimic>` coupling.
    pub mimic: Option<Mimic>,
}

/// A `<mimic>`: this joint's position is `multiplier · q_leader + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mimic {
    /// Index of the joint mimicked.
    pub leader: usize,
    /// Factor on the leader's position (default 1).
    pub multiplier: f64,
    /// Added position, rad or m (default 0).
    pub offset: f64,
}

/// `<origin xyz rpy>` as a pose: URDF's fixed-axis roll, pitch, yaw, R = Rz(y) Ry(p) Rx(r).
pub fn urdf_pose(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    let rotation = Rotation::from_rotation_z(rpy[2])
        * Rotation::from_rotation_y(rpy[1])
        * Rotation::from_rotation_x(rpy[0]);
    Pose::from_parts(Vec3::from_array(xyz), rotation)
}

impl UrdfModel {
    /// Reads and checks a URDF file; relative mesh paths start at the file's directory.
    pub fn load(path: &Path) -> Result<Self, MechanismError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| {
            MechanismError::urdf(&file, "", format!("cannot read the URDF file: {e}"))
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, &file, dir)
    }

    /// Checks URDF text; `source` names it in messages, relative mesh paths start at
    /// `mesh_dir`.
    pub fn parse(text: &str, source: &str, mesh_dir: &Path) -> Result<Self, MechanismError> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| MechanismError::urdf(source, "", format!("not a readable URDF: {e}")))?;
        Self::from_robot(&robot, source, mesh_dir)
    }

    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Checks a parsed robot.
    pub fn from_robot(
        robot: &urdf_rs::Robot,
        source: &str,
        mesh_dir: &Path,
    ) -> Result<Self, MechanismError> {
        let err = |element: String, message: String| MechanismError::urdf(source, element, message);

        let mut link_index: HashMap<&str, usize> = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for (i, link) in robot.links.iter().enumerate() {
            let element = format!("<link name=\"{}\">", link.name);
            if link_index.insert(link.name.as_str(), i).is_some() {
                return Err(err(element, "defined twice".into()));
            }
            let inertial = read_inertial(&link.inertial)
                .map_err(|(part, message)| err(format!("{element} {part}"), message))?;
            let mut colliders = Vec::with_capacity(link.collision.len());
            for (k, collision) in link.collision.iter().enumerate() {
                let label = match &collision.name {
                    Some(n) => format!("<collision name=\"{n}\">"),
                    None => format!("<collision> #{}", k + 1),
                };
                let built = build_shape(&collision.geometry, mesh_dir)
                    .map_err(|message| err(format!("{element} {label}"), message))?;
                let origin = urdf_pose(collision.origin.xyz.0, collision.origin.rpy.0);
                if !origin.is_finite() {
                    return Err(err(
                        format!("{element} {label} <origin>"),
                        "not finite".into(),
                    ));
                }
                colliders.push(ColliderSpec {
                    name: match &collision.name {
                        Some(n) => format!("{}/{n}", link.name),
                        None => format!("{}/collision{k}", link.name),
                    },
                    shape: built.shape,
                    local_pose: origin * built.correction,
                    kind: built.kind,
                });
            }
            links.push(LinkSpec {
                name: link.name.clone(),
                inertial,
                colliders,
                parent_joint: None,
                child_joints: Vec::new(),
            });
        }
        if links.is_empty() {
            return Err(err(
                format!("<robot name=\"{}\">", robot.name),
                "has no <link>".into(),
            ));
        }

        let mut joint_index: HashMap<&str, usize> = HashMap::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        for (i, joint) in robot.joints.iter().enumerate() {
            let element = format!("<joint name=\"{}\">", joint.name);
            if joint_index.insert(joint.name.as_str(), i).is_some() {
                return Err(err(element, "defined twice".into()));
            }
            let kind = match joint.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(err(
                        element,
                        format!(
                            "type `{}` is not supported (a mechanism joint is fixed, revolute, continuous or prismatic)",
                            format!("{other:?}").to_lowercase()
                        ),
                    ))
                }
            };
            let find = |role: &str, name: &str| {
                link_index.get(name).copied().ok_or_else(|| {
                    err(
                        format!("{element} <{role} link=\"{name}\">"),
                        format!("the {role} link `{name}` is not defined"),
                    )
                })
            };
            let parent = find("parent", &joint.parent.link)?;
            let child = find("child", &joint.child.link)?;
            if parent == child {
                return Err(err(
                    element,
                    format!(
                        "link `{}` is both its parent and its child",
                        joint.parent.link
                    ),
                ));
            }
            let origin = urdf_pose(joint.origin.xyz.0, joint.origin.rpy.0);
            if !origin.is_finite() {
                return Err(err(format!("{element} <origin>"), "not finite".into()));
            }
            let axis = Vec3::from_array(joint.axis.xyz.0);
            let length = axis.length();
            if kind.is_movable() && !(length.is_finite() && length > 0.0) {
                return Err(err(
                    format!("{element} <axis>"),
                    format!("the axis must be a non-zero vector, got {axis:?}"),
                ));
            }
            let axis = if length > 0.0 { axis / length } else { Vec3::X };
            let limits = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lower, upper) = (joint.limit.lower, joint.limit.upper);
                    if lower.is_nan() || upper.is_nan() || lower >= upper {
                        return Err(err(
                            format!("{element} <limit>"),
                            format!(
                                "a {} joint needs lower < upper, got lower = {lower}, upper = {upper} (a missing <limit> reads as 0 and 0; use a continuous joint for unlimited rotation)",
                                if kind == JointKind::Revolute { "revolute" } else { "prismatic" }
                            ),
                        ));
                    }
                    Some([lower, upper])
                }
                _ => None,
            };
            let effort = joint.limit.effort;
            let effort = (effort.is_finite() && effort > 0.0).then_some(effort);
            joints.push(JointSpec {
                name: joint.name.clone(),
                kind,
                parent,
                child,
                origin,
                axis,
                limits,
                effort,
                mimic: None,
            });
        }

        // The mimic couplings, once every joint name is known.
        for (i, joint) in robot.joints.iter().enumerate() {
            let Some(mimic) = &joint.mimic else { continue };
            let element = format!(
                "<joint name=\"{}\"> <mimic joint=\"{}\">",
                joint.name, mimic.joint
            );
            let leader = joint_index
                .get(mimic.joint.as_str())
                .copied()
                .ok_or_else(|| {
                    err(
                        element.clone(),
                        format!("mimics joint `{}`, which is not defined", mimic.joint),
                    )
                })?;
            if !joints[i].kind.is_movable() {
                return Err(err(element, "a fixed joint cannot mimic another".into()));
            }
            if leader == i {
                return Err(err(element, "a joint cannot mimic itself".into()));
            }
            if !joints[leader].kind.is_movable() {
                return Err(err(
                    element,
                    format!("mimics `{}`, a fixed joint", mimic.joint),
                ));
            }
            let multiplier = mimic.multiplier.unwrap_or(1.0);
            let offset = mimic.offset.unwrap_or(0.0);
            if !multiplier.is_finite() || !offset.is_finite() {
                return Err(err(element, "multiplier and offset must be finite".into()));
            }
            joints[i].mimic = Some(Mimic {
                leader,
                multiplier,
                offset,
            });
        }

        // One parent joint per link.
        for (j, joint) in joints.iter().enumerate() {
            let child = &mut links[joint.child];
            if let Some(first) = child.parent_joint {
                return Err(err(
                    format!("<joint name=\"{}\">", joint.name),
                    format!(
                        "link `{}` is already the child of joint `{}`; a mechanism is a tree (a closed loop needs a <mimic> instead)",
                        child.name, joints[first].name
                    ),
                ));
            }
            child.parent_joint = Some(j);
        }
        for (j, joint) in joints.iter().enumerate() {
            links[joint.parent].child_joints.push(j);
        }

        // Exactly one root, and every link reached from it.
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| links[l].parent_joint.is_none())
            .collect();
        let robot_element = format!("<robot name=\"{}\">", robot.name);
        if roots.len() > 1 {
            let names: Vec<String> = roots
                .iter()
                .map(|&l| format!("`{}`", links[l].name))
                .collect();
            return Err(err(
                robot_element,
                format!(
                    "two roots: links {} are no joint's child; a mechanism has one root link (join the others to it)",
                    names.join(", ")
                ),
            ));
        }
        let mut joint_order = Vec::with_capacity(joints.len());
        let mut reached = vec![false; links.len()];
        if let Some(&root) = roots.first() {
            reached[root] = true;
            let mut queue = VecDeque::from([root]);
            while let Some(l) = queue.pop_front() {
                for &j in &links[l].child_joints {
                    joint_order.push(j);
                    reached[joints[j].child] = true;
                    queue.push_back(joints[j].child);
                }
            }
        }
        if let Some(stray) = (0..links.len()).find(|&l| !reached[l]) {
            // Every unreached link has a parent joint: walking up must come round in a cycle.
            let mut seen = vec![false; links.len()];
            let mut l = stray;
            while !seen[l] {
                seen[l] = true;
                l = joints[links[l].parent_joint.expect("unreached links have parents")].parent;
            }
            let mut cycle = Vec::new();
            let start = l;
            loop {
                let j = links[l].parent_joint.expect("cycle links have parents");
                cycle.push(format!("`{}`", joints[j].name));
                l = joints[j].parent;
                if l == start {
                    break;
                }
            }
            cycle.reverse();
            let first = links[start].parent_joint.expect("cycle links have parents");
            return Err(err(
                format!("<joint name=\"{}\">", joints[first].name),
                format!(
                    "joints {} form a cycle; a mechanism is a tree{}",
                    cycle.join(" → "),
                    if roots.is_empty() {
                        " and needs a root link"
                    } else {
                        ""
                    }
                ),
            ));
        }
        let root = roots[0];

        let mimic_order = order_mimics(&joints).map_err(|(j, chain)| {
            err(
                format!("<joint name=\"{}\"> <mimic>", joints[j].name),
                format!("mimic joints {chain} mimic each other in a circle"),
            )
        })?;

        Ok(Self {
            name: robot.name.clone(),
            source: source.to_string(),
            links,
            joints,
            root,
            joint_order,
            mimic_order,
        })
    }
}

/// The mass properties of a link; `None` when all zero (a massless frame). The error names
/// the sub-element at fault.
fn read_inertial(inertial: &urdf_rs::Inertial) -> Result<Option<LinkInertial>, (String, String)> {
    let mass = inertial.mass.value;
    let i = &inertial.inertia;
    let tensor = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    if !mass.is_finite() || tensor.iter().any(|v| !v.is_finite()) {
        return Err((
            "<inertial>".into(),
            "mass and inertia must be finite".into(),
        ));
    }
    if mass < 0.0 {
        return Err((
            "<inertial> <mass>".into(),
            format!("the mass must be positive, got {mass} kg"),
        ));
    }
    if mass == 0.0 {
        if tensor.iter().all(|&v| v == 0.0) {
            return Ok(None);
        }
        return Err((
            "<inertial> <mass>".into(),
            "the mass is 0 but the inertia is not: a body with inertia needs a positive mass"
                .into(),
        ));
    }
    let local = Matrix::from_cols_array(&[
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    ]);
    let frame = urdf_pose(inertial.origin.xyz.0, inertial.origin.rpy.0);
    let r = Matrix::from_quat(frame.rotation);
    let inertia = r * local * r.transpose();
    let moments = SymmetricEigen3::new(inertia).eigenvalues;
    if !(moments.x > 0.0 && moments.y > 0.0 && moments.z > 0.0) {
        return Err((
            "<inertial> <inertia>".into(),
            format!(
                "the inertia must be positive definite, its principal moments are {:.6e}, {:.6e}, {:.6e} kg m²",
                moments.x, moments.y, moments.z
            ),
        ));
    }
    Ok(Some(LinkInertial {
        mass,
        centre_of_mass: frame.translation,
        inertia,
    }))
}

/// Mimic joints ordered so each comes after a mimicking leader; on a circle, one joint on it
/// and the chain as text.
fn order_mimics(joints: &[JointSpec]) -> Result<Vec<usize>, (usize, String)> {
    let mut order = Vec::new();
    // 0 unvisited, 1 on the current path, 2 placed
    let mut state = vec![0u8; joints.len()];
    for start in 0..joints.len() {
        if joints[start].mimic.is_none() || state[start] == 2 {
            continue;
        }
        let mut path = Vec::new();
        let mut j = start;
        loop {
            match state[j] {
                2 => break,
                1 => {
                    let from = path.iter().position(|&p| p == j).unwrap_or(0);
                    let names: Vec<String> = path[from..]
                        .iter()
                        .chain(std::iter::once(&j))
                        .map(|&p| format!("`{}`", joints[p].name))
                        .collect();
                    return Err((j, names.join(" → ")));
                }
                _ => {}
            }
            match joints[j].mimic {
                Some(m) => {
                    state[j] = 1;
                    path.push(j);
                    j = m.leader;
                }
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
