//! Probes: measuring pieces that watch a world as it steps and report at the end. An
//! experiment composes the ones it needs (the drop: a pressure film fed by the pot–soil
//! contacts, the pot's centre of mass, the rebound and rest detectors, the balance), and a
//! scenario may attach more to a run of any kind with `[[probe]]` tables, each naming a
//! registered probe type:
//!
//! ```toml
//! [[probe]]
//! type = "track"            # per-particle position, velocity, spin, force, torque
//! name = "pair"
//! ids = [0, 1]              # or: material = "pot"
//! every = 10                # steps between rows (or interval = 0.001 s)
//! ```
//!
//! Every probe saves and restores its own state, so a checkpointed run resumes with its
//! probes where they were. A new attachable probe is one file that defines its settings
//! ([`ProbeSettings`]) and its probe ([`Probe`]) and submits a [`ProbeSchema`].
//!
//! - [`film_feed`]: the pressure film under the contacts between two materials;
//! - [`body`]: the centre of mass and its velocity of a set of particles;
//! - [`rebound`]: impact, rebound apex and rest of a tracked body;
//! - [`balance`]: the mass still bonded to an anchor (matrix loss);
//! - [`track`]: per-particle time series (attachable as `type = "track"`).

pub mod balance;
pub mod body;
pub mod film_feed;
pub mod rebound;
pub mod track;

use crate::dem::world::World;
use crate::io::binary::{Decoder, Encoder};
use std::fmt::Debug;
use std::path::Path;
use std::sync::Arc;

/// When a probe is asked to look: after step `step`, at `time` since the run's clock origin.
#[derive(Clone, Copy, Debug)]
pub struct Moment {
    /// The step just taken (0 before the first).
    pub step: u64,
    /// Simulated time since the experiment's clock origin, s.
    pub time: f64,
}

/// A measuring piece attached to a run.
pub trait Probe: Send {
    /// Opens the probe's output files in `out`: created afresh, or, after
    /// [`Probe::restore`], reopened where the checkpoint left them.
    fn start(&mut self, _out: &Path) -> Result<(), String> {
        Ok(())
    }
    /// Looks at the world after a step.
    fn observe(&mut self, world: &World, at: Moment) -> Result<(), String>;
    /// Writes what the probe reports at the end: files into `out`, values into
    /// `observables`.
    fn finish(
        &mut self,
        _world: &World,
        _out: &Path,
        _observables: &mut serde_json::Map<String, serde_json::Value>,
    ) -> Result<(), String> {
        Ok(())
    }
    /// Writes the probe's state into a checkpoint.
    fn save(&self, out: &mut Encoder);
    /// Replaces the state with what [`Probe::save`] wrote.
    fn restore(&mut self, input: &mut Decoder) -> Result<(), String>;
}

/// The settings of one `[[probe]]` table, parsed and checked.
pub trait ProbeSettings: Debug + Send + Sync {
    /// The probe's name (its output files and observables carry it).
    fn name(&self) -> &str;
    /// The table as resolved, for checkpoints.
    fn resolved(&self) -> serde_json::Value;
    /// A probe on `world`; `materials` names the world's materials by index.
    fn attach(&self, world: &World) -> Result<Box<dyn Probe>, String>;
}

/// Parses one `[[probe]]` table (its `type` key removed); `at` names the file and entry.
pub type ProbeParser = fn(toml::Table, &str) -> Result<Arc<dyn ProbeSettings>, String>;

/// A registered probe type.
pub struct ProbeSchema {
    /// The name `type = "..."` gives.
    pub name: &'static str,
    /// One line on what it measures.
    pub summary: &'static str,
    /// Parses its table.
    pub parse: ProbeParser,
}

inventory::collect!(ProbeSchema);

/// Every registered probe type, sorted by name.
pub fn probe_types() -> Vec<&'static ProbeSchema> {
    let mut all: Vec<_> = inventory::iter::<ProbeSchema>().collect();
    all.sort_by_key(|p| p.name);
    all
}

/// Parses the `[[probe]]` tables of the scenario `origin`.
pub fn parse_probes(
    tables: &[toml::Table],
    origin: &str,
) -> Result<Vec<Arc<dyn ProbeSettings>>, String> {
    let mut out: Vec<Arc<dyn ProbeSettings>> = Vec::new();
    for (k, table) in tables.iter().enumerate() {
        let at = format!("{origin}: [[probe]] #{}", k + 1);
        let mut table = table.clone();
        let kind = match table.remove("type") {
            Some(toml::Value::String(s)) => s,
            Some(other) => {
                return Err(format!(
                    "{at}: key 'type': expected a string, found {}",
                    other.type_str()
                ))
            }
            None => {
                return Err(format!(
                    "{at}: key 'type': missing; expected one of {:?}",
                    names()
                ))
            }
        };
        let schema = inventory::iter::<ProbeSchema>()
            .find(|p| p.name == kind)
            .ok_or_else(|| {
                format!(
                    "{at}: key 'type': found \"{kind}\", expected one of {:?}",
                    names()
                )
            })?;
        let probe = (schema.parse)(table, &at)?;
        if out.iter().any(|p| p.name() == probe.name()) {
            return Err(format!(
                "{at}: key 'name': \"{}\" is taken by an earlier probe; expected a name of its own",
                probe.name()
            ));
        }
        out.push(probe);
    }
    Ok(out)
}

fn names() -> Vec<&'static str> {
    probe_types().into_iter().map(|p| p.name).collect()
}
