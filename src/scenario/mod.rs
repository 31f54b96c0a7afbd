//! Scenario files: an experiment as TOML. A scenario names its kind, a model (a file, or an
//! inline `[model]` table), the particles and walls to build, the time step rule, the outputs
//! and the kind's own tables. Unknown keys are errors, and every error names the file, the
//! key and what was expected.
//!
//! - [`spec`]: the keys every kind shares; [`kinds`]: the registry through which a kind
//!   parses and checks its own tables;
//! - [`validate`](mod@validate): the checks of the common keys; [`particles`] and
//!   [`walls`]: the blocks and walls, their checks and builders; [`timestep`]: the step and
//!   its contact-time check; [`guard_spec`]: the `[guards]` table.
//!
//! ```toml
//! name = "settle-soil-bed"
//! kind = "settle"
//! model = "../models/soil-sandy-loam.toml"
//!
//! [time]
//! duration = 0.5            # s of simulated time
//! rayleigh_fraction = 0.2   # or: dt = 7.6e-5
//! # multiple_time_stepping = true: pairs and bonds among particles of a material whose own
//! # Rayleigh time is at least twice the step's, every few steps (max_slow_ratio limits it;
//! # fast_layers = n steps those within n neighbour hops of a fast particle or of one a
//! # moving wall touches every step)
//! # steps_per_contact = 8.0: adaptive sub-stepping, a step split into up to max_substeps
//! # (default 8) equal sub-steps while the quickest contact under way spans fewer steps
//!
//! [[particles]]
//! material = "soil"
//! radius = 0.003
//! region_min = [0.0, 0.0, 0.0]
//! region_max = [0.1, 0.1, 0.1]
//! spacing = 0.007
//! jitter = 0.0004
//!
//! [[wall]]
//! type = "box_container"
//! name = "bin"
//! material = "soil"
//! min = [0.0, 0.0, 0.0]
//! max = [0.1, 0.1, 0.3]
//! ```

use crate::dem::material::MaterialTable;
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::dem::world::World;
use crate::model::ModelSpec;
use crate::probes::ProbeSettings;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub mod guard_spec;
pub mod kinds;
pub mod particles;
pub mod spec;
pub mod timestep;
pub mod validate;
pub mod walls;

pub use crate::dem::timestep::TimeStepReport;
pub use guard_spec::GuardSpec;
pub use kinds::{kind_names, kind_schema, KindSchema, KindSettings, KindTables};
pub use particles::{Arrangement, ParticleBlock};
pub use spec::{ModelRef, OutputSpec, ScenarioSpec, SolverSpec, TimeSpec};
pub use walls::WallSpec;

/// The scenario built into the binary: `dibble run` with no file runs it (the study's 350 mm
/// free drop; its soil bed and pot are cached in `scenarios/cache/` under the working
/// directory).
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/drop-350mm.toml");
/// The model the default scenario names.
pub const DEFAULT_MODEL: &str = include_str!("../../models/pot-72cell.toml");

/// A loaded, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file it came from (for messages and relative paths).
    pub origin: String,
    /// Its directory.
    pub base_dir: PathBuf,
    /// The common keys as written.
    pub spec: ScenarioSpec,
    /// The kind's own tables, parsed and checked by the kind.
    pub settings: Arc<dyn KindSettings>,
    /// The file's top level as written (its model not inlined), from which sweeps derive
    /// scenarios of their own.
    pub source: toml::Table,
    /// The probes its `[[probe]]` tables attach to the run.
    pub probes: Vec<Arc<dyn ProbeSettings>>,
    /// The model as read.
    pub model: ModelSpec,
    /// Where the model came from.
    pub model_origin: String,
}

impl Scenario {
    /// Reads and validates a scenario file and the model it names.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read scenario file: {e}", path.display()))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str(&text, &path.display().to_string(), &base, None)
    }

    /// The scenario and its model as resolved (defaults filled in), as JSON: what a
    /// checkpoint records so that a resumed run can be refused when either changed.
    pub fn resolved_json(&self) -> String {
        let mut scenario = match serde_json::to_value(&self.spec) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        };
        scenario.extend(self.settings.resolved());
        serde_json::json!({ "scenario": scenario, "model": &self.model }).to_string()
    }

    /// The built-in default scenario.
    pub fn builtin_default() -> Self {
        Self::from_str(
            DEFAULT_SCENARIO,
            "<built-in scenarios/drop-350mm.toml>",
            Path::new("scenarios"),
            Some(DEFAULT_MODEL),
        )
        .expect("the built-in scenario is valid")
    }

    /// Parses scenario text; `origin` names it in messages, `base_dir` resolves relative
    /// paths, `model_text` (if given) replaces reading the model file.
    pub fn from_str(
        text: &str,
        origin: &str,
        base_dir: &Path,
        model_text: Option<&str>,
    ) -> Result<Self, String> {
        let spec: ScenarioSpec = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let source: toml::Table = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        let (model, model_origin) = match (&spec.model, model_text) {
            (ModelRef::File(f), Some(t)) => (
                toml::from_str(t).map_err(|e| format!("{f}: {e}"))?,
                format!("<built-in {f}>"),
            ),
            (ModelRef::File(f), None) => {
                let p = base_dir.join(f);
                (ModelSpec::load(&p)?, p.display().to_string())
            }
            (ModelRef::Inline(t), _) => (
                t.clone()
                    .try_into()
                    .map_err(|e| format!("{origin}: [model]: {e}"))?,
                format!("{origin} [model]"),
            ),
        };
        let kind = kind_schema(&spec.kind).ok_or_else(|| {
            format!(
                "{origin}: key 'kind': found \"{}\", expected one of {:?}",
                spec.kind,
                kind_names()
            )
        })?;
        let own: toml::Table = source
            .iter()
            .filter(|(k, _)| !spec::COMMON_KEYS.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if let Some(key) = own.keys().find(|k| !kind.tables.contains(&k.as_str())) {
            let mut known: Vec<&str> = spec::COMMON_KEYS.to_vec();
            known.extend(kind.tables);
            return Err(format!(
                "{origin}: unknown key '{key}'; a scenario of kind \"{}\" takes {known:?}",
                kind.name
            ));
        }
        let settings = (kind.parse)(own, origin)?;
        let probes = crate::probes::parse_probes(&spec.probes, origin)?;
        let s = Self {
            origin: origin.to_string(),
            base_dir: base_dir.to_path_buf(),
            spec,
            settings,
            probes,
            source,
            model,
            model_origin,
        };
        s.validate()?;
        Ok(s)
    }

    /// The kind's settings as their own type `T` (what the kind's parser made).
    pub fn settings_as<T: 'static>(&self) -> Result<&T, String> {
        self.settings.as_any().downcast_ref::<T>().ok_or_else(|| {
            format!(
                "{}: kind = \"{}\" has no settings of type {}",
                self.origin,
                self.spec.kind,
                std::any::type_name::<T>()
            )
        })
    }

    /// Which run a summary of this scenario is of.
    pub fn label(&self) -> crate::run::RunLabel {
        crate::run::RunLabel {
            scenario: self.spec.name.clone(),
            kind: self.spec.kind.clone(),
            seed: self.spec.seed,
        }
    }

    fn err(&self, key: &str, msg: impl std::fmt::Display) -> String {
        format!("{}: key '{}': {}", self.origin, key, msg)
    }

    /// Builds the material table, particles and walls.
    pub fn build_parts(&self) -> Result<(MaterialTable, Particles, Vec<Wall>), String> {
        let table = self.model.build(&self.model_origin)?;
        let mut particles = Particles::new();
        let mut rng = crate::rng::SplitMix64::new(self.spec.seed ^ 0x6469_6262_6c65);
        for (k, b) in self.spec.particles.iter().enumerate() {
            let start = particles.len();
            b.place(&table, &self.base_dir, &mut rng, &mut particles)?;
            if particles.len() == start {
                return Err(self.err(
                    &format!("particles[{k}]"),
                    "the block holds no particle (region smaller than one diameter?)",
                ));
            }
        }
        let mut walls = Vec::new();
        for w in &self.spec.walls {
            walls::build_wall(w, &table, &mut walls)
                .map_err(|e| format!("{}: {e}", self.origin))?;
        }
        Ok((table, particles, walls))
    }

    /// Builds the world the scenario describes.
    pub fn build_world(&self) -> Result<(World, TimeStepReport), String> {
        let (table, particles, walls) = self.build_parts()?;
        let report = self.time_step(&table, &particles)?;
        let config = self.spec.solver.world_config(&report);
        let config = self.spec.guards.apply(config, &table, &particles, &walls);
        let world = World::new(particles, table, walls, config)
            .map_err(|e| format!("{}: {e}", self.origin))?;
        Ok((world, report))
    }
}
