//! Per-particle time series: chosen particles (by stable id, or every particle of a
//! material) written with their position, velocity, angular velocity, force and torque
//! every few steps, one row per particle, into `track_<name>.csv`. For validation cases
//! (a sphere rolling to rest, a pair colliding) and for following single pieces of a pot.
//!
//! ```toml
//! [[probe]]
//! type = "track"
//! name = "pair"
//! ids = [0, 1]              # or: material = "pot"
//! every = 10                # steps between samples (default 1); or interval = 0.001 (s)
//! ```

use super::{Moment, Probe, ProbeSchema, ProbeSettings};
use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::io::series::SeriesWriter;
use crate::scenario::kinds::from_table;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// The `[[probe]]` table of a tracking probe.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Name of the probe: its file is `track_<name>.csv`.
    pub name: String,
    /// Stable ids of the particles to follow.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ids: Vec<u32>,
    /// Or: follow every particle of this material.
    pub material: Option<String>,
    /// Steps between samples (default 1).
    pub every: Option<u64>,
    /// Or: simulated seconds between samples.
    pub interval: Option<f64>,
    #[serde(skip)]
    at: String,
}

const COLUMNS: [&str; 18] = [
    "time_s", "step", "id", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s",
    "wy_rad_s", "wz_rad_s", "fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm",
];

fn parse(table: toml::Table, at: &str) -> Result<Arc<dyn ProbeSettings>, String> {
    let mut spec: TrackSpec = from_table(table, at, "")?;
    spec.at = at.to_string();
    let bad = |key: &str, why: String| Err(format!("{at}: key '{key}': {why}"));
    if spec.name.is_empty() || spec.name.contains(['/', '\\']) {
        return bad(
            "name",
            format!("found \"{}\", expected a plain file-name part", spec.name),
        );
    }
    match (spec.ids.is_empty(), &spec.material) {
        (true, None) => return bad("ids", "missing; give 'ids' or 'material'".into()),
        (false, Some(_)) => {
            return bad(
                "material",
                "give either 'ids' or 'material', not both".into(),
            )
        }
        _ => {}
    }
    match (spec.every, spec.interval) {
        (Some(_), Some(_)) => {
            return bad(
                "interval",
                "give either 'every' or 'interval', not both".into(),
            )
        }
        (Some(0), None) => return bad("every", "found 0, expected at least 1 step".into()),
        (None, Some(t)) if !(t > 0.0 && t.is_finite()) => {
            return bad("interval", format!("found {t}, expected a time > 0 (s)"))
        }
        _ => {}
    }
    Ok(Arc::new(spec))
}

inventory::submit! {
    ProbeSchema {
        name: "track",
        summary: "per-particle position, velocity, spin, force and torque of chosen particles (ids or a material) every few steps: track_<name>.csv",
        parse,
    }
}

impl ProbeSettings for TrackSpec {
    fn name(&self) -> &str {
        &self.name
    }

    fn resolved(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    fn attach(&self, world: &World) -> Result<Box<dyn Probe>, String> {
        let material = match &self.material {
            Some(name) => Some(world.materials.index_of(name).ok_or_else(|| {
                format!(
                    "{}: key 'material': unknown material \"{name}\" (the model has {:?})",
                    self.at,
                    world
                        .materials
                        .materials()
                        .iter()
                        .map(|m| m.name.as_str())
                        .collect::<Vec<_>>()
                )
            })?),
            None => None,
        };
        let known = world.particles.index_of_ids();
        if let Some(id) = self
            .ids
            .iter()
            .find(|&&id| known.get(id as usize).copied().flatten().is_none())
        {
            return Err(format!(
                "{}: key 'ids': no particle has id {id} (ids run from 0 to {})",
                self.at,
                world.particles.len().saturating_sub(1)
            ));
        }
        let every = match (self.every, self.interval) {
            (Some(n), _) => n,
            (None, Some(t)) => ((t / world.config.dt).round() as u64).max(1),
            (None, None) => 1,
        };
        Ok(Box::new(ParticleTrack {
            file: format!("track_{}.csv", self.name),
            ids: self.ids.clone(),
            material,
            every,
            writer: None,
            resume_bytes: None,
        }))
    }
}

/// The probe a [`TrackSpec`] attaches.
pub struct ParticleTrack {
    file: String,
    ids: Vec<u32>,
    material: Option<u16>,
    every: u64,
    writer: Option<SeriesWriter>,
    resume_bytes: Option<u64>,
}

impl Probe for ParticleTrack {
    fn start(&mut self, out: &Path) -> Result<(), String> {
        let columns: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
        let path = out.join(&self.file);
        self.writer = Some(match self.resume_bytes {
            Some(bytes) => SeriesWriter::reopen(&path, &columns, bytes)?,
            None => SeriesWriter::create(&path, &columns)?,
        });
        Ok(())
    }

    fn observe(&mut self, world: &World, at: Moment) -> Result<(), String> {
        if !at.step.is_multiple_of(self.every) {
            return Ok(());
        }
        let p = &world.particles;
        let chosen: Vec<usize> = match self.material {
            Some(m) => {
                let mut ks: Vec<usize> = (0..p.len()).filter(|&k| p.material[k] == m).collect();
                ks.sort_by_key(|&k| p.id[k]);
                ks
            }
            None => {
                let index = p.index_of_ids();
                self.ids
                    .iter()
                    .filter_map(|&id| index.get(id as usize).copied().flatten())
                    .map(|k| k as usize)
                    .collect()
            }
        };
        let writer = self
            .writer
            .as_mut()
            .ok_or("track probe used before start")?;
        for k in chosen {
            let mut fields = vec![
                format!("{:.9e}", at.time),
                at.step.to_string(),
                p.id[k].to_string(),
            ];
            for v in [
                p.position[k],
                p.velocity[k],
                p.omega[k],
                p.force[k],
                p.torque[k],
            ] {
                fields.extend(v.to_array().iter().map(|x| format!("{x:.9e}")));
            }
            writer.line(&fields)?;
        }
        Ok(())
    }

    fn save(&self, out: &mut Encoder) {
        self.writer.as_ref().map_or(0, |w| w.bytes()).save(out);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), String> {
        self.resume_bytes = Some(Persist::load(input)?);
        Ok(())
    }
}
