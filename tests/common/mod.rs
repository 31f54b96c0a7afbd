//! Helpers shared by the integration tests: small worlds built from model text.
#![allow(dead_code)]

use dibble::dem::contact::ContactGeometry;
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

/// A contact along z at `overlap` between spheres of effective radius `r` (m* 1e-4 kg, levers
/// 1 mm), with relative velocity `velocity`: for calling a contact law directly.
pub fn contact_geometry(overlap: f64, r: f64, velocity: Vec3) -> ContactGeometry {
    ContactGeometry {
        normal: Vec3::Z,
        overlap,
        effective_radius: r,
        effective_mass: 1e-4,
        lever_i: 1e-3,
        lever_j: 1e-3,
        relative_velocity: velocity,
        omega_i: Vec3::ZERO,
        omega_j: Vec3::ZERO,
        mass_i: 2e-4,
        mass_j: 2e-4,
        inertia_i: 1e-10,
        inertia_j: 1e-10,
        dt: 1e-6,
    }
}

/// `f` run on a pool of `threads` worker threads (for the determinism tests).
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool builds")
        .install(f)
}
