//! The study's friction test, in simulation: the pot is set down on the soil bed, and the bed
//! is tilted slowly until the pot slides; the static friction coefficient is μ = tan φ at the
//! onset of sliding.
//!
//! Tilting the bed is done by turning gravity (about the y axis) at the tilt rate, which is the
//! same thing in the bed's frame. The bed is held as a rigid rough surface while it tilts (its
//! particles sleep and nothing wakes them), so only the pot responds. The onset is the first
//! moment the pot's base has travelled `slide_distance` down the slope since the tilt began
//! (a distance, so that the settling pot's tremor is not taken for sliding); if the pot's top
//! travels a quarter of the pot's height while its base has gone less than half the slide
//! distance, the pot is reported as tipping over instead (a tall pot
//! on a narrow base tips before it slides: use a low block cut from the substrate, as
//! `scenarios/incline.toml` does).

use super::drop::{assemble, PotOnSoil};
use super::{RunOptions, Summary};
use crate::dem::Vec3;
use crate::io::plot::{line_plot, Curve};
use crate::io::series::SeriesWriter;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// The `[incline]` table of an incline scenario.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InclineSpec {
    /// Tilt at which the turning starts, degrees.
    #[serde(default = "default_start")]
    pub start_angle_deg: f64,
    /// Tilt at which the run gives up, degrees.
    #[serde(default = "default_max")]
    pub max_angle_deg: f64,
    /// Tilt rate, degrees per second.
    #[serde(default = "default_rate")]
    pub rate_deg_s: f64,
    /// Time the pot is given to come to rest on the level bed before the tilt, s.
    #[serde(default = "default_settle")]
    pub settle_time: f64,
    /// Down-slope travel of the pot's base (since the tilt began) that counts as sliding, m.
    #[serde(default = "default_slide_distance")]
    pub slide_distance: f64,
}

fn default_start() -> f64 {
    20.0
}
fn default_max() -> f64 {
    60.0
}
fn default_rate() -> f64 {
    20.0
}
fn default_settle() -> f64 {
    0.1
}
fn default_slide_distance() -> f64 {
    1e-3
}

impl Default for InclineSpec {
    fn default() -> Self {
        Self {
            start_angle_deg: default_start(),
            max_angle_deg: default_max(),
            rate_deg_s: default_rate(),
            settle_time: default_settle(),
            slide_distance: default_slide_distance(),
        }
    }
}

impl InclineSpec {
    /// Checks ranges; `at` names the scenario file.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "{at}: key 'incline.{key}': found {found}, expected {expected}"
            ))
        };
        if !(0.0..90.0).contains(&self.start_angle_deg) {
            return bad(
                "start_angle_deg",
                self.start_angle_deg,
                "an angle in [0, 90)",
            );
        }
        if !(self.max_angle_deg > self.start_angle_deg && self.max_angle_deg < 90.0) {
            return bad(
                "max_angle_deg",
                self.max_angle_deg,
                "an angle above start_angle_deg and below 90",
            );
        }
        if !(self.rate_deg_s > 0.0 && self.rate_deg_s.is_finite()) {
            return bad(
                "rate_deg_s",
                self.rate_deg_s,
                "a rate > 0 (degrees per second)",
            );
        }
        if !(self.settle_time >= 0.0 && self.settle_time.is_finite()) {
            return bad("settle_time", self.settle_time, "≥ 0 (s)");
        }
        if !(self.slide_distance > 0.0 && self.slide_distance.is_finite()) {
            return bad("slide_distance", self.slide_distance, "a distance > 0 (m)");
        }
        Ok(())
    }
}

/// How the tilt test ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Onset {
    /// The pot slid: μ = tan φ.
    Slide,
    /// The pot tipped over before sliding.
    Tip,
    /// Neither happened up to the largest tilt.
    None,
}

/// Runs an incline scenario.
pub fn run(scenario: &Scenario, out: &Path, options: &RunOptions) -> Result<Summary, String> {
    let spec = scenario.spec.drop.as_ref().ok_or_else(|| {
        format!(
            "{}: kind = \"incline\" needs a [drop] table (the pot, the bed, the set-down height)",
            scenario.origin
        )
    })?;
    let tilt = scenario.spec.incline.clone().unwrap_or_default();
    let PotOnSoil {
        mut world,
        n_soil,
        pot_mass,
        ts,
        released_at,
        facts,
        relax_seconds,
        ..
    } = assemble(scenario, spec, &|| false)?;
    let g = world.config.gravity.length();
    let started = Instant::now();
    let is_pot = |id: u32| id >= n_soil;
    let pot_centre = |w: &crate::dem::world::World| {
        let p = &w.particles;
        let (mut x, mut v) = (Vec3::ZERO, Vec3::ZERO);
        for k in 0..p.len() {
            if is_pot(p.id[k]) {
                x += p.position[k] * p.mass[k];
                v += p.velocity[k] * p.mass[k];
            }
        }
        (x / pot_mass, v / pot_mass)
    };
    // Set down and come to rest on the level bed.
    let settle_steps = (tilt.settle_time / ts.dt).ceil() as u64;
    for _ in 0..settle_steps {
        world
            .step()
            .map_err(|e| format!("{}: {e}", scenario.origin))?;
    }
    // The bed becomes a rigid rough surface: every soil particle sleeps for good.
    world.put_to_sleep(|p, k| is_pot(p.id[k]));
    world.config.wake_speed = f64::INFINITY;
    // Turning gravity is not work the energy balance can book: the guard stays off.
    world.config.guards.energy = None;
    // Base and top layers of the pot as it rests.
    let p = &world.particles;
    let pot_z: Vec<(usize, f64)> = (0..p.len())
        .filter(|&k| is_pot(p.id[k]))
        .map(|k| (k, p.position[k].z))
        .collect();
    let lowest = pot_z.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
    let highest = pot_z.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
    let layer = 2.0 * spec.pot.radius;
    let base_ids: Vec<u32> = pot_z
        .iter()
        .filter(|x| x.1 < lowest + layer)
        .map(|x| p.id[x.0])
        .collect();
    let top_ids: Vec<u32> = pot_z
        .iter()
        .filter(|x| x.1 > highest - layer)
        .map(|x| p.id[x.0])
        .collect();
    let (start_centre, _) = pot_centre(&world);

    let columns: Vec<String> = [
        "time_s",
        "tilt_deg",
        "pot_downslope_displacement_m",
        "base_downslope_speed_m_s",
        "top_downslope_speed_m_s",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut series = SeriesWriter::create(&out.join("series.csv"), &columns)?;
    let series_every = ((scenario.spec.output.series_interval / ts.dt).round() as u64).max(1);
    let tilt_steps =
        ((tilt.max_angle_deg - tilt.start_angle_deg) / tilt.rate_deg_s / ts.dt).ceil() as u64;
    let bar = super::settle::progress_bar(options.progress, tilt_steps);
    // Mean down-slope position (x) and speed of a set of pot particles.
    let mean_along = |w: &crate::dem::world::World, ids: &[u32]| {
        let index = w.particles.index_of_ids();
        let (mut x, mut v, mut mass) = (0.0, 0.0, 0.0);
        for &id in ids {
            if let Some(k) = index.get(id as usize).copied().flatten() {
                let k = k as usize;
                let m = w.particles.mass[k];
                x += m * w.particles.position[k].x;
                v += m * w.particles.velocity[k].x;
                mass += m;
            }
        }
        if mass > 0.0 {
            (x / mass, v / mass)
        } else {
            (0.0, 0.0)
        }
    };
    // The soft block leans elastically before anything gives way: only a top that has gone
    // a quarter of the block's height further than the base counts as tipping.
    let tip_distance = (0.25 * (highest - lowest)).max(3.0 * tilt.slide_distance);
    let (base_start, _) = mean_along(&world, &base_ids);
    let (top_start, _) = mean_along(&world, &top_ids);
    let mut onset = Onset::None;
    let mut onset_angle = f64::NAN;
    let mut curve = Vec::new();
    let mut taken = settle_steps;
    for step in 1..=tilt_steps {
        let phi = (tilt.start_angle_deg + tilt.rate_deg_s * step as f64 * ts.dt).to_radians();
        // In the bed's frame gravity turns about y; down the slope is +x of the bed.
        world.config.gravity = Vec3::new(g * phi.sin(), 0.0, -g * phi.cos());
        world
            .step()
            .map_err(|e| format!("{}: {e}", scenario.origin))?;
        taken += 1;
        let check = step % 20 == 0;
        if check || step % series_every == 0 {
            let (base_x, base) = mean_along(&world, &base_ids);
            let (top_x, top) = mean_along(&world, &top_ids);
            let (base_moved, top_moved) = (base_x - base_start, top_x - top_start);
            let (centre, _) = pot_centre(&world);
            let moved = (centre - start_centre).x;
            if step % series_every == 0 {
                series.row(&[world.time - released_at, phi.to_degrees(), moved, base, top])?;
                curve.push((phi.to_degrees(), moved * 1e3));
            }
            if check && base_moved > tilt.slide_distance {
                onset = Onset::Slide;
            } else if check && top_moved > tip_distance && base_moved < 0.5 * tilt.slide_distance {
                onset = Onset::Tip;
            }
            if onset != Onset::None {
                onset_angle = phi.to_degrees();
                break;
            }
        }
        if step % 200 == 0 {
            bar.set_position(step);
        }
    }
    bar.finish_and_clear();
    let wall_seconds = started.elapsed().as_secs_f64();
    line_plot(
        &out.join("incline.svg"),
        &format!("{}: pot displacement down the slope", scenario.spec.name),
        "tilt (degrees)",
        "displacement (mm)",
        &[Curve {
            label: "pot centre",
            points: curve,
        }],
        false,
    )?;
    let mut obs = serde_json::Map::new();
    obs.insert("onset".into(), json!(onset));
    obs.insert(
        "slide_angle_deg".into(),
        json!(if onset == Onset::Slide {
            Some(onset_angle)
        } else {
            None
        }),
    );
    obs.insert(
        "static_friction".into(),
        json!(if onset == Onset::Slide {
            Some(onset_angle.to_radians().tan())
        } else {
            None
        }),
    );
    obs.insert(
        "tip_angle_deg".into(),
        json!(if onset == Onset::Tip {
            Some(onset_angle)
        } else {
            None
        }),
    );
    obs.insert("pot_mass_kg".into(), json!(pot_mass));
    obs.insert("tilt".into(), json!(tilt));
    obs.extend(facts);
    Ok(Summary::of_world(
        scenario,
        &world,
        ts,
        super::RunFacts {
            steps: taken,
            simulated_time_s: world.time - released_at,
            wall_seconds,
            setup_wall_seconds: relax_seconds,
        },
        obs,
    ))
}
