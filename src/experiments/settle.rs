//! The settle experiment: particles fall from where the builder put them, collide and come to
//! rest. Observables: kinetic energy (peak, final, their ratio), bed height, mean
//! coordination number, packing fraction in a box container, and how much of the bed's
//! weight the floor carries. Series: kinetic energies, the highest centre, the coordination
//! and every wall's force; `kinetic_energy.svg` plots the kinetic energy.

use super::run_loop::{self, Experiment, Finished, Flow, Stepping};
use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::probes::Moment;
use crate::run::{RunControl, RunError, RunOptions, Summary};
use crate::scenario::kinds::{parse_tables, KindSchema, KindTables, RunSize};
use crate::scenario::{Scenario, WallSpec};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;

/// A settle scenario reads no table of its own.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SettleSettings {}

impl KindTables for SettleSettings {
    fn validate(&self, _at: &str) -> Result<(), String> {
        Ok(())
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        run_loop::run(&mut Settle::new(scenario), scenario, out, options, control)
    }

    fn size(&self, scenario: &Scenario) -> Option<RunSize> {
        // Placing the blocks is quick: the world is built, not stepped.
        let (world, report) = scenario.build_world().ok()?;
        Some(RunSize {
            particles: world.particles.len(),
            steps: (scenario.spec.time.duration / report.dt).ceil(),
        })
    }
}

inventory::submit! {
    KindSchema {
        name: "settle",
        summary: "build the particles and walls of the scenario, let them fall and come to rest",
        tables: &[],
        parse: parse_tables::<SettleSettings>,
    }
}

/// The settle experiment on the run loop.
pub struct Settle<'a> {
    scenario: &'a Scenario,
    progress: SettleProgress,
}

/// What the settle loop keeps besides the world: saved in checkpoints.
#[derive(Default)]
struct SettleProgress {
    ke_peak: f64,
    ke_curve: Vec<(f64, f64)>,
}

crate::persist_fields!(SettleProgress { ke_peak, ke_curve });

impl<'a> Settle<'a> {
    /// The experiment of `scenario`.
    pub fn new(scenario: &'a Scenario) -> Self {
        Self {
            scenario,
            progress: SettleProgress::default(),
        }
    }
}

impl Experiment for Settle<'_> {
    fn set_up(&mut self, _interrupted: &dyn Fn() -> bool) -> Result<Stepping, RunError> {
        let (world, ts) = self.scenario.build_world()?;
        for w in &ts.warnings {
            eprintln!("warning: {}: {w}", self.scenario.origin);
        }
        let steps = (self.scenario.spec.time.duration / ts.dt).ceil() as u64;
        let mut columns: Vec<String> = [
            "ke_translational_j",
            "ke_rotational_j",
            "max_centre_height_m",
            "mean_coordination",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for w in &world.walls {
            for a in ["x", "y", "z"] {
                columns.push(format!("{}_force_{a}_n", w.name));
            }
        }
        Ok(Stepping {
            world,
            time_step: ts,
            steps,
            time_origin: 0.0,
            columns,
            sample_ends: true,
            steps_before: 0,
            setup_wall_seconds: 0.0,
        })
    }

    fn after_step(&mut self, _world: &World, _at: Moment) -> Result<Flow, RunError> {
        Ok(Flow::Continue)
    }

    fn sample(&mut self, world: &World, at: Moment, row: &mut Vec<f64>) -> Result<(), String> {
        let (kt, kr) = world.particles.kinetic_energy();
        row.extend([kt, kr, world.max_centre_height(), world.mean_coordination()]);
        for w in &world.walls {
            row.extend([w.force.x, w.force.y, w.force.z]);
        }
        let ke = kt + kr;
        self.progress.ke_curve.push((at.time, ke));
        self.progress.ke_peak = self.progress.ke_peak.max(ke);
        Ok(())
    }

    fn finish(
        &mut self,
        world: &World,
        out: &Path,
        _run: Finished,
    ) -> Result<serde_json::Map<String, serde_json::Value>, RunError> {
        let SettleProgress { ke_peak, ke_curve } = std::mem::take(&mut self.progress);
        let (kt, kr) = world.particles.kinetic_energy();
        let ke_final = kt + kr;
        let weight: f64 = world.particles.mass.iter().sum::<f64>() * world.config.gravity.length();
        let floor_load: f64 = world
            .walls
            .iter()
            .filter(|w| w.name.ends_with(".zmin") || w.name == "floor")
            .map(|w| -w.force.dot(world.config.gravity.normalize()))
            .sum();
        let mut obs = serde_json::Map::new();
        obs.insert("kinetic_energy_peak_j".into(), json!(ke_peak));
        obs.insert("kinetic_energy_final_j".into(), json!(ke_final));
        obs.insert(
            "kinetic_energy_ratio".into(),
            json!(if ke_peak > 0.0 {
                ke_final / ke_peak
            } else {
                0.0
            }),
        );
        obs.insert("bed_height_m".into(), json!(world.max_centre_height()));
        obs.insert("mean_coordination".into(), json!(world.mean_coordination()));
        obs.insert("floor_load_over_weight".into(), json!(-floor_load / weight));
        if let Some(phi) = packing_fraction(self.scenario, world) {
            obs.insert("packing_fraction".into(), json!(phi));
        }
        line_plot(
            &out.join("kinetic_energy.svg"),
            &format!("{}: kinetic energy", self.scenario.spec.name),
            "time (s)",
            "kinetic energy (J)",
            &[Curve {
                label: "translational + rotational",
                points: ke_curve,
            }],
            true,
        )?;
        Ok(obs)
    }

    fn save(&self, out: &mut Encoder) {
        self.progress.save(out);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        self.progress = Persist::load(input)?;
        Ok(())
    }
}

/// Solid fraction of the bed inside the first box container: particle volume over the
/// container's floor area times the bed depth (floor to the mean top of the highest layer).
fn packing_fraction(scenario: &Scenario, world: &World) -> Option<f64> {
    let (min, max) = scenario.spec.walls.iter().find_map(|w| match w {
        WallSpec::BoxContainer { min, max, .. } => Some((*min, *max)),
        _ => None,
    })?;
    let p = &world.particles;
    // Depth from the mean top of the particles in the upper 1 % of heights, robust to one
    // particle perched on top.
    let mut tops: Vec<f64> = (0..p.len())
        .map(|k| p.position[k].z + p.radius[k])
        .collect();
    tops.sort_by(|a, b| b.total_cmp(a));
    let take = (tops.len() / 100).max(1);
    let top = tops[..take].iter().sum::<f64>() / take as f64;
    let depth = top - min[2];
    let volume: f64 = p
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    Some(volume / ((max[0] - min[0]) * (max[1] - min[1]) * depth))
}
