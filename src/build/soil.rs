//! The soil bed builder: a jittered lattice of spheres poured into a bin, left to settle under
//! gravity until it rests, then trimmed flat at the bed depth. The count is whatever fills the
//! bin at the packing the pour reaches (about 0.6 for equal spheres): the study's 31 239
//! particles of R = 3 mm would need a solid fraction of 0.97 in its 245.9 × 245.9 × 60 mm bin,
//! which equal spheres cannot reach, so the report says how the count came about.

use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::timestep::rayleigh_time;
use crate::dem::walls::Wall;
use crate::dem::world::{World, WorldConfig};
use crate::dem::Vec3;
use crate::scenario::SplitMix64;
use serde::{Deserialize, Serialize};

/// What to build.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SoilBedSpec {
    /// Bin length along x, m.
    #[serde(default = "default_side")]
    pub length: f64,
    /// Bin width along y, m.
    #[serde(default = "default_side")]
    pub width: f64,
    /// Bed depth, m.
    #[serde(default = "default_depth")]
    pub depth: f64,
    /// Particle radius, m.
    #[serde(default = "default_radius")]
    pub radius: f64,
    /// Relative spread of radii (uniform in R (1 ± spread)); a little spread avoids
    /// crystallisation.
    #[serde(default)]
    pub radius_spread: f64,
    /// Material name in the model.
    #[serde(default = "default_material")]
    pub material: String,
    /// Seed of the jitter and the radii.
    #[serde(default)]
    pub seed: u64,
    /// Longest settling time, s.
    #[serde(default = "default_settle")]
    pub max_settle_time: f64,
    /// The bed counts as settled when its kinetic energy falls below this fraction of the
    /// peak.
    #[serde(default = "default_rest")]
    pub rest_ratio: f64,
}

fn default_side() -> f64 {
    0.2459
}
fn default_depth() -> f64 {
    0.060
}
fn default_radius() -> f64 {
    0.003
}
fn default_material() -> String {
    "soil".into()
}
fn default_settle() -> f64 {
    1.5
}
fn default_rest() -> f64 {
    1e-6
}

impl Default for SoilBedSpec {
    fn default() -> Self {
        Self {
            length: default_side(),
            width: default_side(),
            depth: default_depth(),
            radius: default_radius(),
            radius_spread: 0.0,
            material: default_material(),
            seed: 0,
            max_settle_time: default_settle(),
            rest_ratio: default_rest(),
        }
    }
}

/// How the bed came out.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SoilBedReport {
    /// Particles kept in the bed.
    pub particles: usize,
    /// Particles poured.
    pub poured: usize,
    /// Solid fraction of the bed (particle volume over bin area × depth).
    pub packing_fraction: f64,
    /// Simulated settling time, s.
    pub settle_time_s: f64,
    /// Whether the bed reached the rest criterion before the time limit.
    pub came_to_rest: bool,
    /// How the count was reached, in words.
    pub how: String,
}

const LATTICE_GAP: f64 = 2.1;

/// Builds the bed; returns the particles (centre, radius) and a report.
pub fn build(
    spec: &SoilBedSpec,
    table: &MaterialTable,
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<(Vec3, f64)>, SoilBedReport), String> {
    let m = table
        .index_of(&spec.material)
        .ok_or_else(|| format!("soil bed: material '{}' is not in the model", spec.material))?;
    let mat = table.material(m).clone();
    let r = spec.radius;
    let a = LATTICE_GAP * r * (1.0 + spec.radius_spread);
    // Pour enough to overfill: the lattice packs ≈ (4/3)π/2.1³ ≈ 0.45, the bed ≈ 0.6.
    let lattice_fraction = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / a.powi(3);
    let column = spec.depth * 0.64 / lattice_fraction * 1.1;
    let mut rng = SplitMix64::new(spec.seed ^ 0x736f696c);
    let mut particles = Particles::new();
    let n = |extent: f64| (((extent - 2.0 * r) / a).floor() as usize + 1).max(1);
    let (nx, ny, nz) = (n(spec.length), n(spec.width), n(column));
    let jitter = 0.04 * r;
    for kz in 0..nz {
        for ky in 0..ny {
            for kx in 0..nx {
                let c = Vec3::new(
                    r + a * kx as f64 + rng.range(-jitter, jitter),
                    r + a * ky as f64 + rng.range(-jitter, jitter),
                    r + a * kz as f64 + rng.range(-jitter, jitter),
                );
                let radius = r * (1.0 + spec.radius_spread * rng.range(-1.0, 1.0));
                particles.push(c, radius, m, mat.density);
            }
        }
    }
    let poured = particles.len();
    let walls = bin_walls(m, spec.length, spec.width, column * 2.0 + 0.05);
    let rmin = r * (1.0 - spec.radius_spread);
    let dt = 0.2 * rayleigh_time(rmin, mat.density, mat.shear_modulus(), mat.poisson_ratio);
    let mut world = World::new(
        particles,
        table.clone(),
        walls,
        WorldConfig {
            dt,
            ..WorldConfig::default()
        },
    )?;
    let (poured_time, poured_rest) =
        settle(&mut world, spec.max_settle_time, spec.rest_ratio, stop)?;
    // Trim flat: keep particles lying wholly below the bed depth.
    let trimmed = lying_below(&world, spec.depth);
    if trimmed.is_empty() {
        return Err("soil bed: nothing settled below the bed depth".into());
    }
    // Taking the top off unloads the bed, which springs back: let it come to rest again, so
    // that a bed loaded from the snapshot starts still (down to the same kinetic energy as
    // the pour's rest).
    let rest_energy = world.particles.kinetic_energy();
    let rest_energy = (rest_energy.0 + rest_energy.1).max(1e-300);
    let mut particles = Particles::new();
    for (c, radius) in &trimmed {
        particles.push(*c, *radius, m, mat.density);
    }
    let walls = bin_walls(m, spec.length, spec.width, spec.depth * 2.0 + 0.05);
    let mut world = World::new(
        particles,
        table.clone(),
        walls,
        WorldConfig {
            dt,
            ..WorldConfig::default()
        },
    )?;
    let (resettle_time, resettled) =
        settle_below(&mut world, spec.max_settle_time, rest_energy, stop)?;
    let kept = lying_below(&world, f64::INFINITY);
    let settle_time_s = poured_time + resettle_time;
    let came_to_rest = poured_rest && resettled;
    let volume = solid_volume(&kept);
    let packing_fraction = volume / (spec.length * spec.width * spec.depth);
    let how = format!(
        "poured {poured} spheres (a {nx} × {ny} × {nz} lattice), settled {poured_time:.2} s{}, kept the {} lying below {:.1} mm and let them settle again for {resettle_time:.2} s{}: solid fraction {packing_fraction:.3}",
        if poured_rest { " to rest" } else { " (time limit reached before rest)" },
        kept.len(),
        spec.depth * 1e3,
        if resettled { " to rest" } else { " (time limit reached before rest)" },
    );
    Ok((
        kept.clone(),
        SoilBedReport {
            particles: kept.len(),
            poured,
            packing_fraction,
            settle_time_s,
            came_to_rest,
            how,
        },
    ))
}

/// The particles (centre, radius) lying wholly below `height`: the trim of a poured body.
pub fn lying_below(world: &World, height: f64) -> Vec<(Vec3, f64)> {
    let p = &world.particles;
    (0..p.len())
        .filter(|&k| p.position[k].z + p.radius[k] <= height)
        .map(|k| (p.position[k], p.radius[k]))
        .collect()
}

/// Total volume of the spheres, m³.
pub fn solid_volume(particles: &[(Vec3, f64)]) -> f64 {
    particles
        .iter()
        .map(|(_, r)| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum()
}

/// The five walls of an open-topped bin (and a lid high above, to keep strays in).
pub fn bin_walls(material: u16, length: f64, width: f64, height: f64) -> Vec<Wall> {
    vec![
        Wall::plane("bin.floor", material, Vec3::ZERO, Vec3::Z),
        Wall::plane("bin.xmin", material, Vec3::ZERO, Vec3::X),
        Wall::plane("bin.xmax", material, Vec3::new(length, 0.0, 0.0), -Vec3::X),
        Wall::plane("bin.ymin", material, Vec3::ZERO, Vec3::Y),
        Wall::plane("bin.ymax", material, Vec3::new(0.0, width, 0.0), -Vec3::Y),
        Wall::plane("bin.lid", material, Vec3::new(0.0, 0.0, height), -Vec3::Z),
    ]
}

/// The error of a build that `stop` ended.
pub const STOPPED: &str = "stopped while building (nothing was cached)";

/// Steps until the kinetic energy is below `ke_limit` (J, checked every 500 steps) or
/// `max_time` is reached. Returns (time, rested). Ends with [`STOPPED`] as soon as `stop`
/// says so (checked every 500 steps).
pub fn settle_below(
    world: &mut World,
    max_time: f64,
    ke_limit: f64,
    stop: &dyn Fn() -> bool,
) -> Result<(f64, bool), String> {
    settle_until(world, max_time, stop, |ke| ke < ke_limit)
}

/// Steps until the kinetic energy falls below `rest_ratio` × its peak (checked every 500
/// steps, after the peak has passed) or `max_time` is reached. Returns (time, rested). Ends
/// with [`STOPPED`] as soon as `stop` says so (checked every 500 steps).
pub fn settle(
    world: &mut World,
    max_time: f64,
    rest_ratio: f64,
    stop: &dyn Fn() -> bool,
) -> Result<(f64, bool), String> {
    let mut peak: f64 = 0.0;
    settle_until(world, max_time, stop, |ke| {
        peak = peak.max(ke);
        peak > 0.0 && ke < rest_ratio * peak
    })
}

/// Steps in blocks of 500 until `rested(kinetic energy)` holds, `max_time` has passed or
/// `stop` says so.
fn settle_until(
    world: &mut World,
    max_time: f64,
    stop: &dyn Fn() -> bool,
    mut rested: impl FnMut(f64) -> bool,
) -> Result<(f64, bool), String> {
    let start = world.time;
    while world.time - start < max_time {
        for _ in 0..500 {
            world.step().map_err(|e| e.to_string())?;
        }
        if stop() {
            return Err(STOPPED.into());
        }
        let (kt, kr) = world.particles.kinetic_energy();
        if rested(kt + kr) {
            return Ok((world.time - start, true));
        }
    }
    Ok((world.time - start, false))
}
