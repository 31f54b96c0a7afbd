//! The planter–DEM coupling on one driven link: a paddle turned by a kinematic revolute
//! joint, a collider wall in the DEM world. The wall moves with the link, so a struck sphere
//! leaves with the paddle's surface velocity (times 1 + e, an infinitely heavy striker);
//! the load handed back to the link is minus the sum of the particles' forces and moments
//! on it, to round-off, every step.

use crate::common::{table, world};
use crate::fixtures::*;
use dibble::coupling::PlanterCoupling;
use dibble::dem::particles::Particles;
use dibble::dem::world::World;
use dibble::dem::Vec3;
use dibble::mechanism::Mechanism;

/// Arm radius of the paddle's centre, m; the paddle is a 4 mm plate facing ±y.
const ARM: f64 = 0.1;
const HALF_THICKNESS: f64 = 0.002;
const RADIUS: f64 = 0.002;

/// A paddle turning about +z at `rate` rad/s from the start, its face at y = ±2 mm.
fn paddle(rate: f64) -> Mechanism {
    let urdf = one_joint_urdf(
        "continuous",
        "<axis xyz=\"0 0 1\"/>",
        &format!(
            "{}<collision><origin xyz=\"{ARM} 0 0\"/><geometry><box size=\"0.04 {} 0.02\"/></geometry></collision>",
            inertial(0.1, [ARM, 0.0, 0.0], [1e-5, 1e-5, 1e-5]),
            2.0 * HALF_THICKNESS
        ),
    );
    let config = config(&format!(
        "[joints.pivot]\nmode = \"kinematic\"\nrate_rad_s = {rate}\n"
    ));
    Mechanism::from_model(model(&urdf).unwrap(), &config).unwrap()
}

/// The paddle's wall in a world of `particles` (no gravity), coupled.
fn coupled(
    rate: f64,
    interaction: &str,
    particles: Particles,
    dt: f64,
) -> (World, PlanterCoupling) {
    let mechanism = paddle(rate);
    let walls = PlanterCoupling::walls(&mechanism, 0);
    assert_eq!(walls.len(), 1);
    let w = world(table(interaction), particles, walls, dt, Vec3::ZERO);
    (w, PlanterCoupling::new(mechanism, 0))
}

fn step(w: &mut World, coupling: &mut PlanterCoupling) {
    coupling.before_step(w, w.dt());
    w.step().unwrap();
    coupling.after_step(w);
}

#[test]
fn a_turning_link_strikes_a_sphere_with_its_surface_velocity() {
    // Paddle at 1 rad/s: its face moves at ω r = 0.1 m/s along +y at r = 0.1 m.
    let rate = 1.0;
    let mut p = Particles::new();
    p.push(
        Vec3::new(ARM, HALF_THICKNESS + RADIUS + 5e-4, 0.0),
        RADIUS,
        0,
        1000.0,
    );
    let (mut w, mut coupling) = coupled(rate, "restitution = 0.5\nstatic_friction = 0.0", p, 2e-6);
    for _ in 0..20_000 {
        step(&mut w, &mut coupling);
        // The wall is where the link is, moving as it moves.
        let link = coupling.mechanism.collider_motion(0);
        let wall = &w.walls[0];
        assert_eq!(wall.pose.translation, link.pose.translation);
        assert_eq!(wall.linear_velocity, link.linear_velocity);
        assert_eq!(wall.angular_velocity, link.angular_velocity);
    }
    let v = w.particles.velocity[0];
    // Where it was struck (the paddle turned 0.04 rad meanwhile), the face moved at ω r
    // along its normal; a frictionless sphere takes (1 + e) of that.
    let angle = rate * w.time;
    let normal = Vec3::new(-angle.sin(), angle.cos(), 0.0);
    let expected = 1.5 * rate * ARM;
    assert!(
        (v.length() / expected - 1.0).abs() < 0.03,
        "sphere leaves at {v:?}, expected {expected} m/s"
    );
    assert!(v.normalize().dot(normal) > 0.99, "{v:?}");
}

#[test]
fn the_load_on_a_link_is_minus_the_sum_of_the_particle_loads_on_it() {
    // Three spheres in front of the paddle, apart from each other, with friction and rolling
    // resistance: after each step they carry only the paddle's forces.
    let mut p = Particles::new();
    for (k, r) in [0.085, 0.1, 0.115].into_iter().enumerate() {
        p.push(
            Vec3::new(
                r,
                HALF_THICKNESS + RADIUS + 1e-4 * (k + 1) as f64,
                0.003 * k as f64,
            ),
            RADIUS,
            0,
            1000.0,
        );
    }
    let (mut w, mut coupling) = coupled(
        2.0,
        "restitution = 0.4\nstatic_friction = 0.5\nrolling = \"epsd2\"\nrolling_friction = 0.2",
        p,
        1e-6,
    );
    let arm = coupling.mechanism.link_index("arm").unwrap();
    let mut loaded_steps = 0;
    for _ in 0..3000 {
        step(&mut w, &mut coupling);
        let load = coupling.link_load(arm);
        let scale = load.force.length();
        if scale == 0.0 {
            continue;
        }
        loaded_steps += 1;
        let particles = &w.particles;
        let force: Vec3 = particles.force.iter().copied().sum();
        assert!(
            (load.force + force).length() <= 1e-12 * scale,
            "link {:?}, particles {force:?}",
            load.force
        );
        let origin = coupling.mechanism.link_motion(arm).pose.translation;
        let moment = (0..particles.len()).fold(Vec3::ZERO, |s, i| {
            s + (particles.position[i] - origin).cross(particles.force[i]) + particles.torque[i]
        });
        assert!(
            (load.torque + moment).length() <= 1e-12 * scale * ARM,
            "link torque {:?}, particles' moment {moment:?}",
            load.torque
        );
        // About the joint's axis (+z through the origin) it is the torque's z component.
        let about_pivot = coupling.load_about_joint(0);
        assert!((about_pivot - load.torque.z).abs() <= 1e-12 * scale * ARM);
        assert_eq!(coupling.total_force(), load.force);
    }
    assert!(loaded_steps > 100, "loaded for {loaded_steps} steps");
}

#[test]
fn a_centre_just_inside_a_link_is_a_deep_contact_and_one_deeper_is_going_through() {
    // A centre `depth` radii inside the paddle's 4 mm plate (its face at y = 2 mm).
    let inside = |depth: f64, allowed_depth_ratio: f64| {
        let mut p = Particles::new();
        p.push(
            Vec3::new(ARM, HALF_THICKNESS - depth * RADIUS, 0.0),
            RADIUS,
            0,
            1000.0,
        );
        let (w, coupling) = coupled(0.0, "restitution = 0.5\nstatic_friction = 0.0", p, 1e-6);
        dibble::coupling::particle_inside_link(&w, &coupling, allowed_depth_ratio)
    };
    // max_overlap_ratio 1.5 allows 0.5 radius = 1 mm, a quarter of the plate too.
    assert_eq!(inside(0.3, 0.5), None);
    let (id, _, depth) = inside(0.8, 0.5).expect("1.6 mm deep is going through");
    assert_eq!(id, 0);
    assert!((depth - 0.8 * RADIUS).abs() < 1e-12, "{depth}");
    // A looser overlap limit does not let a centre past a quarter of the plate.
    assert!(inside(0.8, 2.0).is_some());
    assert_eq!(inside(0.45, 2.0), None);
    // No allowance: any centre inside.
    assert!(inside(0.05, 0.0).is_some());
}
