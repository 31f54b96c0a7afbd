//! Adaptive sub-stepping (`WorldConfig::adaptive`, `[time] steps_per_contact`): an elastic
//! impact that the step resolves in four steps is, split into sub-steps, resolved as a run at
//! the fine step resolves it (rebound speed and where the sphere is afterwards); a run whose
//! contacts never ask for a split is bitwise the plain step; a split run is bitwise the same
//! on 1 and 2 threads and resumes from a saved state bit for bit.

use crate::common;

use common::{table, world};
use dibble::dem::bonds::BondParams;
use dibble::dem::particles::Particles;
use dibble::dem::timestep::hertz_contact_time;
use dibble::dem::walls::Wall;
use dibble::dem::world::{AdaptiveStep, World};
use dibble::dem::Vec3;
use dibble::io::binary::{Decoder, Encoder};
use dibble::rng::SplitMix64;

const R: f64 = 1e-3;
const SPEED: f64 = 1.0;

/// A sphere of radius R falling at SPEED onto an elastic floor of its own material, without
/// gravity, starting 0.2 R above it, stepped at `dt`.
fn sphere_over_floor(dt: f64) -> World {
    let t = table("restitution = 1.0\nstatic_friction = 0.5");
    let density = t.material(0).density;
    let mut p = Particles::new();
    let id = p.push(Vec3::new(0.0, 0.0, 1.2 * R), R, 0, density);
    p.velocity[id as usize] = Vec3::new(0.0, 0.0, -SPEED);
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    world(t, p, vec![floor], dt, Vec3::ZERO)
}

/// `w` with an adaptive step of `steps_per_contact` and `max_substeps`.
fn with_adaptive(mut w: World, steps_per_contact: f64, max_substeps: u32) -> World {
    w.config.adaptive = Some(AdaptiveStep {
        steps_per_contact,
        max_substeps,
    });
    w
}

/// The Hertz contact time of the sphere on the floor at SPEED.
fn contact_time() -> f64 {
    let w = sphere_over_floor(1e-6);
    let m = w.particles.mass[0];
    let g = w.materials.material(0);
    // E* of a sphere on a floor of the same material: E / (2 (1 − ν²)).
    let e_star = g.youngs_modulus / (2.0 * (1.0 - g.poisson_ratio.powi(2)));
    hertz_contact_time(m, R, e_star, SPEED)
}

/// Steps `w` until `until` s, returning the sphere's height and vertical velocity.
fn run(mut w: World, until: f64) -> (World, f64, f64) {
    while w.time < until - 0.5 * w.dt() {
        w.step().unwrap();
    }
    let (z, vz) = (w.particles.position[0].z, w.particles.velocity[0].z);
    (w, z, vz)
}

#[test]
fn an_impact_the_step_under_resolves_is_resolved_by_its_sub_steps() {
    let tc = contact_time();
    let coarse_dt = tc / 4.0;
    // Free flight to the floor takes 0.2 R / SPEED; end about three contact times after it,
    // on a whole coarse step (the fine step divides it).
    let until = ((0.2 * R / SPEED + 3.0 * tc) / coarse_dt).ceil() * coarse_dt;
    let (_, z_fine, v_fine) = run(sphere_over_floor(coarse_dt / 32.0), until);
    let (_, z_coarse, v_coarse) = run(sphere_over_floor(coarse_dt), until);
    let adaptive = with_adaptive(sphere_over_floor(coarse_dt), 64.0, 32);
    let (adaptive, z_split, v_split) = run(adaptive, until);
    let stats = adaptive.substep_stats;
    let travel = SPEED * until;
    eprintln!(
        "tc {tc:.3e} s; rebound speed: fine {v_fine:.6}, coarse {v_coarse:.6}, split {v_split:.6}; \
         height: fine {z_fine:.6e}, coarse {z_coarse:.6e}, split {z_split:.6e}; {stats:?}"
    );
    // The rebound of an elastic contact: the incoming speed, as the fine step gives it.
    assert!((v_fine / SPEED - 1.0).abs() < 1e-3, "fine rebound {v_fine}");
    assert!(
        (v_split - v_fine).abs() < 2e-3 * SPEED,
        "split rebound {v_split} against {v_fine}"
    );
    assert!(
        (z_split - z_fine).abs() < 2e-3 * travel,
        "split height {z_split} against {z_fine}"
    );
    // The plain coarse step misses where the sphere is by more than the split one does.
    assert!(
        (z_coarse - z_fine).abs() > 5.0 * (z_split - z_fine).abs(),
        "coarse height {z_coarse}: the test must tell a resolved contact from one that is not"
    );
    // Only the steps of the contact were split: a handful, not the flight.
    let contact_steps = (tc / coarse_dt).ceil() as u64 + 2;
    assert!(
        stats.split_steps > 0 && stats.split_steps <= contact_steps,
        "{stats:?}"
    );
    assert!(stats.most > 1 && stats.most <= 32, "{stats:?}");
    assert_eq!(stats.steps, adaptive.step_count);
}

#[test]
fn a_run_whose_contacts_ask_for_no_split_is_the_plain_step_bit_for_bit() {
    let tc = contact_time();
    let dt = tc / 40.0;
    let until = 0.2 * R / SPEED + 3.0 * tc;
    let (plain, z0, v0) = run(sphere_over_floor(dt), until);
    let (w, z1, v1) = run(with_adaptive(sphere_over_floor(dt), 10.0, 8), until);
    assert_eq!(w.substep_stats.split_steps, 0);
    assert_eq!(w.step_count, plain.step_count);
    assert_eq!((z0.to_bits(), v0.to_bits()), (z1.to_bits(), v1.to_bits()));
}

/// A bonded block of soil-like spheres hit by a rain of spheres, with an adaptive step.
fn rain_on_block(dt: f64) -> World {
    let t = table("restitution = 0.5\nstatic_friction = 0.5");
    let density = t.material(0).density;
    let mut p = Particles::new();
    let side = 4;
    let r = 0.003;
    for k in 0..side * side * side {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let c = Vec3::new(x as f64, y as f64, z as f64) * (2.0 * r - 2e-5);
        p.push(c, r, 0, density);
    }
    let mut rng = SplitMix64::new(3);
    for _ in 0..30 {
        let c = Vec3::new(
            rng.range(0.0, 0.018),
            rng.range(0.0, 0.018),
            rng.range(0.024, 0.04),
        );
        let id = p.push(c, 0.001, 0, density);
        p.velocity[id as usize] = Vec3::new(0.0, 0.0, -2.0);
    }
    let mut w = with_adaptive(world(t, p, vec![], dt, Vec3::ZERO), 20.0, 8);
    w.config.reorder_every = 5;
    let params = BondParams::new(2e8, 1.5e8, 3e3, 3e3, 0.7 * r);
    assert!(w.form_bonds(|_, _| Some(params), 1.01) > 0);
    w
}

fn bits(w: &World) -> Vec<u64> {
    let p = &w.particles;
    let mut by_id = vec![[0u64; 6]; p.len()];
    for k in 0..p.len() {
        let (x, v) = (p.position[k], p.velocity[k]);
        by_id[p.id[k] as usize] = [
            x.x.to_bits(),
            x.y.to_bits(),
            x.z.to_bits(),
            v.x.to_bits(),
            v.y.to_bits(),
            v.z.to_bits(),
        ];
    }
    by_id.concat()
}

#[test]
fn a_split_run_is_bitwise_the_same_on_1_and_2_threads_and_resumes_bit_for_bit() {
    let dt = 4e-5;
    let steps = 600;
    let on = |threads: usize| {
        common::on_threads(threads, || {
            let mut w = rain_on_block(dt);
            for _ in 0..steps {
                w.step().unwrap();
            }
            (bits(&w), w.substep_stats)
        })
    };
    let (one, stats) = on(1);
    let (two, _) = on(2);
    eprintln!("rain on a block: {stats:?}");
    assert!(stats.split_steps > 0, "the rain's impacts split steps");
    assert!(one == two, "1 and 2 threads differ");
    let mut first = rain_on_block(dt);
    for _ in 0..steps / 2 {
        first.step().unwrap();
    }
    let mut out = Encoder::new();
    first.save_state(&mut out);
    let bytes = out.into_bytes();
    let mut resumed = rain_on_block(dt);
    resumed
        .restore_state(&mut Decoder::new(&bytes))
        .expect("state restores");
    for _ in steps / 2..steps {
        resumed.step().unwrap();
    }
    assert!(bits(&resumed) == one, "the resumed run differs");
    assert_eq!(resumed.substep_stats, stats);
}
