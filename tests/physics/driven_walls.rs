//! Walls driven from outside, as a mechanism link drives them: a prescribed pose is where
//! the step puts the wall, exactly; the contacts of that step see the prescribed velocity;
//! the load read back is minus the sum of what the wall did to the particles, and its
//! torque about any point follows from the torque about the frame origin.

use crate::common;

use common::{table, world};
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::Vec3;
use parry3d_f64::math::{Pose, Rotation};
use parry3d_f64::shape::Cuboid;
use std::sync::Arc;

fn block(pose: Pose) -> Wall {
    Wall::shape(
        "block",
        0,
        Arc::new(Cuboid::new(Vec3::new(0.01, 0.01, 0.004))),
        true,
        pose,
    )
}

#[test]
fn a_prescribed_pose_is_where_the_step_puts_the_wall_exactly() {
    let t = table("restitution = 0.5\nstatic_friction = 0.3");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(0.0, 0.0, 0.1), 0.002, 0, density);
    let mut w = world(t, p, vec![block(Pose::IDENTITY)], 1e-5, Vec3::ZERO);
    let mut angle = 0.0f64;
    for k in 1..=200 {
        let dt = w.dt();
        // A path no constant velocity would follow: the pose is taken as given, not
        // integrated from the velocity.
        angle += 0.01 * (k as f64).sin();
        let pose = Pose::from_parts(
            Vec3::new(1e-4 * k as f64, -2e-5 * (k * k) as f64, 3e-5),
            Rotation::from_rotation_y(angle),
        );
        let linear = Vec3::new(1e-4 / dt, 0.0, 0.0);
        let angular = Vec3::new(0.0, 0.01 * (k as f64).sin() / dt, 0.0);
        w.walls[0].prescribe_next(pose, linear, angular);
        w.step().unwrap();
        let wall = &w.walls[0];
        assert_eq!(wall.pose.translation, pose.translation, "step {k}");
        assert_eq!(wall.pose.rotation, pose.rotation, "step {k}");
        assert_eq!(wall.linear_velocity, linear);
        assert_eq!(wall.angular_velocity, angular);
    }
    // Without a prescription the wall keeps its last velocities and advances by them.
    let before = w.walls[0].pose.translation;
    w.step().unwrap();
    let moved = w.walls[0].pose.translation - before;
    let expected = w.walls[0].linear_velocity * w.dt();
    assert!((moved - expected).length() < 1e-15, "moved {moved:?}");
}

#[test]
fn a_wall_driven_into_a_sphere_pushes_it_with_the_prescribed_velocity() {
    // The block approaches a free sphere at 0.1 m/s, its poses prescribed step by step with
    // that velocity; the frictionless sphere leaves at (1 + e) × 0.1 m/s as from an infinitely
    // heavy piston, so the contacts saw the prescribed velocity.
    let t = table("restitution = 0.5\nstatic_friction = 0.0");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(0.0, 0.0, 0.0063), 0.002, 0, density);
    let mut w = world(t, p, vec![block(Pose::IDENTITY)], 2e-6, Vec3::ZERO);
    let speed = Vec3::new(0.0, 0.0, 0.1);
    for k in 1..=30_000 {
        let z = speed.z * w.dt() * k as f64;
        w.walls[0].prescribe_next(
            Pose::from_translation(Vec3::new(0.0, 0.0, z)),
            speed,
            Vec3::ZERO,
        );
        w.step().unwrap();
    }
    let v = w.particles.velocity[0].z;
    assert!((v / 0.15 - 1.0).abs() < 0.02, "sphere leaves at {v} m/s");
}

#[test]
fn the_load_on_a_wall_is_minus_the_force_on_the_particles_and_its_torque_moves_with_the_point() {
    // Spheres pressed onto the tilted, spinning block off its centre (no gravity): after each
    // step the particles carry only wall forces, so their sum is minus the wall's load.
    let t = table(
        "restitution = 0.4\nstatic_friction = 0.5\nrolling = \"epsd2\"\nrolling_friction = 0.2",
    );
    let density = t.material(0).density;
    let mut p = Particles::new();
    let tilt = Rotation::from_rotation_x(0.2);
    let top = tilt * Vec3::Z;
    for (k, (x, y)) in [(0.004, 0.002), (-0.006, 0.003), (0.001, -0.007)]
        .into_iter()
        .enumerate()
    {
        let on_face = tilt * Vec3::new(x, y, 0.004);
        p.push(
            on_face + top * (0.002 - 1e-5 * (k + 1) as f64),
            0.002,
            0,
            density,
        );
        p.velocity[k] = -top * 0.05;
    }
    let wall = block(Pose::from_parts(Vec3::ZERO, tilt))
        .with_velocity(Vec3::new(0.01, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0));
    let mut w = world(t, p, vec![wall], 1e-6, Vec3::ZERO);
    let mut loaded_steps = 0;
    for _ in 0..400 {
        w.step().unwrap();
        let on_particles = w.particles.force.iter().fold(Vec3::ZERO, |s, &f| s + f);
        let wall = &w.walls[0];
        let scale = wall.force.length();
        if scale > 0.0 {
            loaded_steps += 1;
            assert!(
                (on_particles + wall.force).length() <= 1e-12 * scale,
                "particles {on_particles:?} against wall {:?}",
                wall.force
            );
        }
        let origin = wall.pose.translation;
        assert_eq!(wall.torque_about(origin), wall.torque);
        // Angular momentum about any point P is exchanged, not made: the wall's torque about
        // P and the particles' (their forces' moments about P plus their own torques) cancel.
        for point in [
            origin + Vec3::new(0.03, -0.02, 0.05),
            Vec3::new(-0.1, 0.2, 0.0),
        ] {
            let particles_about_point = (0..w.particles.len()).fold(Vec3::ZERO, |s, i| {
                s + (w.particles.position[i] - point).cross(w.particles.force[i])
                    + w.particles.torque[i]
            });
            let on_wall = wall.torque_about(point);
            let scale = scale * (point - origin).length().max(0.01);
            assert!(
                (on_wall + particles_about_point).length() <= 1e-12 * scale.max(1e-30),
                "about {point:?}: wall {on_wall:?}, particles {particles_about_point:?}"
            );
        }
    }
    assert!(
        loaded_steps > 100,
        "the spheres touched the block for {loaded_steps} steps"
    );
}
