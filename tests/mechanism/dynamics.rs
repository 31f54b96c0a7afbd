//! Rapier dynamics of driven and passive joints: a free physical pendulum's period, motor
//! deflection under a known load, loads on kinematic links recorded but not acting.

use crate::fixtures::*;
use dibble::mechanism::{BodyKind, Mechanism};
use parry3d_f64::math::Vector as Vec3;
use std::f64::consts::TAU;

/// Times at which the joint position crosses zero upwards, linearly interpolated.
fn upward_crossings(mechanism: &mut Mechanism, joint: usize, dt: f64, duration: f64) -> Vec<f64> {
    let mut crossings = Vec::new();
    let mut previous = mechanism.joint_position(joint);
    while mechanism.time() < duration {
        mechanism.step(dt);
        let q = mechanism.joint_position(joint);
        if previous < 0.0 && q >= 0.0 {
            crossings.push(mechanism.time() - dt * q / (q - previous));
        }
        previous = q;
    }
    crossings
}

#[test]
fn a_free_pendulum_swings_with_the_physical_pendulum_period() {
    let (mass, d, ic) = (1.0, 0.25, 0.002);
    let urdf = one_joint_urdf(
        "continuous",
        "<origin xyz=\"0 0 1\"/><axis xyz=\"0 1 0\"/>",
        &inertial(mass, [0.0, 0.0, -d], [ic, ic, ic]),
    );
    let config = config("[joints.pivot]\nmode = \"free\"\ninitial_deg = -3.0\n");
    let mut pendulum = Mechanism::from_model(model(&urdf).unwrap(), &config).unwrap();
    let arm = pendulum.link_index("arm").unwrap();
    assert_eq!(pendulum.link_kind(arm), BodyKind::Dynamic);
    let g = 9.81;
    let inertia = ic + mass * d * d;
    let analytic = TAU * (inertia / (mass * g * d)).sqrt();
    let crossings = upward_crossings(&mut pendulum, 0, 1e-3, 4.5 * analytic);
    assert!(crossings.len() >= 4, "{crossings:?}");
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        (measured / analytic - 1.0).abs() < 0.01,
        "period {measured} s against 2π√(I/(m g d)) = {analytic} s"
    );
    // The pivot holds: the bob's frame origin stays on the joint.
    let origin = pendulum.link_motion(arm).pose.translation;
    assert!(
        (origin - Vec3::new(0.0, 0.0, 1.0)).length() < 1e-6,
        "{origin:?}"
    );
}

#[test]
fn a_motor_joint_deflects_by_torque_over_stiffness() {
    let urdf = one_joint_urdf(
        "revolute",
        "<axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"50\" velocity=\"10\"/>",
        &inertial(0.2, [0.0, 0.0, -0.06], [2e-4, 2e-4, 5e-5]),
    );
    let (k, torque) = (20.0, 0.5);
    let config = config(&format!(
        "gravity_m_s2 = [0.0, 0.0, 0.0]\n[joints.pivot]\nmode = \"motor\"\nstiffness_nm_per_rad = {k}\ndamping_nms_per_rad = 0.5\n"
    ));
    let mut arm = Mechanism::from_model(model(&urdf).unwrap(), &config).unwrap();
    let link = arm.link_index("arm").unwrap();
    for _ in 0..2000 {
        arm.apply_load(link, Vec3::ZERO, Vec3::new(0.0, torque, 0.0));
        arm.step(1e-3);
    }
    let expected = torque / k;
    let q = arm.joint_position(0);
    assert!(
        (q / expected - 1.0).abs() < 0.02,
        "deflection {q} rad, torque/stiffness {expected} rad"
    );
    assert!((arm.load_about_joint(0) - torque).abs() < 1e-12);
}

#[test]
fn a_motor_jaw_of_the_planter_deflects_by_torque_over_stiffness() {
    let k = 40.0;
    let text = planter_toml(
        "motor",
        &format!("stiffness_nm_per_rad = {k}\ndamping_nms_per_rad = 0.2"),
        "",
    )
    .replace("speed_kmh = 1.25", "speed_kmh = 0.0");
    let mut planter = planter(&format!("gravity_m_s2 = [0.0, 0.0, 0.0]\n{text}"));
    let jaw = planter.link_index("cup0_jaw_front").unwrap();
    let joint = planter.joint_index("cup0_jaw_front").unwrap();
    let rear = planter.joint_index("cup0_jaw_rear").unwrap();
    assert_eq!(planter.link_kind(jaw), BodyKind::Dynamic);
    // The jaw axis is −y: a torque along it opens the jaw off its closed stop.
    let torque = 0.4;
    let axis = Vec3::new(0.0, -1.0, 0.0);
    // The force acts through the hinge (the link origin): it adds no moment about it.
    for _ in 0..3000 {
        planter.apply_load(jaw, Vec3::new(0.0, 0.0, -3.0), axis * torque);
        planter.step(1e-3);
    }
    let expected = torque / k;
    let q = planter.joint_position(joint);
    assert!(
        (q / expected - 1.0).abs() < 0.02,
        "deflection {q} rad, torque/stiffness {expected} rad"
    );
    assert!(
        planter.joint_position(rear).abs() < 1e-6,
        "the unloaded twin stays closed"
    );
    assert!((planter.load_about_joint(joint) - torque).abs() < 1e-9);
}

#[test]
fn loads_on_kinematic_links_are_recorded_and_do_not_act() {
    let mut planter = kinematic_planter();
    let mut twin = kinematic_planter();
    let cup = planter.link_index("cup0").unwrap();
    let rotor = planter.joint_index("rotor").unwrap();
    let force = Vec3::new(-20.0, 0.0, 35.0);
    for _ in 0..200 {
        planter.apply_load(cup, force, Vec3::ZERO);
        planter.apply_load(cup, force, Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(planter.pending_load(cup).force, force * 2.0);
        planter.step(1e-3);
        twin.step(1e-3);
    }
    assert_eq!(planter.last_load(cup).force, force * 2.0);
    assert_eq!(planter.last_load(cup).torque, Vec3::new(0.0, 1.0, 0.0));
    assert_eq!(planter.pending_load(cup).force, Vec3::ZERO);
    for l in 0..planter.link_count() {
        assert_eq!(
            planter.link_motion(l),
            twin.link_motion(l),
            "{}",
            planter.link_name(l)
        );
    }
    // The moment the recorded load asks of the rotor drive: r × F about the rotor axis (+y),
    // plus the torque, with r from the axis to the cup's frame origin.
    let r = planter.link_motion(cup).pose.translation
        - planter
            .link_motion(planter.link_index("rotor").unwrap())
            .pose
            .translation;
    let expected = r.cross(force * 2.0).y + 1.0;
    assert!((planter.load_about_joint(rotor) - expected).abs() < 1e-9);
}

#[test]
fn a_free_cup_hangs_along_gravity_its_pivot_acceleration_and_pivot_friction() {
    // Cup 2 swings free on its pivot (the mimic dropped), its jaws on their motors. Its
    // pivot circles the rotor axis at ω, and the pivot's viscous friction c drags it along
    // with the rotor (the joint turns at −ω relative to it). Hanging quasi-statically, it
    // leans by asin(a_x / |g − a|) towards g − a (a the pivot's centripetal acceleration)
    // plus c ω / (Σ m d |g − a|), Σ m d the static moment of the cup and its jaws about
    // the pivot.
    let c = 0.05;
    let text = planter_toml(
        "motor",
        "stiffness_nm_per_rad = 40.0\ndamping_nms_per_rad = 0.2",
        &format!("[joints.cup2_hanger]\nmode = \"free\"\ndamping_nms_per_rad = {c}\n"),
    );
    let mut planter = planter(&text);
    let cup = planter.link_index("cup2").unwrap();
    assert_eq!(planter.link_kind(cup), BodyKind::Dynamic);
    let start = planter.scheduled_motion(0.0);
    let pivot = start[cup].pose.translation;
    let static_moment: f64 = ["cup2", "cup2_jaw_front", "cup2_jaw_rear"]
        .iter()
        .map(|name| {
            let l = planter.link_index(name).unwrap();
            let inertial = planter.model().links[l].inertial.unwrap();
            let centre = start[l].pose * inertial.centre_of_mass;
            inertial.mass * (pivot.z - centre.z)
        })
        .sum();
    let (w, g) = (omega(), 9.81);
    let mut worst: f64 = 0.0;
    let mut largest: f64 = 0.0;
    while planter.time() < 4.0 {
        planter.step(1e-3);
        if planter.time() < 3.0 {
            continue;
        }
        let theta = w * planter.time() + TAU * 2.0 / 6.0;
        let a = Vec3::new(-w * w * R * theta.cos(), 0.0, w * w * R * theta.sin());
        let g_eff = (Vec3::new(0.0, 0.0, -g) - a).length();
        let expected = (a.x / g_eff).asin() + c * w / (static_moment * g_eff);
        let q = planter.link_motion(cup).pose.rotation;
        let tilt = 2.0 * q.y.atan2(q.w);
        worst = worst.max((tilt - expected).abs());
        largest = largest.max(tilt.abs());
    }
    assert!(
        worst < 0.005,
        "the cup leaves its quasi-static tilt by {worst} rad"
    );
    assert!(largest > 0.01, "it does lean ({largest} rad)");
}
