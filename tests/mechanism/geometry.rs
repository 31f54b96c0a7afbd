//! Collision geometry: the planter's solid, thick jaws; meshes with scale and mirroring;
//! shapes handed to DEM walls as they are.

use crate::fixtures::*;
use dibble::dem::walls::Wall;
use dibble::mechanism::geometry::{load_stl, GeometryKind};
use parry3d_f64::math::Vector as Vec3;
use std::sync::Arc;

#[test]
fn planter_colliders_are_solid_and_thick_enough_not_to_be_tunnelled() {
    let planter = kinematic_planter();
    // Rotor: two discs and a shaft; each cup: four walls, and per jaw a plate and two cheeks.
    assert_eq!(planter.colliders().len(), 3 + 6 * (4 + 2 * 3));
    let model = planter.model();
    for c in planter.colliders() {
        let link = &model.links[c.link];
        let spec = link.colliders.iter().find(|s| s.name == c.name).unwrap();
        let aabb = c.shape.compute_local_aabb();
        let size = aabb.maxs - aabb.mins;
        let thinnest = size.x.min(size.y).min(size.z);
        assert!(thinnest >= 0.004 - 1e-9, "{} is {thinnest} m thin", c.name);
        if link.name.contains("jaw") {
            let expected = if c.name.ends_with("plate") {
                GeometryKind::Box
            } else {
                GeometryKind::Mesh
            };
            assert_eq!(spec.kind, expected, "{}", c.name);
        }
    }
}

#[test]
fn closed_jaws_form_a_wedge_pointing_down_to_the_tip() {
    let planter = kinematic_planter();
    let tip = planter.tip_position(0);
    // Just above the tip, between the jaws: inside the duckbill (no jaw material there, but
    // both plates within a few millimetres on either side).
    let inside = tip + Vec3::new(0.0, 0.0, 0.02);
    let jaws: Vec<usize> = (0..planter.colliders().len())
        .filter(|&k| {
            planter.colliders()[k].name.starts_with("cup0_jaw")
                && planter.colliders()[k].name.ends_with("plate")
        })
        .collect();
    assert_eq!(jaws.len(), 2);
    for &k in &jaws {
        let c = &planter.colliders()[k];
        let pose = planter.collider_motion(k).pose;
        let projection = c.shape.project_point(&pose, inside, false);
        assert!(
            !projection.is_inside,
            "{} holds the point between the jaws",
            c.name
        );
        let gap = (projection.point - inside).length();
        assert!(gap < 0.006, "{} is {gap} m from the wedge's inside", c.name);
    }
    // The plates meet at the tip: a point 3 mm below it is in no collider of the cup.
    let below = tip - Vec3::new(0.0, 0.0, 0.003);
    for (k, c) in planter.colliders().iter().enumerate() {
        if c.name.starts_with("cup0") {
            let pose = planter.collider_motion(k).pose;
            assert!(
                !c.shape.project_point(&pose, below, false).is_inside,
                "{}",
                c.name
            );
        }
    }
}

#[test]
fn mesh_cheeks_are_solid_whether_mirrored_or_not() {
    let planter = kinematic_planter();
    // The cheek is the triangle (0, 0), (∓0.03, 0), (∓0.03, −0.116) in x–z, 4 mm thick in y;
    // the rear jaw's is the front one's mesh mirrored by scale="-1 1 1".
    for (name, x) in [
        ("cup0_jaw_front/cheek_left", -0.02),
        ("cup0_jaw_rear/cheek_right", 0.02),
    ] {
        let k = planter
            .colliders()
            .iter()
            .position(|c| c.name == name)
            .unwrap();
        let c = &planter.colliders()[k];
        let pose = planter.collider_motion(k).pose;
        let inside = pose * Vec3::new(x, 0.0, -0.02);
        assert!(
            c.shape.project_point(&pose, inside, false).is_inside,
            "{name}: inside reads as outside"
        );
        let beside = pose * Vec3::new(x, 0.003, -0.02);
        assert!(
            !c.shape.project_point(&pose, beside, false).is_inside,
            "{name}"
        );
        let past_the_hypotenuse = pose * Vec3::new(x, 0.0, -0.1);
        assert!(
            !c.shape
                .project_point(&pose, past_the_hypotenuse, false)
                .is_inside,
            "{name}"
        );
    }
}

#[test]
fn mesh_scale_stretches_the_shape() {
    let path = root_dir().join("models/meshes/jaw-cheek.stl");
    let unit = load_stl(&path, Vec3::ONE).unwrap().compute_local_aabb();
    let scaled = load_stl(&path, Vec3::new(2.0, 1.0, 0.5))
        .unwrap()
        .compute_local_aabb();
    assert!(((scaled.maxs.x - scaled.mins.x) - 2.0 * (unit.maxs.x - unit.mins.x)).abs() < 1e-9);
    assert!(((scaled.maxs.z - scaled.mins.z) - 0.5 * (unit.maxs.z - unit.mins.z)).abs() < 1e-9);
    let mirrored = load_stl(&path, Vec3::new(-1.0, 1.0, 1.0))
        .unwrap()
        .compute_local_aabb();
    assert!((mirrored.maxs.x + unit.mins.x).abs() < 1e-12);
}

#[test]
fn collider_shapes_become_dem_walls_without_a_copy() {
    let planter = kinematic_planter();
    let model = planter.model();
    for (k, c) in planter.colliders().iter().enumerate() {
        let spec = model.links[c.link]
            .colliders
            .iter()
            .find(|s| s.name == c.name)
            .unwrap();
        // The same allocation as the model's: handing it on copies nothing.
        assert!(Arc::ptr_eq(&c.shape.0, &spec.shape.0));
        let shape: Arc<dyn parry3d_f64::shape::Shape> = c.shape.0.clone();
        let m = planter.collider_motion(k);
        let mut wall = Wall::shape(&c.name, 0, shape.clone(), true, m.pose);
        wall.prescribe_next(m.pose, m.linear_velocity, m.angular_velocity);
        assert!(
            matches!(&wall.geometry, dibble::dem::walls::WallGeometry::Shape { shape: s, .. } if Arc::ptr_eq(s, &shape))
        );
    }
}

#[test]
fn urdf_cylinders_stand_along_their_local_z() {
    let planter = kinematic_planter();
    let k = planter
        .colliders()
        .iter()
        .position(|c| c.name == "rotor/disc_left")
        .unwrap();
    let aabb = planter.colliders()[k]
        .shape
        .compute_aabb(&planter.collider_motion(k).pose);
    let size = aabb.maxs - aabb.mins;
    // The rotor disc (URDF cylinder rolled a quarter turn onto y) is thin across the travel.
    assert!((size.y - 0.008).abs() < 1e-6, "{size:?}");
    assert!(
        (size.x - 0.6).abs() < 1e-3 && (size.z - 0.6).abs() < 1e-3,
        "{size:?}"
    );
    assert!((aabb.mins.y - 0.056).abs() < 1e-6);
}
