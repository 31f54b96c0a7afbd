//! Saved states continue bit for bit, and the same configuration gives the same numbers.

use crate::fixtures::*;
use dibble::mechanism::{Mechanism, MechanismError};
use parry3d_f64::math::Vector as Vec3;

/// A planter with every kind of body: kinematic carriage, rotor and cups; motor jaws; cup 1
/// swinging free with its jaws on motors.
fn mixed_planter() -> Mechanism {
    planter(&planter_toml(
        "motor",
        "stiffness_nm_per_rad = 40.0\ndamping_nms_per_rad = 0.2",
        "[joints.cup1_hanger]\nmode = \"free\"\ndamping_nms_per_rad = 0.02\n",
    ))
}

/// Steps `n` times with loads that depend on the step number, recording every link's
/// motion and every joint's position as bits.
fn run(mechanism: &mut Mechanism, n: usize) -> Vec<u64> {
    let jaw = mechanism.link_index("cup1_jaw_front").unwrap();
    let cup = mechanism.link_index("cup1").unwrap();
    let mut bits = Vec::new();
    for _ in 0..n {
        let s = mechanism.steps() as f64;
        mechanism.apply_load(
            jaw,
            Vec3::new(0.5 * (s * 0.01).sin(), 0.0, -1.0),
            Vec3::new(0.0, -0.05, 0.0),
        );
        mechanism.apply_load(
            cup,
            Vec3::new(-2.0, 0.0, 0.1 * (s * 0.003).cos()),
            Vec3::ZERO,
        );
        mechanism.step(1e-3);
        for l in 0..mechanism.link_count() {
            let m = mechanism.link_motion(l);
            let t = m.pose.translation;
            let r = m.pose.rotation;
            bits.extend([t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f64::to_bits));
            bits.extend(m.linear_velocity.to_array().map(f64::to_bits));
            bits.extend(m.angular_velocity.to_array().map(f64::to_bits));
        }
        for j in 0..mechanism.model().joints.len() {
            bits.push(mechanism.joint_position(j).to_bits());
        }
        bits.push(mechanism.time().to_bits());
    }
    bits
}

#[test]
fn a_restored_state_continues_bit_for_bit() {
    let mut original = mixed_planter();
    run(&mut original, 400);
    let saved = original.save_state();
    // A load pending at the save is part of the state.
    let jaw = original.link_index("cup0_jaw_front").unwrap();
    let pending = Vec3::new(0.0, 0.0, 2.0);
    original.apply_load(jaw, pending, Vec3::ZERO);
    let saved_with_load = original.save_state();
    let continued = run(&mut original, 600);

    let mut restored = mixed_planter();
    restored.restore_state(&saved_with_load).unwrap();
    assert_eq!(restored.steps(), 400);
    assert_eq!(restored.pending_load(jaw).force, pending);
    assert_eq!(
        run(&mut restored, 600),
        continued,
        "the restored run differs"
    );

    // Restoring into a mechanism that already ran elsewhere works the same.
    let mut other = mixed_planter();
    run(&mut other, 50);
    other.restore_state(&saved).unwrap();
    other.apply_load(jaw, pending, Vec3::ZERO);
    assert_eq!(run(&mut other, 600), continued);
}

#[test]
fn the_same_configuration_gives_the_same_numbers() {
    let a = run(&mut mixed_planter(), 500);
    let b = run(&mut mixed_planter(), 500);
    assert_eq!(a, b);
}

#[test]
fn a_state_of_another_mechanism_is_refused() {
    let saved = mixed_planter().save_state();
    let mut kinematic = kinematic_planter();
    let err = kinematic.restore_state(&saved).err().unwrap();
    assert!(matches!(err, MechanismError::State(_)), "{err}");
    let err = kinematic
        .restore_state(&saved[..saved.len() / 2])
        .err()
        .unwrap();
    assert!(err.to_string().contains("unreadable"), "{err}");
}

#[test]
fn a_mechanism_can_move_between_threads() {
    // Batch runs step one scenario per thread.
    fn sendable<T: Send>(_: &T) {}
    let planter = kinematic_planter();
    sendable(&planter);
    let handle = std::thread::spawn(move || {
        let mut planter = planter;
        planter.step(1e-3);
        planter.time()
    });
    assert_eq!(handle.join().unwrap(), 1e-3);
}
