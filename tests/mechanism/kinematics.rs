//! Forward kinematics of the planter: the tip trochoid, upright cups, mimic jaws on the cam,
//! limits, and velocities against finite differences of poses.

use crate::fixtures::*;
use dibble::mechanism::{BodyKind, Mechanism, MechanismError};
use parry3d_f64::math::{Pose, Vector as Vec3};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Distance from the hanger pivot down to the closed tip, read from the URDF.
fn hang_length(planter: &Mechanism) -> f64 {
    let j = planter.joint_index("cup0_tip").unwrap();
    -planter.model().joints[j].origin.translation.z
}

#[test]
fn cup_tip_follows_the_trochoid_over_a_cycle() {
    let mut planter = kinematic_planter();
    let (v, w) = (speed(), omega());
    let z0 = AXIS_Z - hang_length(&planter);
    let dt = 1e-3;
    let period = TAU / w;
    let mut worst: f64 = 0.0;
    while planter.time() < period {
        planter.step(dt);
        let t = planter.time();
        for k in 0..6 {
            let theta = w * t + TAU * k as f64 / 6.0;
            let expected = Vec3::new(v * t + R * theta.cos(), 0.0, z0 - R * theta.sin());
            worst = worst.max((planter.tip_position(k) - expected).length());
        }
    }
    assert!(worst < 1e-4, "tips leave the trochoid by {worst} m");
    // Exact forward kinematics leaves only round-off.
    assert!(worst < 1e-9, "tips leave the trochoid by {worst} m");
    let rotor = planter.rotor_angle().unwrap();
    assert!((rotor - w * planter.time()).abs() < 1e-9);
}

#[test]
fn at_lambda_one_the_tip_stands_still_horizontally_at_the_bottom() {
    let mut planter = kinematic_planter();
    let tip = planter.tip_link(0);
    let bottom = FRAC_PI_2 / omega();
    let scheduled = planter.scheduled_motion(bottom)[tip];
    // At λ = 1 the lowest point is a cusp: the tip stands still there.
    assert!(
        scheduled.linear_velocity.length() < 1e-12,
        "{:?}",
        scheduled.linear_velocity
    );
    // The stepped bodies agree: the step velocity nearest the bottom is horizontally ~0.
    let dt = 1e-3;
    while planter.time() + dt / 2.0 < bottom {
        planter.step(dt);
    }
    let stepped = planter.link_motion(tip);
    assert!(
        stepped.linear_velocity.x.abs() < 1e-6,
        "{:?}",
        stepped.linear_velocity
    );
    // …and at λ = 1 the tip moves backwards in no part of the cycle.
    for i in 0..1000 {
        let t = i as f64 * TAU / omega() / 1000.0;
        assert!(planter.scheduled_motion(t)[tip].linear_velocity.x > -1e-12);
    }
}

#[test]
fn hanger_mimic_keeps_the_cups_upright_over_a_rotor_turn() {
    let mut planter = kinematic_planter();
    let cups: Vec<usize> = (0..6)
        .map(|k| planter.link_index(&format!("cup{k}")).unwrap())
        .collect();
    let rotor = planter.link_index("rotor").unwrap();
    let mut worst: f64 = 0.0;
    let mut turned: f64 = 0.0;
    while planter.rotor_angle().unwrap() < TAU {
        planter.step(2e-3);
        for &c in &cups {
            let m = planter.link_motion(c);
            worst = worst.max(rotation_angle(m.pose.rotation));
            assert!(m.angular_velocity.length() < 1e-9);
        }
        turned = turned.max(rotation_angle(planter.link_motion(rotor).pose.rotation));
    }
    assert!(worst < 1e-9, "a cup turned by {worst} rad");
    assert!(turned > 3.0, "the rotor itself turns");
}

/// Joint position in degrees.
fn joint_deg(planter: &Mechanism, name: &str) -> f64 {
    planter
        .joint_position(planter.joint_index(name).unwrap())
        .to_degrees()
}

#[test]
fn mimic_jaws_open_symmetrically_to_the_cam() {
    let mut planter = kinematic_planter();
    let cup = planter.link_index("cup0").unwrap();
    let front = planter.link_index("cup0_jaw_front").unwrap();
    let rear = planter.link_index("cup0_jaw_rear").unwrap();
    let cam = [
        [0.0, 0.0],
        [82.0, 0.0],
        [90.0, 13.0],
        [140.0, 13.0],
        [155.0, 0.0],
    ];
    let expected = |theta: f64| -> f64 {
        let a = theta.rem_euclid(360.0);
        for pair in cam.windows(2) {
            if a >= pair[0][0] && a < pair[1][0] {
                return pair[0][1]
                    + (pair[1][1] - pair[0][1]) * (a - pair[0][0]) / (pair[1][0] - pair[0][0]);
            }
        }
        0.0
    };
    let mut widest: f64 = 0.0;
    while planter.rotor_angle().unwrap() < TAU {
        planter.step(2e-3);
        let theta = planter.rotor_angle().unwrap().to_degrees();
        let opening = joint_deg(&planter, "cup0_jaw_front");
        assert!(
            (opening - expected(theta)).abs() < 1e-9,
            "at {theta}°: {opening}°"
        );
        assert!((joint_deg(&planter, "cup0_jaw_rear") + opening).abs() < 1e-12);
        // The two jaw tips, seen from the cup, are mirror images across its centre plane.
        let cup_pose = planter.link_motion(cup).pose;
        let tip_local = |link: usize, x: f64| {
            cup_pose.inverse() * (planter.link_motion(link).pose * Vec3::new(x, 0.0, -0.116))
        };
        let (a, b) = (tip_local(front, -0.03), tip_local(rear, 0.03));
        assert!(
            (a.x + b.x).abs() < 1e-12 && (a.z - b.z).abs() < 1e-12,
            "{a:?} {b:?}"
        );
        widest = widest.max(a.x - b.x);
        // Cup 3, half a turn behind, reads the cam 180° later.
        let opening3 = joint_deg(&planter, "cup3_jaw_front");
        assert!((opening3 - expected(theta + 180.0)).abs() < 1e-9);
    }
    // Closed, the inner faces meet; open 13° each, the tips stand ~50 mm apart.
    assert!(widest > 0.045 && widest < 0.06, "widest tip gap {widest} m");
}

#[test]
fn a_cam_beyond_the_jaw_limits_is_refused() {
    let text = planter_toml("kinematic", "", "")
        .replace("[90.0, 13.0], [140.0, 13.0]", "[90.0, 25.0], [140.0, 25.0]");
    let err = Mechanism::new(&config(&text), root_dir())
        .err()
        .expect("refused");
    let MechanismError::Config { field, message } = &err else {
        panic!("{err}")
    };
    assert_eq!(field, "mechanism.joints.cup0_jaw_front.cam");
    assert!(message.contains("outside the limits"), "{message}");
}

#[test]
fn scheduled_positions_are_clamped_at_the_joint_limits() {
    let urdf = one_joint_urdf(
        "prismatic",
        "<axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"0.1\" effort=\"10\" velocity=\"1\"/>",
        &inertial(1.0, [0.0; 3], [0.01; 3]),
    );
    let config = config("[joints.pivot]\nmode = \"kinematic\"\nspeed_m_s = 1.0\n");
    let mut slider = Mechanism::from_model(model(&urdf).unwrap(), &config).unwrap();
    let arm = slider.link_index("arm").unwrap();
    for _ in 0..50 {
        slider.step(1e-3);
    }
    assert!((slider.joint_position(0) - 0.05).abs() < 1e-12);
    assert!((slider.joint_velocity(0) - 1.0).abs() < 1e-12);
    for _ in 0..150 {
        slider.step(1e-3);
    }
    assert_eq!(slider.joint_position(0), 0.1, "held at the upper limit");
    assert_eq!(slider.joint_velocity(0), 0.0);
    assert!((slider.link_motion(arm).pose.translation.x - 0.1).abs() < 1e-12);
}

/// Central finite difference of two poses `h` apart, around the middle: (linear, angular).
fn pose_rate(before: &Pose, after: &Pose, span: f64) -> (Vec3, Vec3) {
    let linear = (after.translation - before.translation) / span;
    let turn = after.rotation * before.rotation.inverse();
    (linear, turn.to_scaled_axis() / span)
}

#[test]
fn scheduled_velocities_match_finite_differences_of_poses() {
    let planter = kinematic_planter();
    let h = 1e-6;
    let breakpoints = [0.0, 82.0, 90.0, 140.0, 155.0];
    let mut checked = 0;
    for i in 0..40 {
        let t = 0.13 + 0.137 * i as f64;
        // Skip times where a cup reads its cam at a kink (the slope jumps there).
        let rotor = (omega() * t).to_degrees();
        let near_kink = (0..6).any(|k| {
            let a = (rotor + 60.0 * k as f64).rem_euclid(360.0);
            breakpoints
                .iter()
                .any(|b| (a - b).abs() < 0.01 || (a - b - 360.0).abs() < 0.01)
        });
        if near_kink {
            continue;
        }
        let (before, now, after) = (
            planter.scheduled_motion(t - h),
            planter.scheduled_motion(t),
            planter.scheduled_motion(t + h),
        );
        for l in 0..planter.link_count() {
            let (linear, angular) = pose_rate(&before[l].pose, &after[l].pose, 2.0 * h);
            let m = now[l];
            let scale = 1.0 + m.linear_velocity.length();
            assert!(
                (m.linear_velocity - linear).length() < 1e-6 * scale,
                "{} at {t}: {:?} vs {linear:?}",
                planter.link_name(l),
                m.linear_velocity
            );
            assert!(
                (m.angular_velocity - angular).length()
                    < 1e-6 * (1.0 + m.angular_velocity.length()),
                "{} at {t}: {:?} vs {angular:?}",
                planter.link_name(l),
                m.angular_velocity
            );
        }
        checked += 1;
    }
    assert!(checked > 30);
}

#[test]
fn stepped_velocities_match_the_pose_change_of_each_step() {
    // Kinematic bodies (carriage, rotor, cups, jaws on the cam) and a dynamic one (cup 1
    // hanging free, its jaws on motors), at a step the jaws are opening in.
    let text = planter_toml(
        "motor",
        "stiffness_nm_per_rad = 40.0\ndamping_nms_per_rad = 0.2",
        "[joints.cup1_hanger]\nmode = \"free\"\n",
    );
    let mut planter = planter(&text);
    let dt = 1e-3;
    let heads: Vec<usize> = [
        "frame",
        "rotor",
        "cup0",
        "cup0_jaw_front",
        "cup1",
        "cup1_jaw_front",
        "cup2_jaw_rear",
    ]
    .iter()
    .map(|n| planter.link_index(n).unwrap())
    .collect();
    for _ in 0..1500 {
        let before: Vec<Pose> = heads.iter().map(|&l| planter.link_motion(l).pose).collect();
        planter.step(dt);
        for (i, &l) in heads.iter().enumerate() {
            let m = planter.link_motion(l);
            let (linear, angular) = pose_rate(&before[i], &m.pose, dt);
            assert!(
                (m.linear_velocity - linear).length() < 1e-12 + 1e-9 * m.linear_velocity.length(),
                "{} at step {}: {:?} vs {linear:?}",
                planter.link_name(l),
                planter.steps(),
                m.linear_velocity
            );
            assert!(
                (m.angular_velocity - angular).length()
                    < 1e-12 + 1e-9 * m.angular_velocity.length(),
                "{} at step {}: {:?} vs {angular:?}",
                planter.link_name(l),
                planter.steps(),
                m.angular_velocity
            );
            // For kinematic bodies rapier's own velocity is that motion.
            if planter.link_kind(l) == BodyKind::Kinematic {
                let (body_linear, body_angular) = planter.link_body_velocity(l);
                assert!(
                    (body_linear - linear).length() < 1e-9 * (1.0 + linear.length()),
                    "{}",
                    planter.link_name(l)
                );
                assert!(
                    (body_angular - angular).length() < 1e-9 * (1.0 + angular.length()),
                    "{}",
                    planter.link_name(l)
                );
            }
        }
    }
}

#[test]
fn collider_motion_is_the_pose_change_of_the_collider_frame() {
    let mut planter = kinematic_planter();
    for _ in 0..700 {
        planter.step(2e-3);
    }
    let before: Vec<Pose> = (0..planter.colliders().len())
        .map(|k| planter.collider_motion(k).pose)
        .collect();
    planter.step(2e-3);
    for (k, c) in planter.colliders().iter().enumerate() {
        let link = planter.link_motion(c.link);
        let m = planter.collider_motion(k);
        let expected = link.pose * c.local_pose;
        assert!((m.pose.translation - expected.translation).length() < 1e-15);
        let (linear, angular) = pose_rate(&before[k], &m.pose, 2e-3);
        assert!(
            (m.linear_velocity - linear).length() < 1e-9 * (1.0 + linear.length()),
            "{}",
            c.name
        );
        assert!(
            (m.angular_velocity - angular).length() < 1e-12,
            "{}",
            c.name
        );
        // …which is the link's rigid velocity field there, but for the chord of one step.
        let field = link.velocity_at(expected.translation);
        assert!(
            (m.linear_velocity - field).length() < 1e-3 * (1e-3 + field.length()),
            "{}",
            c.name
        );
    }
}

#[test]
fn urdf_origins_turn_by_fixed_axis_roll_pitch_yaw() {
    use dibble::mechanism::urdf::urdf_pose;
    // R = Rz(yaw) Ry(pitch) Rx(roll): roll and yaw of a quarter turn take x to y and y to z.
    let pose = urdf_pose([1.0, 2.0, 3.0], [FRAC_PI_2, 0.0, FRAC_PI_2]);
    assert!((pose.rotation * Vec3::X - Vec3::Y).length() < 1e-15);
    assert!((pose.rotation * Vec3::Y - Vec3::Z).length() < 1e-15);
    assert_eq!(pose.translation, Vec3::new(1.0, 2.0, 3.0));
}

#[test]
fn mimic_joints_follow_multiplier_and_offset_through_origins_with_rpy() {
    use parry3d_f64::math::Rotation;
    let body = inertial(0.1, [0.0; 3], [1e-4; 3]);
    let urdf = format!(
        "<robot name=\"arm\"><link name=\"world\"/><link name=\"a\">{body}</link><link name=\"b\">{body}</link>\
         <joint name=\"j1\" type=\"continuous\"><parent link=\"world\"/><child link=\"a\"/><origin xyz=\"0 0 1\"/><axis xyz=\"0 0 1\"/></joint>\
         <joint name=\"j2\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><origin xyz=\"0.5 0 0\" rpy=\"0 1.5707963267948966 0\"/>\
         <axis xyz=\"1 0 0\"/><mimic joint=\"j1\" multiplier=\"2\" offset=\"0.1\"/></joint></robot>"
    );
    let config = config("[joints.j1]\nmode = \"kinematic\"\nrate_rad_s = 1.0\n");
    let model = model(&urdf).unwrap();
    let mut arm = Mechanism::from_model(model.clone(), &config).unwrap();
    for _ in 0..300 {
        arm.step(1e-3);
    }
    let t = arm.time();
    assert!((arm.joint_position(1) - (2.0 * t + 0.1)).abs() < 1e-12);
    assert!((arm.joint_velocity(1) - 2.0).abs() < 1e-12);
    let expected = Pose::from_translation(Vec3::new(0.0, 0.0, 1.0))
        * Pose::from_rotation(Rotation::from_rotation_z(t))
        * Pose::from_translation(Vec3::new(0.5, 0.0, 0.0))
        * Pose::from_rotation(Rotation::from_rotation_y(FRAC_PI_2))
        * Pose::from_rotation(Rotation::from_rotation_x(2.0 * t + 0.1));
    let b = arm.link_motion(arm.link_index("b").unwrap()).pose;
    assert!((b.translation - expected.translation).length() < 1e-12);
    assert!(rotation_angle(b.rotation * expected.rotation.inverse()) < 1e-9);
    // The tree's own mimic rule gives the same positions.
    let (mut q, mut qd) = (vec![t, 0.0], vec![1.0, 0.0]);
    model.apply_mimic(&mut q, &mut qd);
    assert!((q[1] - (2.0 * t + 0.1)).abs() < 1e-15 && qd[1] == 2.0);
    // And the joint read back from the link poses.
    let a = arm.link_motion(arm.link_index("a").unwrap()).pose;
    assert!((model.measure_joint(1, &a, &b) - (2.0 * t + 0.1)).abs() < 1e-12);
}
