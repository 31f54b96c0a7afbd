//! The settle experiment: particles fall from where the builder put them, collide and come to
//! rest. Observables: kinetic energy (peak, final, their ratio), bed height, mean
//! coordination number, packing fraction in a box container, and how much of the bed's
//! weight the floor carries.

use super::control::{ExperimentState, RunControl, RunError, Supervisor};
use super::{RunOptions, Summary};
use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::plot::{line_plot, Curve};
use crate::io::series::SeriesWriter;
use crate::io::vtk::{write_pvd, write_vtu};
use crate::scenario::{Scenario, WallSpec};
use serde_json::json;
use std::path::Path;

/// What the settle loop keeps besides the world: saved in checkpoints.
#[derive(Default)]
struct SettleProgress {
    ke_peak: f64,
    ke_curve: Vec<(f64, f64)>,
    frames: Vec<(f64, String)>,
}

crate::persist_fields!(SettleProgress {
    ke_peak,
    ke_curve,
    frames
});

impl ExperimentState for SettleProgress {
    fn save(&self, out: &mut Encoder) {
        Persist::save(self, out);
    }
    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        *self = Persist::load(input)?;
        Ok(())
    }
}

/// Runs a settle scenario.
pub fn run(
    scenario: &Scenario,
    out: &Path,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    let (mut world, ts) = scenario.build_world()?;
    for w in &ts.warnings {
        eprintln!("warning: {}: {w}", scenario.origin);
    }
    let spec = &scenario.spec;
    let steps = (spec.time.duration / ts.dt).ceil() as u64;
    let series_every = ((spec.output.series_interval / ts.dt).round() as u64).max(1);
    let frame_every = if spec.output.frame_interval > 0.0 {
        ((spec.output.frame_interval / ts.dt).round() as u64).max(1)
    } else {
        0
    };
    let mut columns: Vec<String> = [
        "time_s",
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
    let mut supervisor = Supervisor::new(scenario, out, control);
    let mut series = supervisor.open_series(&out.join("series.csv"), &columns)?;
    let frames_dir = out.join("frames");
    if frame_every > 0 {
        std::fs::create_dir_all(&frames_dir)
            .map_err(|e| format!("{}: {e}", frames_dir.display()))?;
    }
    let mut progress = SettleProgress::default();
    let first = supervisor
        .restore(&mut world, &mut progress)?
        .map_or(0, |done| done + 1);
    let bar = progress_bar(options.progress, steps);
    let sample = |world: &World, series: &mut SeriesWriter| -> Result<f64, String> {
        let (kt, kr) = world.particles.kinetic_energy();
        let mut row = vec![
            world.time,
            kt,
            kr,
            world.max_centre_height(),
            world.mean_coordination(),
        ];
        for w in &world.walls {
            row.extend([w.force.x, w.force.y, w.force.z]);
        }
        series.row(&row)?;
        Ok(kt + kr)
    };
    for step in first..=steps {
        if step > 0 {
            supervisor.step(&mut world)?;
        }
        if step % series_every == 0 || step == steps {
            let ke = sample(&world, &mut series)?;
            progress.ke_curve.push((world.time, ke));
            progress.ke_peak = progress.ke_peak.max(ke);
        }
        if frame_every > 0 && (step % frame_every == 0 || step == steps) {
            let name = format!("frame_{:06}.vtu", progress.frames.len());
            write_vtu(&frames_dir.join(&name), &world.particles)?;
            progress.frames.push((world.time, format!("frames/{name}")));
            write_pvd(&out.join("particles.pvd"), &progress.frames)?;
        }
        if step % 200 == 0 {
            bar.set_position(step);
        }
        if step < steps {
            supervisor.end_of_step(step, &world, &progress, &series)?;
        }
    }
    bar.finish_and_clear();
    let wall_seconds = supervisor.wall_seconds();
    let SettleProgress {
        ke_peak, ke_curve, ..
    } = progress;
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
    if let Some(phi) = packing_fraction(scenario, &world) {
        obs.insert("packing_fraction".into(), json!(phi));
    }
    line_plot(
        &out.join("kinetic_energy.svg"),
        &format!("{}: kinetic energy", spec.name),
        "time (s)",
        "kinetic energy (J)",
        &[Curve {
            label: "translational + rotational",
            points: ke_curve,
        }],
        true,
    )?;
    Ok(Summary::of_world(
        scenario,
        &world,
        ts,
        super::RunFacts {
            steps,
            simulated_time_s: world.time,
            wall_seconds,
            setup_wall_seconds: 0.0,
        },
        obs,
    ))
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

/// A progress bar that draws only on a terminal.
pub fn progress_bar(enabled: bool, steps: u64) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(steps);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} steps, eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}
