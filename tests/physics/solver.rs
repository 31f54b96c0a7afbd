//! Whole-solver checks: energy conservation of an elastic gas, a poured bed coming to rest,
//! bitwise determinism across thread counts, moving walls, parry-shape walls, and contact
//! history surviving neighbour-list rebuilds and particle reordering.

use crate::common;

use common::{index, table, world};
use dibble::dem::material::PairElastic;
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::world::World;
use dibble::dem::Vec3;
use dibble::rng::SplitMix64;
use dibble::scenario::Scenario;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Cuboid, Cylinder};
use std::path::Path;
use std::sync::Arc;

/// Kinetic plus elastic (Hertz) potential energy of a frictionless world.
fn total_energy(w: &World, e_star: f64) -> f64 {
    let p = &w.particles;
    let (kt, kr) = p.kinetic_energy();
    let mut pe = 0.0;
    for &[i, j] in &w.neighbours.pairs {
        let (i, j) = (i as usize, j as usize);
        let d = p.radius[i] + p.radius[j] - (p.position[j] - p.position[i]).length();
        if d > 0.0 {
            let r = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
            pe += 8.0 / 15.0 * e_star * r.sqrt() * d.powf(2.5);
        }
    }
    for (k, &(pi, wi)) in w.wall_contacts.entries.iter().enumerate() {
        let _ = k;
        let pi = pi as usize;
        if let Some(hit) = w.walls[wi as usize].hit(p.position[pi], p.radius[pi], 0.0) {
            if hit.overlap > 0.0 {
                pe += 8.0 / 15.0 * e_star * p.radius[pi].sqrt() * hit.overlap.powf(2.5);
            }
        }
    }
    kt + kr + pe
}

#[test]
fn frictionless_elastic_gas_conserves_energy_within_0_1_percent() {
    let t = table("restitution = 1.0\nstatic_friction = 0.0");
    let m = t.material(0).clone();
    let e_star = PairElastic::of(&m, &m).effective_youngs;
    let r = 0.002;
    let l = 0.06;
    let mut p = Particles::new();
    let mut rng = SplitMix64::new(7);
    // 10 × 10 × 10 spheres on a lattice in a 60 mm box, random velocities up to 0.5 m/s.
    for k in 0..1000 {
        let c = Vec3::new(
            0.004 + 0.0055 * (k % 10) as f64,
            0.004 + 0.0055 * ((k / 10) % 10) as f64,
            0.004 + 0.0055 * (k / 100) as f64,
        );
        let id = p.push(c, r, 0, m.density);
        p.velocity[id as usize] = Vec3::new(
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
        );
    }
    let walls = vec![
        Wall::plane("x0", 0, Vec3::ZERO, Vec3::X),
        Wall::plane("x1", 0, Vec3::splat(l), -Vec3::X),
        Wall::plane("y0", 0, Vec3::ZERO, Vec3::Y),
        Wall::plane("y1", 0, Vec3::splat(l), -Vec3::Y),
        Wall::plane("z0", 0, Vec3::ZERO, Vec3::Z),
        Wall::plane("z1", 0, Vec3::splat(l), -Vec3::Z),
    ];
    // 2 % of the Rayleigh time keeps the fastest collisions resolved by > 50 steps.
    let tr = dibble::dem::timestep::rayleigh_time(r, m.density, m.shear_modulus(), m.poisson_ratio);
    let mut w = world(t, p, walls, 0.02 * tr, Vec3::ZERO);
    w.step().unwrap();
    let e0 = total_energy(&w, e_star);
    let mut worst: f64 = 0.0;
    let mut collisions_seen = false;
    for s in 0..10_000 {
        w.step().unwrap();
        if s % 500 == 0 {
            let e = total_energy(&w, e_star);
            worst = worst.max((e / e0 - 1.0).abs());
            collisions_seen |= w.contact_count() > 0;
        }
    }
    let e = total_energy(&w, e_star);
    worst = worst.max((e / e0 - 1.0).abs());
    assert!(collisions_seen, "the gas must actually collide");
    assert!(
        w.neighbours.builds > 10,
        "lists rebuilt {} times",
        w.neighbours.builds
    );
    assert!(worst < 1e-3, "energy drifted by {:.3e}", worst);
}

fn repo(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A reduced copy of the default scenario: a 60 mm bin, 2 × 8 × 8 … layers.
fn small_bed(extra: &str) -> Scenario {
    small_bed_with("models/soil-sandy-loam.toml", extra)
}

fn small_bed_with(model: &str, extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "small-bed"
kind = "settle"
seed = 3
model = "{model}"
[time]
duration = 0.6
rayleigh_fraction = 0.2
[[particles]]
material = "soil"
radius = 0.003
region_min = [0.0, 0.0, 0.0]
region_max = [0.06, 0.06, 0.07]
spacing = 0.007
jitter = 0.0004
[[wall]]
type = "box_container"
name = "bin"
material = "soil"
min = [0.0, 0.0, 0.0]
max = [0.06, 0.06, 0.2]
{extra}
"#
    );
    Scenario::from_str(&text, "small-bed.toml", &repo(""), None).expect("scenario is valid")
}

#[test]
fn poured_bed_comes_to_rest() {
    let s = small_bed("");
    let (mut w, ts) = s.build_world().unwrap();
    let steps = (1.5 / ts.dt) as usize;
    let mut peak: f64 = 0.0;
    for _ in 0..steps {
        w.step().unwrap();
        let (kt, kr) = w.particles.kinetic_energy();
        peak = peak.max(kt + kr);
    }
    let (kt, kr) = w.particles.kinetic_energy();
    assert!(w.particles.len() > 500);
    assert!(
        (kt + kr) < 1e-6 * peak,
        "kinetic energy {} of peak {}",
        kt + kr,
        peak
    );
    // The floor carries the bed's weight.
    let weight: f64 = w.particles.mass.iter().sum::<f64>() * 9.81;
    let floor = w.walls.iter().find(|w| w.name == "bin.zmin").unwrap();
    assert!(
        (-floor.force.z / weight - 1.0).abs() < 0.01,
        "floor carries {} of {}",
        -floor.force.z,
        weight
    );
}

fn run_with_threads(threads: usize, steps: usize) -> (Vec<u32>, Vec<[u64; 3]>, Vec<[u64; 3]>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let s = small_bed("[solver]\nreorder_every = 3");
        let (mut w, _) = s.build_world().unwrap();
        for _ in 0..steps {
            w.step().unwrap();
        }
        let bits = |v: &Vec<Vec3>| {
            v.iter()
                .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .collect::<Vec<_>>()
        };
        (
            w.particles.id.clone(),
            bits(&w.particles.position),
            bits(&w.particles.omega),
        )
    })
}

#[test]
fn results_are_bitwise_identical_on_1_and_2_threads() {
    let one = run_with_threads(1, 1500);
    let two = run_with_threads(2, 1500);
    assert_eq!(one.0, two.0, "same reordering");
    assert!(one.1 == two.1, "positions differ between 1 and 2 threads");
    assert!(one.2 == two.2, "spins differ between 1 and 2 threads");
}

#[test]
fn moving_plane_pushes_a_sphere_with_its_velocity() {
    // A sphere resting on a floor that slides sideways at 0.2 m/s, spin locked: static
    // friction must carry it along at exactly the floor's speed.
    let t = table("restitution = 0.3\nstatic_friction = 0.5");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(0.0, 0.0, 0.00199), 0.002, 0, density);
    p.inv_inertia[0] = 0.0;
    let floor = Wall::plane("belt", 0, Vec3::ZERO, Vec3::Z)
        .with_velocity(Vec3::new(0.2, 0.0, 0.0), Vec3::ZERO);
    let mut w = world(t, p, vec![floor], 5e-6, Vec3::new(0.0, 0.0, -9.81));
    for _ in 0..40_000 {
        w.step().unwrap();
    }
    let v = w.particles.velocity[0];
    assert!((v.x - 0.2).abs() < 1e-4, "sphere moves at {} m/s", v.x);
    // The belt feels the friction drag only while the sphere accelerated: now it carries the weight.
    let weight = w.particles.mass[0] * 9.81;
    assert!((w.walls[0].force.z + weight).abs() < 1e-3 * weight);
}

#[test]
fn moving_cuboid_piston_pushes_a_sphere_ahead() {
    // A solid cuboid moving at 0.1 m/s hits a sphere at rest (no gravity, e = 0.5): the sphere
    // leaves at (1 + e) × 0.1 m/s, since the piston's mass is infinite.
    let t = table("restitution = 0.5\nstatic_friction = 0.0");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(0.0103, 0.0, 0.0), 0.002, 0, density);
    let piston = Wall::shape(
        "piston",
        0,
        Arc::new(Cuboid::new(Vec3::new(0.004, 0.01, 0.01))),
        true,
        Pose::from_translation(Vec3::new(0.004, 0.0, 0.0)),
    )
    .with_velocity(Vec3::new(0.1, 0.0, 0.0), Vec3::ZERO);
    let mut w = world(t, p, vec![piston], 2e-6, Vec3::ZERO);
    for _ in 0..30_000 {
        w.step().unwrap();
    }
    let v = w.particles.velocity[0].x;
    assert!((v / 0.15 - 1.0).abs() < 0.02, "sphere speed {v}");
    assert!(w.walls[0].force.length() < 1e-9, "contact ended");
}

#[test]
fn sphere_rests_on_a_cylinder_wall() {
    // An upright cylinder carries a sphere placed on its top face: the wall force balances
    // the weight and points down.
    let t = table(
        "restitution = 0.3\nstatic_friction = 0.5\nrolling = \"epsd2\"\nrolling_friction = 0.3",
    );
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(0.003, 0.0, 0.05199), 0.002, 0, density);
    let cyl = Wall::shape(
        "drum",
        0,
        Arc::new(Cylinder::new(0.05, 0.01)),
        true,
        Pose::from_rotation(parry3d_f64::math::Rotation::from_rotation_x(
            std::f64::consts::FRAC_PI_2,
        )),
    );
    let mut w = world(t, p, vec![cyl], 5e-6, Vec3::new(0.0, 0.0, -9.81));
    for _ in 0..40_000 {
        w.step().unwrap();
    }
    let weight = w.particles.mass[0] * 9.81;
    assert!(
        (w.walls[0].force.z + weight).abs() < 1e-3 * weight,
        "cylinder carries {:?}",
        w.walls[0].force
    );
    assert!((w.particles.position[0].z - 0.052).abs() < 1e-4);
}

#[test]
fn contact_history_survives_rebuilds_and_reordering() {
    // Under gravity tilted by 20° (below the friction angle of μ = 0.6), sphere 1 sits on a
    // fixed sphere 0 and sphere 2 on a plane, both held only by static friction. If a
    // tangential spring were lost at a rebuild they would slip. Force a rebuild and a reorder
    // every step and compare with an undisturbed run.
    let run = |disturb: bool| {
        let t = table("restitution = 0.3\nstatic_friction = 0.6");
        let density = t.material(0).density;
        let a = 20f64.to_radians();
        let g = Vec3::new(9.81 * a.sin(), 0.0, -9.81 * a.cos());
        let mut p = Particles::new();
        p.push(Vec3::new(0.0, 0.0, 0.0), 0.002, 0, density);
        p.fix(0);
        p.push(Vec3::new(0.0, 0.0, 0.00399), 0.002, 0, density);
        p.push(Vec3::new(0.02, 0.0, -0.01 + 0.00199), 0.002, 0, density);
        p.inv_inertia[1] = 0.0;
        p.inv_inertia[2] = 0.0;
        let floor = Wall::plane("floor", 0, Vec3::new(0.0, 0.0, -0.01), Vec3::Z);
        let mut w = world(t, p, vec![floor], 5e-6, g);
        w.config.reorder_every = if disturb { 1 } else { 0 };
        for _ in 0..20_000 {
            if disturb {
                w.neighbours.invalidate();
            }
            w.step().unwrap();
        }
        let (b, c) = (index(&w, 1), index(&w, 2));
        (
            w.particles.position[b].x,
            w.particles.position[c].x,
            w.neighbours.builds,
            w.contact_count(),
        )
    };
    let (b, c, quiet_builds, contacts) = run(false);
    let (b2, c2, builds, _) = run(true);
    assert_eq!(contacts, 1, "sphere 1 rests on sphere 0");
    assert!(
        builds > 19_000 && quiet_builds < 10,
        "builds {builds} vs {quiet_builds}"
    );
    // Sticking: only the elastic deflection of the springs (micrometres), no sliding.
    assert!(b.abs() < 2e-5, "sphere 1 slid to {b}");
    assert!((c - 0.02).abs() < 2e-5, "sphere 2 slid to {c}");
    // Rebuilds and reordering change only the order of additions: equal to rounding.
    assert!(
        (b2 - b).abs() < 1e-12 && (c2 - c).abs() < 1e-12,
        "history lost: {b2} vs {b}, {c2} vs {c}"
    );
}

/// A sphere dropped onto `wall` comes to rest carrying its weight; returns its final height.
fn rest_on(wall: Wall, start: Vec3) -> f64 {
    let t = table(
        "restitution = 0.3\nstatic_friction = 0.5\nrolling = \"epsd\"\nrolling_friction = 0.3",
    );
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(start, 0.002, 0, density);
    let mut w = world(t, p, vec![wall], 5e-6, Vec3::new(0.0, 0.0, -9.81));
    for _ in 0..60_000 {
        w.step().unwrap();
    }
    let weight = w.particles.mass[0] * 9.81;
    assert!(
        (w.walls[0].force.z + weight).abs() < 1e-3 * weight,
        "wall '{}' carries {:?} of {weight}",
        w.walls[0].name,
        w.walls[0].force
    );
    w.particles.position[0].z
}

#[test]
fn spheres_rest_on_triangle_mesh_and_convex_mesh_walls() {
    use parry3d_f64::shape::{ConvexPolyhedron, TriMesh};
    // A square floor of two triangles at z = 0, seen as a surface.
    let vertices = vec![
        Vec3::new(-0.05, -0.05, 0.0),
        Vec3::new(0.05, -0.05, 0.0),
        Vec3::new(0.05, 0.05, 0.0),
        Vec3::new(-0.05, 0.05, 0.0),
    ];
    let mesh = TriMesh::new(vertices, vec![[0, 1, 2], [0, 2, 3]]).unwrap();
    let floor = Wall::shape("mesh floor", 0, Arc::new(mesh), false, Pose::IDENTITY);
    let z = rest_on(floor, Vec3::new(0.01, 0.0, 0.003));
    assert!((z - 0.002).abs() < 1e-4, "rests at {z}");
    // The convex hull of a box's corners, tilted by nothing: top face at z = 0.01.
    let mut corners = Vec::new();
    for k in 0..8 {
        corners.push(Vec3::new(
            if k & 1 == 0 { -0.02 } else { 0.02 },
            if k & 2 == 0 { -0.02 } else { 0.02 },
            if k & 4 == 0 { -0.01 } else { 0.01 },
        ));
    }
    let hull = ConvexPolyhedron::from_convex_hull(&corners).unwrap();
    let block = Wall::shape("hull", 0, Arc::new(hull), true, Pose::IDENTITY);
    let z = rest_on(block, Vec3::new(0.0, 0.005, 0.013));
    assert!((z - 0.012).abs() < 1e-4, "rests at {z}");
}

#[test]
fn a_too_large_time_step_is_stopped_with_step_particle_and_reason() {
    // Two spheres colliding at 20 m/s with a step of about half the contact time: they pass
    // deep into each other, and the guard names the pair and the likely cause.
    let t = table("restitution = 0.5\nstatic_friction = 0.3");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::new(-0.0021, 0.0, 0.0), 0.002, 0, density);
    p.push(Vec3::new(0.0021, 0.0, 0.0), 0.002, 0, density);
    p.velocity[0] = Vec3::new(10.0, 0.0, 0.0);
    p.velocity[1] = Vec3::new(-10.0, 0.0, 0.0);
    let mut w = world(t, p, vec![], 5e-5, Vec3::ZERO);
    w.config.guard_every = 1;
    let err = (0..100)
        .find_map(|_| w.step().err())
        .expect("the guard must stop the run");
    assert!(err.step >= 1 && err.step < 100, "{err}");
    let text = err.to_string();
    assert!(
        text.contains("overlap") && text.contains("time step"),
        "{text}"
    );
}

#[test]
fn the_contact_and_wall_forces_on_a_set_of_particles_carry_its_weight_at_rest() {
    // Three spheres stacked on a floor, at rest: the top two are held up by the bottom one
    // with their weight, the floor holds all three, and what the set takes from the rest of
    // the particles the rest takes back.
    let t = table("restitution = 0.3\nstatic_friction = 0.5");
    let density = t.material(0).density;
    let r = 0.002;
    let mut p = Particles::new();
    for k in 0..3 {
        p.push(Vec3::new(0.0, 0.0, r + 2.0 * r * k as f64), r, 0, density);
    }
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], 5e-6, Vec3::new(0.0, 0.0, -9.81));
    for _ in 0..40_000 {
        w.step().unwrap();
    }
    let weight = w.particles.mass[0] * 9.81;
    let ids = w.particles.id.clone();
    let top_two = |k: usize| ids[k] >= 1;
    let on_top = w.contact_force_on(top_two);
    let on_bottom = w.contact_force_on(|k| !top_two(k));
    assert!(
        (on_top.z - 2.0 * weight).abs() < 1e-3 * weight,
        "{on_top:?} against {}",
        2.0 * weight
    );
    assert!(
        (on_top + on_bottom).length() < 1e-12 * weight,
        "{on_top:?} {on_bottom:?}"
    );
    let from_floor = w.wall_force_on(|_| true, 0..1);
    assert!(
        (from_floor.z - 3.0 * weight).abs() < 1e-3 * weight,
        "{from_floor:?}"
    );
    assert_eq!(w.wall_force_on(top_two, 0..1), Vec3::ZERO);
    assert_eq!(w.wall_force_on(|_| true, 1..1), Vec3::ZERO);
}
