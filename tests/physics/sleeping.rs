//! Sleeping particles: a sleeper neither moves nor is loaded until a fast neighbour wakes it,
//! a disturbance wakes only what it reaches, and sleeping keeps runs bitwise identical on any
//! number of threads.

use crate::common;
use dibble::dem::contact::Composed;
use dibble::dem::material::{Interaction, Material, MaterialTable, PairElastic};
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::world::{World, WorldConfig};
use dibble::dem::Vec3;
use std::sync::Arc;

const R: f64 = 0.003;

/// A resting single layer of 30 × 30 spheres on a floor, and a projectile above its corner.
fn layer_and_projectile(wake_speed: f64) -> World {
    let mut table = MaterialTable::new();
    let soil = table
        .add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42))
        .unwrap();
    let pe = PairElastic::of(table.material(soil), table.material(soil));
    table.set_interaction(
        soil,
        soil,
        Interaction {
            contact: Arc::new(Composed::hertz_mindlin(
                pe.effective_youngs,
                pe.effective_shear,
                0.5,
                0.4,
            )),
            rolling: None,
        },
    );
    let mut particles = Particles::new();
    for i in 0..30 {
        for j in 0..30 {
            // Spaced apart: each sphere rests on the floor alone.
            let c = Vec3::new(2.2 * R * i as f64, 2.2 * R * j as f64, R * 0.999);
            particles.push(c, R, soil, 1452.0);
        }
    }
    let projectile = particles.push(Vec3::new(0.0, 0.0, 3.2 * R), R, soil, 1452.0);
    particles.velocity[projectile as usize] = Vec3::new(0.0, 0.0, -1.0);
    let floor = Wall::plane("floor", soil, Vec3::ZERO, Vec3::Z);
    let config = WorldConfig {
        dt: 2e-6,
        wake_speed,
        ..WorldConfig::default()
    };
    World::new(particles, table, vec![floor], config).unwrap()
}

fn run(wake_speed: f64, steps: usize) -> (World, Vec<Vec3>) {
    let mut world = layer_and_projectile(wake_speed);
    let projectile = world.particles.len() as u32 - 1;
    let start = world.particles.position.clone();
    let asleep = world.put_to_sleep(|p, k| p.id[k] == projectile);
    assert_eq!(asleep, 900);
    for _ in 0..steps {
        world.step().unwrap();
    }
    (world, start)
}

#[test]
fn sleepers_stay_put_until_a_fast_neighbour_wakes_them() {
    let (world, start) = run(0.05, 3000);
    let p = &world.particles;
    let index = p.index_of_ids();
    let (mut still_asleep, mut woken) = (0, 0);
    for id in 0..900u32 {
        let k = index[id as usize].unwrap() as usize;
        if p.asleep[k] {
            still_asleep += 1;
            assert_eq!(
                p.position[k], start[id as usize],
                "a sleeper moved: particle {id}"
            );
            assert_eq!(p.velocity[k], Vec3::ZERO);
        } else {
            woken += 1;
        }
    }
    // The projectile lands on the corner sphere: that one (and, through the list reach, a
    // few around it) wakes; the far layer does not.
    assert!(woken >= 1, "the struck sphere must wake");
    assert!(
        still_asleep > 850,
        "only the struck corner wakes: {woken} woke"
    );
    assert_eq!(world.sleeping, still_asleep);
    let struck = index[0].unwrap() as usize;
    assert!(!p.asleep[struck]);
}

#[test]
fn nothing_wakes_when_no_neighbour_is_fast_enough() {
    let (world, _) = run(f64::INFINITY, 3000);
    assert_eq!(world.sleeping, 900);
    // The projectile then bounces off a sphere that acts as fixed.
    let k = world.particles.len() - 1;
    let projectile = world
        .particles
        .id
        .iter()
        .position(|&id| id == 900)
        .unwrap_or(k);
    assert!(world.particles.velocity[projectile].z > 0.0, "it rebounds");
}

#[test]
fn sleeping_runs_are_bitwise_identical_on_one_and_two_threads() {
    let on = |threads: usize| {
        common::on_threads(threads, || {
            let (world, _) = run(0.05, 2000);
            (
                world.particles.position.clone(),
                world.particles.velocity.clone(),
                world.sleeping,
            )
        })
    };
    assert_eq!(on(1), on(2));
}
