//! The side-by-side benchmark against LIGGGHTS (peers/liggghts/in.bench_box): 30 625 soil
//! spheres (R = 3 mm) fall into a 0.246 m square box and settle. Same packing (the
//! `spheres.xyz` that gen_spheres.py writes), same material (E 2.84 MPa, ν 0.42, ρ 1452,
//! e 0.45, μ_s 0.4, μ_r 0.3), Hertz–Mindlin with tangential history in LIGGGHTS' form (normal
//! force left free, displacement-form spring capped alone, damping only while sticking), epsd2
//! rolling (history accumulated without turning, as LIGGGHTS) or none,
//! six plane walls, dt 7.6e-5 s, skin 1.2 mm, phase 1 (fall + settle) then phase 2 (settled
//! bed), each timed on its own. [`soak`] runs the same box for long and watches memory.

pub mod soak;

use crate::dem::contact::rolling::epsd2::Epsd2;
use crate::dem::contact::tangential::mindlin::{FrictionCap, Mindlin, TangentialSpring};
use crate::dem::contact::Composed;
use crate::dem::material::{Interaction, Material, MaterialTable, PairElastic};
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::dem::world::{World, WorldConfig};
use crate::dem::Vec3;
use crate::io::coordinates::read_coordinates;
use crate::rng::SplitMix64;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Options of the box benchmark.
#[derive(Clone, Debug)]
pub struct BoxBench {
    /// Packing file (x y z r per line); `None` builds the same lattice with dibble's own
    /// seeded jitter.
    pub xyz: Option<PathBuf>,
    /// epsd2 rolling friction (true) or none.
    pub rolling: bool,
    /// Steps of phase 1.
    pub fall_steps: u64,
    /// Steps of phase 2.
    pub bed_steps: u64,
    /// Lattice layers when no file is given (25 gives 30 625 spheres).
    pub layers: usize,
    /// LIGGGHTS' displacement-form tangential spring instead of the incremental one.
    pub displacement_spring: bool,
    /// Print step, kinetic energies, highest centre and coordination to stderr every this
    /// many steps, in the columns of LIGGGHTS' thermo output (0: never). Not timed fairly.
    pub thermo_every: u64,
}

impl Default for BoxBench {
    fn default() -> Self {
        Self {
            xyz: None,
            rolling: true,
            fall_steps: 8000,
            bed_steps: 4000,
            layers: 25,
            displacement_spring: true,
            thermo_every: 0,
        }
    }
}

/// The figures of one phase.
#[derive(Clone, Debug, Serialize)]
pub struct PhaseResult {
    /// "fall" or "bed".
    pub phase: &'static str,
    /// Particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
    /// Worker threads.
    pub threads: usize,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Particles × steps / wall seconds.
    pub particle_steps_per_s: f64,
    /// Highest particle centre at the end of the phase, m.
    pub bed_height_m: f64,
    /// Mean particle–particle contacts per particle at the end of the phase.
    pub mean_coordination: f64,
    /// Neighbour-list builds during the phase.
    pub list_builds: u64,
    /// Where the time went during the phase.
    pub timings: crate::dem::world::StepTimings,
}

const L: f64 = 0.246;
const H: f64 = 0.40;
const R: f64 = 0.003;
const RHO: f64 = 1452.0;

impl BoxBench {
    /// Builds the benchmark world.
    pub fn world(&self) -> Result<World, String> {
        let mut table = MaterialTable::new();
        let soil = table.add_material(Material::from_youngs("soil", RHO, 2.84e6, 0.42))?;
        let pe = PairElastic::of(table.material(soil), table.material(soil));
        let law = Composed::hertz_mindlin(pe.effective_youngs, pe.effective_shear, 0.45, 0.4)
            .with_tangential(
                Mindlin::new(pe.effective_shear, 0.4)
                    .with_friction_cap(FrictionCap::SpringOnly)
                    .with_tangential_spring(if self.displacement_spring {
                        TangentialSpring::Displacement
                    } else {
                        TangentialSpring::Incremental
                    }),
            );
        table.set_interaction(
            soil,
            soil,
            Interaction {
                contact: law.into_law(),
                rolling: if self.rolling {
                    Some(Arc::new(Epsd2 {
                        coefficient: 0.3,
                        rotate_history: false,
                    }))
                } else {
                    None
                },
            },
        );
        let mut particles = Particles::new();
        match &self.xyz {
            Some(path) => {
                for (c, r) in read_coordinates(path)? {
                    particles.push(c, r, soil, RHO);
                }
            }
            None => {
                // The lattice of gen_spheres.py: 35 × 35 × layers, spacing 7 mm, ±0.4 mm jitter.
                let mut rng = SplitMix64::new(12345);
                for k in 0..self.layers {
                    for j in 0..35 {
                        for i in 0..35 {
                            let mut jit = || rng.range(-0.0004, 0.0004);
                            let c = Vec3::new(
                                0.0035 + 0.007 * i as f64 + jit(),
                                0.0035 + 0.007 * j as f64 + jit(),
                                0.0035 + 0.007 * k as f64 + jit(),
                            );
                            particles.push(c, R, soil, RHO);
                        }
                    }
                }
            }
        }
        let walls = vec![
            Wall::plane("xlo", soil, Vec3::ZERO, Vec3::X),
            Wall::plane("xhi", soil, Vec3::new(L, 0.0, 0.0), -Vec3::X),
            Wall::plane("ylo", soil, Vec3::ZERO, Vec3::Y),
            Wall::plane("yhi", soil, Vec3::new(0.0, L, 0.0), -Vec3::Y),
            Wall::plane("zlo", soil, Vec3::ZERO, Vec3::Z),
            Wall::plane("zhi", soil, Vec3::new(0.0, 0.0, H), -Vec3::Z),
        ];
        let config = WorldConfig {
            dt: 7.6e-5,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            skin: 0.0012,
            ..WorldConfig::default()
        };
        World::new(particles, table, walls, config)
    }

    /// Runs both phases and returns their figures.
    pub fn run(&self, mut on_phase: impl FnMut(&PhaseResult)) -> Result<Vec<PhaseResult>, String> {
        let mut world = self.world()?;
        let mut out = Vec::new();
        for (phase, steps) in [("fall", self.fall_steps), ("bed", self.bed_steps)] {
            let t0 = Instant::now();
            let builds0 = world.neighbours.builds;
            let timings0 = world.timings;
            for _ in 0..steps {
                world.step().map_err(|e| e.to_string())?;
                if self.thermo_every > 0 && world.step_count % self.thermo_every == 0 {
                    let (kt, kr) = world.particles.kinetic_energy();
                    eprintln!(
                        "{:>8} {:>14.8e} {:>14.8e} {:>12.8} {:>10.6}",
                        world.step_count,
                        kt,
                        kr,
                        world.max_centre_height(),
                        world.mean_coordination()
                    );
                }
            }
            let wall_s = t0.elapsed().as_secs_f64();
            let n = world.particles.len();
            let r = PhaseResult {
                phase,
                particles: n,
                steps,
                threads: rayon::current_num_threads(),
                wall_s,
                particle_steps_per_s: n as f64 * steps as f64 / wall_s.max(1e-12),
                bed_height_m: world.max_centre_height(),
                mean_coordination: world.mean_coordination(),
                list_builds: world.neighbours.builds - builds0,
                timings: crate::dem::world::StepTimings {
                    integrate_s: world.timings.integrate_s - timings0.integrate_s,
                    lists_s: world.timings.lists_s - timings0.lists_s,
                    pairs_s: world.timings.pairs_s - timings0.pairs_s,
                    bonds_s: world.timings.bonds_s - timings0.bonds_s,
                    walls_s: world.timings.walls_s - timings0.walls_s,
                    gather_s: world.timings.gather_s - timings0.gather_s,
                },
            };
            on_phase(&r);
            out.push(r);
        }
        Ok(out)
    }
}
