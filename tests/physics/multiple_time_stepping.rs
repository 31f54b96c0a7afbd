//! Multiple time stepping (slow forces every few steps, r-RESPA with impulses): a world whose
//! every pair and bond is slow steps exactly as velocity Verlet at the slow step; with fast
//! and slow particles together, momentum is conserved to round-off, an elastic impact through
//! a slow contact keeps its energy and matches the single-step run, runs are bitwise the same
//! on 1 and 2 threads, and a checkpoint taken between slow evaluations resumes bit for bit;
//! with a fast region around the fast particles, the same, and a pair handed between the
//! region and the slow bed keeps its springs to round-off.

use crate::common;

use common::{index, table, world};
use dibble::dem::bonds::BondParams;
use dibble::dem::material::MaterialTable;
use dibble::dem::particles::Particles;
use dibble::dem::world::{SlowForces, World, WorldConfig};
use dibble::dem::Vec3;
use dibble::io::binary::{Decoder, Encoder};
use dibble::model::ModelSpec;
use dibble::rng::SplitMix64;

/// Radius of the coarse, slow spheres; the fast ones are a third of it.
const COARSE: f64 = 0.003;
const FINE: f64 = 0.001;

/// "soil" (slow) and "pot" (fast) of the same stiffness and density, elastic (no damping) or
/// with restitution `e` between soil spheres, frictional.
fn two_materials(e_soil: f64) -> MaterialTable {
    let interaction = |a: &str, b: &str, e: f64| {
        format!("[[interaction]]\nmaterials = [\"{a}\", \"{b}\"]\nrestitution = {e}\nstatic_friction = 0.5\n\n")
    };
    let mut text = String::new();
    for name in ["soil", "pot"] {
        text += &format!(
            "[[material]]\nname = \"{name}\"\ndensity = 1000.0\nshear_modulus = 1.0e6\npoisson_ratio = 0.3\n\n"
        );
    }
    text += &interaction("soil", "soil", e_soil);
    text += &interaction("pot", "pot", 1.0);
    text += &interaction("soil", "pot", 1.0);
    let spec: ModelSpec = toml::from_str(&text).expect("model text parses");
    spec.build("test model").expect("model builds")
}

fn with_slow(mut w: World, materials: &[u16], ratio: u32) -> World {
    w.config.slow_forces = Some(SlowForces::new(materials, ratio).unwrap());
    w
}

fn positions_by_id(w: &World) -> Vec<Vec3> {
    let p = &w.particles;
    let mut by_id = vec![Vec3::ZERO; p.len()];
    for k in 0..p.len() {
        by_id[p.id[k] as usize] = p.position[k];
    }
    by_id
}

/// A bonded cube of `side`³ coarse spheres of material 0, jostled, without gravity or walls.
fn jostled_cube(side: usize, dt: f64) -> World {
    let t = table("restitution = 0.5\nstatic_friction = 0.5");
    let density = t.material(0).density;
    let mut p = Particles::new();
    let mut rng = SplitMix64::new(5);
    for k in 0..side * side * side {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let c = Vec3::new(x as f64, y as f64, z as f64) * (2.0 * COARSE - 2e-5);
        let id = p.push(c, COARSE, 0, density);
        p.velocity[id as usize] = Vec3::new(
            rng.range(-0.2, 0.2),
            rng.range(-0.2, 0.2),
            rng.range(-0.2, 0.2),
        );
    }
    let mut w = world(t, p, vec![], dt, Vec3::ZERO);
    w.config.reorder_every = 0;
    let params = BondParams::new(2e8, 1.5e8, f64::INFINITY, f64::INFINITY, 0.7 * COARSE);
    assert!(w.form_bonds(|_, _| Some(params), 1.01) > 0);
    w
}

#[test]
fn a_world_of_slow_forces_only_steps_as_verlet_at_the_slow_step() {
    // Rayleigh time of these spheres ≈ 3.4e-4 s: the slow step 2 × 1.5e-5 is 9 % of it.
    let dt = 1.5e-5;
    let mut slow = with_slow(jostled_cube(5, dt), &[0], 2);
    let mut plain = jostled_cube(5, 2.0 * dt);
    for _ in 0..600 {
        slow.step().unwrap();
        slow.step().unwrap();
        plain.step().unwrap();
    }
    let (a, b) = (positions_by_id(&slow), positions_by_id(&plain));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max);
    let moved = a
        .iter()
        .zip(&positions_by_id(&jostled_cube(5, dt)))
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max);
    eprintln!(
        "slow-only cube: {worst:.2e} m from Verlet at the slow step (moved up to {moved:.2e} m)"
    );
    assert!(moved > 1e-4, "the cube moved: {moved}");
    assert!(worst < 1e-9, "{worst} m apart");
    // Bond loads advanced by the slow step too.
    let f = |w: &World| {
        let mut bonds = w.bonds.bonds();
        bonds.sort_by_key(|b| b.ids);
        bonds.iter().map(|b| b.normal_force).collect::<Vec<_>>()
    };
    let (fa, fb) = (f(&slow), f(&plain));
    let largest = fb.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let worst_force = fa
        .iter()
        .zip(&fb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst_force < 1e-6 * largest,
        "bond forces differ by {worst_force} of {largest}"
    );
}

/// A row of `n` coarse soil spheres along x, just apart, and a fine pot sphere flying at
/// them at `speed` along the row: the impulse passes from the fast contact into slow ones.
fn cradle(n: usize, speed: f64, e_soil: f64, dt: f64) -> World {
    let t = two_materials(e_soil);
    let mut p = Particles::new();
    for k in 0..n {
        p.push(
            Vec3::new(k as f64 * (2.0 * COARSE + 1e-6), 0.0, 0.0),
            COARSE,
            0,
            1000.0,
        );
    }
    let id = p.push(Vec3::new(-COARSE - FINE - 1e-5, 0.0, 0.0), FINE, 1, 1000.0);
    p.velocity[id as usize] = Vec3::new(speed, 0.0, 0.0);
    world(t, p, vec![], dt, Vec3::ZERO)
}

fn kinetic(w: &World) -> f64 {
    let (t, r) = w.particles.kinetic_energy();
    t + r
}

fn momentum(w: &World) -> Vec3 {
    let p = &w.particles;
    (0..p.len()).fold(Vec3::ZERO, |acc, k| acc + p.velocity[k] * p.mass[k])
}

#[test]
fn an_elastic_impact_through_slow_contacts_keeps_energy_and_momentum() {
    // The fine sphere's Rayleigh time ≈ 1.1e-4 s, the coarse ones' 3.4e-4 s: a step of 10 %
    // of the fine one's, slow pairs every 3 steps (9 % of theirs).
    let dt = 1.1e-5;
    let run = |slow: Option<u32>| {
        let w = cradle(4, 0.5, 1.0, dt);
        let mut w = match slow {
            Some(layers) => {
                let mut w = with_slow(w, &[0], 3);
                w.config.slow_forces = w.config.slow_forces.map(|s| s.with_layers(layers));
                w
            }
            None => w,
        };
        let (e0, p0) = (kinetic(&w), momentum(&w));
        for _ in 0..6000 {
            w.step().unwrap();
        }
        assert_eq!(w.contact_count(), 0, "every contact has opened again");
        let last = index(&w, 3);
        (
            kinetic(&w) / e0,
            (momentum(&w) - p0).length() / p0.length(),
            w.particles.velocity[last].x,
        )
    };
    let (e_plain, dp_plain, v_plain) = run(None);
    assert!(v_plain > 0.01, "the impulse reached the end of the row");
    // Split by material, and with the spheres next to the fine one (then those next to them)
    // stepped as fast ones while it is near: the region hands the row's pairs over.
    for layers in [0, 1, 2] {
        let (e_slow, dp_slow, v_slow) = run(Some(layers));
        eprintln!(
            "cradle, fast layers {layers}: kinetic energy kept {e_slow:.5} (single step {e_plain:.5}); momentum error {dp_slow:.1e} ({dp_plain:.1e}); last sphere {v_slow:.5} m/s ({v_plain:.5})"
        );
        assert!(dp_slow < 1e-12, "momentum changed by {dp_slow}");
        assert!((e_slow - 1.0).abs() < 0.01, "energy kept {e_slow}");
        assert!(
            (v_slow / v_plain - 1.0).abs() < 0.02,
            "last sphere {v_slow} against {v_plain} m/s"
        );
    }
}

#[test]
fn a_dissipative_slow_contact_keeps_its_restitution() {
    // Two coarse spheres, slow every 3 steps, meet head on at 0.4 m/s with e = 0.5.
    let dt = 1.1e-5;
    let t = two_materials(0.5);
    let mut p = Particles::new();
    let a = p.push(Vec3::ZERO, COARSE, 0, 1000.0);
    let b = p.push(Vec3::new(2.0 * COARSE + 1e-5, 0.0, 0.0), COARSE, 0, 1000.0);
    p.velocity[a as usize] = Vec3::new(0.2, 0.0, 0.0);
    p.velocity[b as usize] = Vec3::new(-0.2, 0.0, 0.0);
    let mut w = with_slow(world(t, p, vec![], dt, Vec3::ZERO), &[0], 3);
    for _ in 0..3000 {
        w.step().unwrap();
    }
    let (ka, kb) = (index(&w, a), index(&w, b));
    let e = (w.particles.velocity[kb].x - w.particles.velocity[ka].x) / 0.4;
    eprintln!("slow head-on: restitution {e:.4} (set 0.5)");
    assert!((e - 0.5).abs() < 0.01, "restitution {e}");
}

/// Fine pot spheres rained onto a bonded cube of coarse soil, soil slow every 2 steps except
/// within `layers` neighbour hops of a pot sphere.
fn mixed_rain(dt: f64, layers: u32) -> World {
    let t = two_materials(0.5);
    let mut p = Particles::new();
    let side = 4;
    for k in 0..side * side * side {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let c = Vec3::new(x as f64, y as f64, z as f64) * (2.0 * COARSE - 2e-5);
        p.push(c, COARSE, 0, 1000.0);
    }
    let mut rng = SplitMix64::new(9);
    for _ in 0..40 {
        let c = Vec3::new(
            rng.range(0.0, 0.018),
            rng.range(0.0, 0.018),
            rng.range(0.024, 0.04),
        );
        let id = p.push(c, FINE, 1, 1000.0);
        p.velocity[id as usize] = Vec3::new(0.0, 0.0, -1.0);
    }
    let mut w = World::new(
        p,
        t,
        vec![],
        WorldConfig {
            dt,
            gravity: Vec3::ZERO,
            reorder_every: 5,
            slow_forces: Some(SlowForces::new(&[0], 2).unwrap().with_layers(layers)),
            ..WorldConfig::default()
        },
    )
    .unwrap();
    let params = BondParams::new(2e8, 1.5e8, 3e3, 3e3, 0.7 * COARSE);
    // Materials: 0 soil, 1 pot; only the soil is bonded.
    assert!(w.form_bonds(|a, b| (a == 0 && b == 0).then_some(params), 1.01) > 0);
    w
}

fn bits(w: &World) -> Vec<u64> {
    positions_by_id(w)
        .iter()
        .chain(&{
            let p = &w.particles;
            let mut v = vec![Vec3::ZERO; p.len()];
            for k in 0..p.len() {
                v[p.id[k] as usize] = p.velocity[k];
            }
            v
        })
        .flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
        .collect()
}

#[test]
fn slow_forces_are_bitwise_the_same_on_1_and_2_threads_and_resume_between_slow_passes() {
    let dt = 1.1e-5;
    let steps = 2500;
    // Split by material, and with a fast region around the pot spheres (its classes are
    // drawn again at every slow evaluation, and kept in checkpoints).
    for layers in [0, 2] {
        let on = |threads: usize| {
            common::on_threads(threads, || {
                let mut w = mixed_rain(dt, layers);
                for _ in 0..steps {
                    w.step().unwrap();
                }
                (bits(&w), w.bonds.broken_count(), momentum(&w))
            })
        };
        let (one, broken, p1) = on(1);
        let (two, _, _) = on(2);
        eprintln!("mixed rain, fast layers {layers}: {broken} soil bonds broken, momentum {p1:?}");
        assert!(broken > 0, "the rain breaks soil bonds");
        assert!(one == two, "1 and 2 threads differ");
        // A checkpoint between two slow evaluations (an odd step with ratio 2).
        let mut first = mixed_rain(dt, layers);
        for _ in 0..1251 {
            first.step().unwrap();
        }
        let mut out = Encoder::new();
        first.save_state(&mut out);
        let bytes = out.into_bytes();
        let mut resumed = mixed_rain(dt, layers);
        resumed
            .restore_state(&mut Decoder::new(&bytes))
            .expect("state restores");
        for _ in 1251..steps {
            resumed.step().unwrap();
        }
        assert!(bits(&resumed) == one, "the resumed run differs");
    }
}

/// A bonded bed of `side`³ coarse spheres resting on a floor under gravity, stepped at `dt`.
fn bed_on_floor(dt: f64) -> World {
    let t = table(
        "restitution = 0.45\nstatic_friction = 0.4\nrolling = \"epsd\"\nrolling_friction = 0.3",
    );
    let density = t.material(0).density;
    let mut p = Particles::new();
    let side = 6;
    let mut rng = SplitMix64::new(3);
    for k in 0..side * side * side {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let c = Vec3::new(x as f64, y as f64, z as f64) * (2.0 * COARSE - 2e-5)
            + Vec3::new(rng.range(-1e-5, 1e-5), rng.range(-1e-5, 1e-5), COARSE);
        p.push(c, COARSE, 0, density);
    }
    let floor = dibble::dem::walls::Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], dt, Vec3::new(0.0, 0.0, -9.81));
    let params = BondParams::new(2.4e7, 1.7e7, f64::INFINITY, f64::INFINITY, 0.0035);
    assert!(w.form_bonds(|_, _| Some(params), 1.01) > 0);
    w
}

#[test]
fn a_bonded_bed_on_a_floor_settles_with_slow_forces_as_at_the_slow_step() {
    // Gravity and the floor act every step, the bed's own contacts and bonds every second
    // one. Springs advanced by the velocity at the end of the slow step instead of the
    // motion over it (which the floor's pushes between slow evaluations change) pumped this
    // bed up to 1e-3 J of jostling, where the single-step bed comes to rest.
    let dt = 1.5e-5;
    let mut slow = with_slow(bed_on_floor(dt), &[0], 2);
    let mut plain = bed_on_floor(2.0 * dt);
    let mut first = (0.0, 0.0);
    for k in 0..40 {
        for _ in 0..500 {
            slow.step().unwrap();
            slow.step().unwrap();
            plain.step().unwrap();
        }
        if k == 0 {
            first = (kinetic(&slow), kinetic(&plain));
        }
    }
    let (end_slow, end_plain) = (kinetic(&slow), kinetic(&plain));
    eprintln!(
        "bed on a floor: kinetic energy {:.2e} → {end_slow:.2e} J with slow forces, {:.2e} → {end_plain:.2e} J at the slow step",
        first.0, first.1
    );
    assert!(end_slow < 1e-4 * first.0, "the bed settles: {end_slow} J");
    assert!(
        end_slow < 3.0 * end_plain + 1e-15,
        "as the single-step bed: {end_slow} against {end_plain} J"
    );
}

/// Two soil spheres bonded and pressed together, held in place, the second to be spun slowly
/// about an axis across their contact (winding their springs up), and fine pot
/// spheres, also held to a constant velocity, flying past the second one without touching
/// it: with a fast region, each fly-by hands the soil pair over to the fast class and back.
fn winding_pair_with_fly_bys(dt: f64) -> World {
    let t = two_materials(1.0);
    let mut p = Particles::new();
    // Ids 0 and 1: the pair.
    p.push(Vec3::ZERO, COARSE, 0, 1000.0);
    p.push(Vec3::new(2.0 * COARSE - 1e-5, 0.0, 0.0), COARSE, 0, 1000.0);
    let mut flyers = Vec::new();
    for k in 0..3 {
        // 0.4 mm from b's surface at closest, 3.4 mm from a's (beyond its list reach).
        let start = Vec3::new(2.0 * COARSE, COARSE + FINE + 4e-4, -0.02 - 0.03 * k as f64);
        flyers.push(p.push(start, FINE, 1, 1000.0));
    }
    for k in 0..p.len() {
        p.fix(k);
    }
    for &f in &flyers {
        p.velocity[f as usize] = Vec3::new(0.0, 0.0, 1.0);
    }
    let mut w = world(t, p, vec![], dt, Vec3::ZERO);
    w.config.reorder_every = 0;
    let params = BondParams::new(2e8, 1.5e8, f64::INFINITY, f64::INFINITY, 0.7 * COARSE);
    assert_eq!(
        w.form_bonds(|m, n| (m == 0 && n == 0).then_some(params), 1.01),
        1
    );
    w
}

#[test]
fn a_pair_handed_between_the_fast_region_and_the_slow_bed_keeps_its_springs() {
    // Every particle moves as prescribed, so each spring's history is the same sum of the
    // prescribed rate's steps however the steps are split: the single-step run, slow forces split by
    // material (the pair always slow) and a fast region (handed over at each fly-by) agree
    // to round-off only if a hand-over neither drops nor repeats a step of winding. The spin
    // starts after the first step: the first evaluation advances each history by its own
    // step (a slow pair's by the slow one, as a world stepped at the slow step does).
    let dt = 1.1e-5;
    let steps = 9000;
    let run = |slow: Option<SlowForces>| {
        let mut w = winding_pair_with_fly_bys(dt);
        w.config.slow_forces = slow;
        let b = index(&w, 1);
        let (mut fast_steps, mut slow_steps) = (0, 0);
        for step in 0..steps {
            w.step().unwrap();
            // A varying rate: a hand-over that dropped a step on entering the fast region and
            // repeated one on leaving it would cancel out at a constant one.
            let rate = 0.01 * (1.0 + 0.5 * (step as f64 / 300.0).sin());
            w.particles.omega[b] = Vec3::new(0.0, rate, 0.0);
            if w.config.slow_forces.is_some() {
                let class = w.particles.slow_class[b];
                if class & dibble::dem::slow::SLOW_NOW == 0 {
                    fast_steps += 1;
                } else {
                    slow_steps += 1;
                }
            }
        }
        let contact = w
            .contact_loads()
            .into_iter()
            .find(|c| c.overlap > 0.0)
            .expect("the soil pair is in contact");
        let bond = w.bonds.bonds()[0];
        (contact.force_on_i, bond, fast_steps, slow_steps)
    };
    let (f_plain, bond_plain, _, _) = run(None);
    let by_material = SlowForces::new(&[0], 2).unwrap();
    let (f_material, bond_material, fast_m, _) = run(Some(by_material.clone()));
    let (f_region, bond_region, fast_r, slow_r) = run(Some(by_material.with_layers(1)));
    eprintln!(
        "winding pair: soil sphere fast for {fast_r} steps, slow for {slow_r}; tangential force {:.6e} N (single step {:.6e}); bond shear {:.6e} N, bending {:.6e} N m",
        f_region.z, f_plain.z, bond_region.shear_force.length(), bond_region.bending_moment.length()
    );
    assert_eq!(
        fast_m, 0,
        "split by material, the soil sphere is always slow"
    );
    assert!(
        fast_r > 500 && slow_r > 500,
        "the fly-bys hand it over: {fast_r} / {slow_r}"
    );
    assert!(
        f_plain.z.abs() > 1e-6,
        "the spin winds the tangential spring: {f_plain:?}"
    );
    let close = |x: Vec3, y: Vec3| (x - y).length() <= 1e-9 * y.length().max(1e-30);
    for (name, f, bond) in [
        ("by material", f_material, &bond_material),
        ("with a fast region", f_region, &bond_region),
    ] {
        assert!(
            close(f, f_plain),
            "{name}: pair force {f:?} against {f_plain:?}"
        );
        assert!(
            close(bond.shear_force, bond_plain.shear_force),
            "{name}: bond shear {:?} against {:?}",
            bond.shear_force,
            bond_plain.shear_force
        );
        assert!(
            close(bond.bending_moment, bond_plain.bending_moment),
            "{name}: bond bending {:?} against {:?}",
            bond.bending_moment,
            bond_plain.bending_moment
        );
    }
}
