//! The plug-seedling pot builder: spheres poured into the cell of a 72-cell tray (a square
//! frustum, 40 mm wide at the top, 20 mm at the bottom, 45 mm tall), settled, and trimmed at
//! the cell's rim. The particle density is then chosen so that the pot has the measured mass
//! (357 kg/m³ × 42 cm³ ≈ 15 g), whatever packing the pour reached. The stem and root ball of
//! the seedling are the anchor: the particles near the axis in the top part of the pot.

use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::timestep::rayleigh_time;
use crate::dem::walls::Wall;
use crate::dem::world::{World, WorldConfig};
use crate::dem::Vec3;
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};

/// What to build.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PotSpec {
    /// Side of the square top, m.
    #[serde(default = "default_top")]
    pub top_side: f64,
    /// Side of the square bottom, m.
    #[serde(default = "default_bottom")]
    pub bottom_side: f64,
    /// Height, m.
    #[serde(default = "default_height")]
    pub height: f64,
    /// Particle radius, m.
    #[serde(default = "default_radius")]
    pub radius: f64,
    /// Pot mass, kg.
    #[serde(default = "default_mass")]
    pub mass: f64,
    /// Material name in the model.
    #[serde(default = "default_material")]
    pub material: String,
    /// Seed of the jitter.
    #[serde(default)]
    pub seed: u64,
    /// Anchor (stem and root ball): radius around the axis, m.
    #[serde(default = "default_anchor_radius")]
    pub anchor_radius: f64,
    /// Anchor: depth below the top, m.
    #[serde(default = "default_anchor_depth")]
    pub anchor_depth: f64,
}

fn default_top() -> f64 {
    0.040
}
fn default_bottom() -> f64 {
    0.020
}
fn default_height() -> f64 {
    0.045
}
fn default_radius() -> f64 {
    0.0013
}
fn default_mass() -> f64 {
    357.0 * 42e-6
}
fn default_material() -> String {
    "pot".into()
}
fn default_anchor_radius() -> f64 {
    0.006
}
fn default_anchor_depth() -> f64 {
    0.020
}

impl Default for PotSpec {
    fn default() -> Self {
        Self {
            top_side: default_top(),
            bottom_side: default_bottom(),
            height: default_height(),
            radius: default_radius(),
            mass: default_mass(),
            material: default_material(),
            seed: 0,
            anchor_radius: default_anchor_radius(),
            anchor_depth: default_anchor_depth(),
        }
    }
}

impl PotSpec {
    /// Volume of the frustum, m³: h/3 (A_top + A_bottom + √(A_top A_bottom)).
    pub fn volume(&self) -> f64 {
        let (at, ab) = (self.top_side.powi(2), self.bottom_side.powi(2));
        self.height / 3.0 * (at + ab + (at * ab).sqrt())
    }

    /// Half side of the cell at height z above the bottom.
    pub fn half_side_at(&self, z: f64) -> f64 {
        0.5 * (self.bottom_side + (self.top_side - self.bottom_side) * z / self.height)
    }

    /// True for the particles (centre, radius) that belong to the anchor, relative to a pot
    /// whose bottom centre is at `origin`.
    pub fn is_anchor(&self, centre: Vec3, origin: Vec3) -> bool {
        let d = centre - origin;
        (d.x * d.x + d.y * d.y).sqrt() <= self.anchor_radius
            && d.z >= self.height - self.anchor_depth
    }
}

/// How the pot came out.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PotReport {
    /// Particles in the pot.
    pub particles: usize,
    /// Solid fraction (particle volume over the cell volume).
    pub packing_fraction: f64,
    /// Particle density that gives the pot its mass, kg/m³.
    pub particle_density: f64,
    /// Particles in the anchor.
    pub anchor_particles: usize,
    /// How the count was reached.
    pub how: String,
}

/// The five walls of the cell (floor and four inclined sides), bottom centre at the origin.
pub fn cell_walls(spec: &PotSpec, material: u16) -> Vec<Wall> {
    let b = 0.5 * spec.bottom_side;
    let lean = 0.5 * (spec.top_side - spec.bottom_side);
    let h = spec.height;
    let mut walls = vec![Wall::plane("cell.floor", material, Vec3::ZERO, Vec3::Z)];
    for (name, axis) in [
        ("cell.xmax", Vec3::X),
        ("cell.xmin", -Vec3::X),
        ("cell.ymax", Vec3::Y),
        ("cell.ymin", -Vec3::Y),
    ] {
        // Inward normal of the side that leans outward by `lean` over the height.
        let normal = (axis * -h + Vec3::Z * lean).normalize();
        walls.push(Wall::plane(name, material, axis * b, normal));
    }
    walls
}

/// Builds the pot; returns the particles (centre, radius, bottom centre at the origin) and a
/// report.
pub fn build(
    spec: &PotSpec,
    table: &MaterialTable,
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<(Vec3, f64)>, PotReport), String> {
    let m = table
        .index_of(&spec.material)
        .ok_or_else(|| format!("pot: material '{}' is not in the model", spec.material))?;
    let mat = table.material(m).clone();
    let r = spec.radius;
    let a = 2.1 * r;
    // Enough lattice points to overfill the cell at a random packing of ≈ 0.6.
    let wanted =
        (1.25 * 0.62 * spec.volume() / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3))) as usize;
    let mut rng = SplitMix64::new(spec.seed ^ 0x706f74);
    let mut particles = Particles::new();
    let jitter = 0.04 * r;
    let mut layer = 0usize;
    while particles.len() < wanted && layer < 100_000 {
        let z = r + a * layer as f64;
        let half = spec.half_side_at(z) - r * 1.05;
        let n = ((2.0 * half / a).floor() as i64).max(0);
        for ky in 0..=n {
            for kx in 0..=n {
                let x = -half + a * kx as f64 + rng.range(-jitter, jitter);
                let y = -half + a * ky as f64 + rng.range(-jitter, jitter);
                particles.push(Vec3::new(x, y, z), r, m, mat.density);
            }
        }
        layer += 1;
    }
    let poured = particles.len();
    let walls = cell_walls(spec, m);
    let dt = 0.2 * rayleigh_time(r, mat.density, mat.shear_modulus(), mat.poisson_ratio);
    let mut world = World::new(
        particles,
        table.clone(),
        walls,
        WorldConfig {
            dt,
            ..WorldConfig::default()
        },
    )?;
    let (settle_time, rested) = super::soil::settle(&mut world, 1.0, 1e-6, stop)?;
    let kept = super::soil::lying_below(&world, spec.height);
    if kept.is_empty() {
        return Err("pot: nothing settled inside the cell".into());
    }
    let solid = super::soil::solid_volume(&kept);
    let anchor_particles = kept
        .iter()
        .filter(|(c, _)| spec.is_anchor(*c, Vec3::ZERO))
        .count();
    let packing_fraction = solid / spec.volume();
    let how = format!(
        "poured {poured} spheres of R = {:.2} mm into the cell, settled {settle_time:.2} s{}, kept the {} lying inside the {:.0} mm rim: solid fraction {packing_fraction:.3}",
        r * 1e3,
        if rested { " to rest" } else { " (time limit reached before rest)" },
        kept.len(),
        spec.height * 1e3
    );
    Ok((
        kept.clone(),
        PotReport {
            particles: kept.len(),
            packing_fraction,
            particle_density: spec.mass / solid,
            anchor_particles,
            how,
        },
    ))
}
