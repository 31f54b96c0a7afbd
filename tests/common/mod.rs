//! Helpers shared by the integration tests: small worlds built from model text.
#![allow(dead_code)]

use dibble::dem::material::MaterialTable;
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::world::{World, WorldConfig};
use dibble::dem::Vec3;
use dibble::model::ModelSpec;

/// A one-material model ("m": G 1 MPa, ν 0.3, ρ 1000) with the given interaction keys.
pub fn table(interaction: &str) -> MaterialTable {
    let text = format!(
        "[[material]]\nname = \"m\"\ndensity = 1000.0\nshear_modulus = 1.0e6\npoisson_ratio = 0.3\n\n[[interaction]]\nmaterials = [\"m\", \"m\"]\n{interaction}\n"
    );
    let spec: ModelSpec = toml::from_str(&text).expect("model text parses");
    spec.build("test model").expect("model builds")
}

/// A world without gravity unless given.
pub fn world(
    table: MaterialTable,
    particles: Particles,
    walls: Vec<Wall>,
    dt: f64,
    gravity: Vec3,
) -> World {
    World::new(
        particles,
        table,
        walls,
        WorldConfig {
            dt,
            gravity,
            ..WorldConfig::default()
        },
    )
    .expect("world builds")
}

/// Index of the particle with stable id `id` (particles may be reordered).
pub fn index(world: &World, id: u32) -> usize {
    world
        .particles
        .id
        .iter()
        .position(|&i| i == id)
        .expect("id exists")
}
