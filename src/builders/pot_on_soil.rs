//! The pot-on-soil assembly that the bench tests start from: a bonded plug-seedling pot held
//! just above a bonded soil bed at rest, ready to be released at the speed of a fall from a
//! height. Its recipe ([`PotOnSoilSpec`]: the bed, the pot, the bonding and the bed's
//! relaxation) is apart from what each experiment does with it; the bed and the pot are
//! built once and cached in a directory beside the scenario, by a hash of their recipe.
//!
//! In a scenario file the recipe's keys sit in the `[drop]` table beside the experiment's
//! own ([`PotOnSoilSpec::KEYS`] says which are the recipe's).

use super::pot::{self, PotSpec};
use super::snapshot;
use super::soil::{self, SoilBedSpec};
use crate::dem::bonds::BondOscillation;
use crate::dem::particles::Particles;
use crate::dem::timestep::MAX_BOND_OMEGA_DT;
use crate::dem::world::World;
use crate::dem::Vec3;
use crate::model::ModelSpec;
use crate::scenario::kinds::{from_table, split_keys};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

/// How the pot-on-soil assembly is built: the recipe keys of a `[drop]` table.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PotOnSoilSpec {
    /// The soil bed.
    #[serde(default)]
    pub soil: SoilBedSpec,
    /// The pot.
    #[serde(default)]
    pub pot: PotSpec,
    /// Pairs closer than this factor × (R_i + R_j) get a bond.
    #[serde(default = "default_bond_factor")]
    pub bond_radius_factor: f64,
    /// Longest time the loaded, freshly bonded bed is given to come to rest before the pot
    /// is released, s.
    #[serde(default = "default_relax_time")]
    pub soil_relax_time: f64,
    /// The bed counts as at rest when no particle moves faster than this, m/s.
    #[serde(default = "default_relax_speed")]
    pub soil_relax_speed: f64,
    /// Where built soil beds and pots are cached, relative to the scenario (default
    /// `cache/` beside it).
    pub cache_dir: Option<String>,
    /// Root strands through the pot, whose bonds are stronger (none by default).
    #[serde(default)]
    pub roots: RootSpec,
    /// The seedling's shoot on the root ball (none by default: the pot alone).
    #[serde(default)]
    pub seedling: SeedlingSpec,
}

/// The whole seedling: its shoot (stem and leaves, above the pot) as mass carried by the
/// root ball. The study dropped pots and whole seedlings (its Table 4); the shoot adds to the
/// mass that lands, not to the substrate the balance weighs for matrix loss.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SeedlingSpec {
    /// Mass of the stem and leaves, kg (0: the pot alone). Shared evenly among the anchor's
    /// particles (the stem and root ball), each made that much denser.
    #[serde(default)]
    pub shoot_mass: f64,
}

/// Root strands through the pot: vertical cylinders at random places in the plug's
/// bottom square, the pot–pot bonds with both ends inside one made `strength_factor` times
/// stronger (tensile and shear), as roots that run through a plug hold its substrate.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RootSpec {
    /// Number of strands (0: no roots).
    #[serde(default)]
    pub strands: u32,
    /// Radius of the zone a strand reinforces, m.
    #[serde(default = "default_root_radius")]
    pub radius: f64,
    /// Strength of a bond along a strand over the model's.
    #[serde(default = "default_root_factor")]
    pub strength_factor: f64,
    /// Seed of the strands' places.
    #[serde(default)]
    pub seed: u64,
}

fn default_root_radius() -> f64 {
    0.002
}
fn default_root_factor() -> f64 {
    3.0
}

impl Default for RootSpec {
    fn default() -> Self {
        Self {
            strands: 0,
            radius: default_root_radius(),
            strength_factor: default_root_factor(),
            seed: 0,
        }
    }
}

/// Root strands placed over a pot: axis positions (x, y) in the world, zone radius and
/// strength factor.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RootStrands {
    /// Strand axes.
    pub axes: Vec<(f64, f64)>,
    /// Zone radius, m.
    pub radius: f64,
    /// Strength factor.
    pub strength_factor: f64,
}

impl RootSpec {
    /// The strands of a pot whose axis is at (x, y) and whose bottom side is `bottom_side`:
    /// axes drawn uniformly over that square from `seed`.
    pub fn place(&self, x: f64, y: f64, bottom_side: f64) -> RootStrands {
        let mut rng = crate::rng::SplitMix64::new(self.seed ^ 0x726f_6f74);
        let half = 0.5 * bottom_side;
        RootStrands {
            axes: (0..self.strands)
                .map(|_| (x + rng.range(-half, half), y + rng.range(-half, half)))
                .collect(),
            radius: self.radius,
            strength_factor: self.strength_factor,
        }
    }
}

impl RootStrands {
    /// Whether a particle at (x, y) lies in a strand's zone.
    pub fn holds(&self, x: f64, y: f64) -> bool {
        self.axes
            .iter()
            .any(|&(ax, ay)| (x - ax).powi(2) + (y - ay).powi(2) <= self.radius * self.radius)
    }
}

pub(crate) fn default_bond_factor() -> f64 {
    1.05
}
pub(crate) fn default_relax_speed() -> f64 {
    1e-3
}
pub(crate) fn default_relax_time() -> f64 {
    0.2
}

impl Default for PotOnSoilSpec {
    fn default() -> Self {
        Self {
            soil: SoilBedSpec::default(),
            pot: PotSpec::default(),
            bond_radius_factor: default_bond_factor(),
            soil_relax_time: default_relax_time(),
            soil_relax_speed: default_relax_speed(),
            cache_dir: None,
            roots: RootSpec::default(),
            seedling: SeedlingSpec::default(),
        }
    }
}

impl PotOnSoilSpec {
    /// The keys of a `[drop]` table that belong to the recipe.
    pub const KEYS: &'static [&'static str] = &[
        "soil",
        "pot",
        "bond_radius_factor",
        "soil_relax_time",
        "soil_relax_speed",
        "cache_dir",
        "roots",
        "seedling",
    ];

    /// Takes the recipe's keys out of the table `[name]` of the scenario `at`, whose other
    /// keys must be among `own_keys` (the experiment's): returns those other keys and the
    /// recipe, parsed and checked.
    pub fn split_from(
        table: toml::Table,
        at: &str,
        name: &str,
        own_keys: &[&str],
    ) -> Result<(toml::Table, Self), String> {
        if let Some(key) = table
            .keys()
            .find(|k| !own_keys.contains(&k.as_str()) && !Self::KEYS.contains(&k.as_str()))
        {
            let mut known: Vec<&str> = own_keys.to_vec();
            known.extend(Self::KEYS);
            return Err(format!(
                "{at}: key '{name}.{key}': unknown; [{name}] takes {known:?}"
            ));
        }
        let (recipe, own) = split_keys(table, Self::KEYS);
        let recipe: Self = from_table(recipe, at, name)?;
        recipe.validate(at, name)?;
        Ok((own, recipe))
    }

    /// Checks ranges; `at` names the scenario file, `table` the table the keys are in.
    pub fn validate(&self, at: &str, table: &str) -> Result<(), String> {
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "{at}: key '{table}.{key}': found {found}, expected {expected}"
            ))
        };
        if !(self.roots.radius > 0.0 && self.roots.radius.is_finite()) {
            return bad("roots.radius", self.roots.radius, "a radius > 0 (m)");
        }
        if !(self.roots.strength_factor > 0.0 && self.roots.strength_factor.is_finite()) {
            return bad(
                "roots.strength_factor",
                self.roots.strength_factor,
                "a factor > 0 (1: as strong as the substrate's bonds)",
            );
        }
        let shoot = self.seedling.shoot_mass;
        if !(shoot >= 0.0 && shoot.is_finite()) {
            return bad(
                "seedling.shoot_mass",
                shoot,
                "a mass ≥ 0 (kg; 0: the pot alone)",
            );
        }
        if !(self.bond_radius_factor > 0.0 && self.bond_radius_factor < 2.0) {
            return bad(
                "bond_radius_factor",
                self.bond_radius_factor,
                "a value in (0, 2)",
            );
        }
        for (key, v) in [
            ("soil.radius", self.soil.radius),
            ("soil.depth", self.soil.depth),
            ("soil.length", self.soil.length),
            ("soil.width", self.soil.width),
            ("pot.radius", self.pot.radius),
            ("pot.height", self.pot.height),
            ("pot.mass", self.pot.mass),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, v, "a value > 0");
            }
        }
        self.soil
            .validate(&format!("{table}.soil."))
            .map_err(|e| format!("{at}: {e}"))?;
        if self.pot.bottom_side <= 0.0 || self.pot.top_side < self.pot.bottom_side {
            return bad(
                "pot.top_side",
                self.pot.top_side,
                "top_side ≥ bottom_side > 0",
            );
        }
        Ok(())
    }
}

/// Builds (or reads from the cache) a soil bed or pot, keyed by its recipe.
pub fn cached<R: Serialize + for<'de> Deserialize<'de>>(
    cache: &Path,
    kind: &str,
    recipe: &str,
    build: impl FnOnce() -> Result<(Vec<(Vec3, f64)>, R), String>,
) -> Result<(Vec<(Vec3, f64)>, R), String> {
    let path = snapshot::cached_path(cache, kind, recipe);
    let report_path = path.with_extension("json");
    if path.exists() && report_path.exists() {
        let report: Result<R, _> = serde_json::from_str(
            &std::fs::read_to_string(&report_path)
                .map_err(|e| format!("{}: {e}", report_path.display()))?,
        );
        if let Ok(report) = report {
            return Ok((snapshot::load(&path)?, report));
        }
    }
    let (particles, report) = build()?;
    snapshot::save(
        &path,
        &[format!("dibble {kind}"), recipe.replace('\n', " ")],
        &particles,
    )?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&report_path, json.as_bytes())?;
    Ok((particles, report))
}

/// The model's entry of one material and of its interaction with itself, as recipe text.
pub fn material_recipe(scenario: &Scenario, name: &str) -> String {
    material_recipe_in(&scenario.model, name)
}

fn material_recipe_in(model: &ModelSpec, name: &str) -> String {
    let mat = model.material.iter().find(|x| x.name == name);
    let ix = model.interaction.iter().find(|t| {
        t.get("materials")
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.iter().all(|s| s.as_str() == Some(name)))
    });
    format!("{mat:?} {ix:?}")
}

/// The recipe of a scenario's soil bed: the text its cached snapshot is named by (a hash)
/// and headed with. It holds the Debug text of the bed's spec, which leaves out a compaction
/// that is not asked for, so beds built before compaction existed keep their snapshots.
pub fn soil_recipe(scenario: &Scenario, soil: &SoilBedSpec) -> String {
    let formed = soil::forming_model(&scenario.model, &soil.material);
    format!(
        "soil-v2 {soil:?} {}",
        material_recipe_in(&formed, &soil.material)
    )
}

/// The soil bed `soil` of `scenario`, from its snapshot in `cache` or built there (formed
/// elastic: [`soil::forming_model`]), with the builder's report.
pub fn cached_soil_bed(
    scenario: &Scenario,
    cache: &Path,
    soil: &SoilBedSpec,
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<(Vec3, f64)>, soil::SoilBedReport), String> {
    cached(cache, "soil", &soil_recipe(scenario, soil), || {
        let formed = soil::forming_model(&scenario.model, &soil.material);
        let table = formed.build(&scenario.model_origin)?;
        soil::build(soil, &table, stop)
    })
}

/// The recipe of a scenario's pot: the text its cached snapshot is named by and headed with.
pub fn pot_recipe(scenario: &Scenario, pot: &PotSpec) -> String {
    format!(
        "pot-v1 {pot:?} {}",
        material_recipe(scenario, &pot.material)
    )
}

/// The directory a pot-on-soil scenario caches its built beds and pots in.
pub fn cache_dir(scenario: &Scenario, spec: &PotOnSoilSpec) -> std::path::PathBuf {
    scenario
        .base_dir
        .join(spec.cache_dir.as_deref().unwrap_or("cache"))
}

/// Where the snapshot of a pot-on-soil scenario's soil bed is cached.
pub fn soil_cache_path(scenario: &Scenario, spec: &PotOnSoilSpec) -> std::path::PathBuf {
    snapshot::cached_path(
        &cache_dir(scenario, spec),
        "soil",
        &soil_recipe(scenario, &spec.soil),
    )
}

/// A bonded pot held just above a bonded, resting soil bed, to be released at the speed of a
/// fall from the drop height: the common start of the drop, bounce and incline experiments.
pub struct PotOnSoil {
    /// The world: bed and pot, bonded, the pot asleep until released.
    pub world: World,
    /// Particles with ids below this are soil, the rest pot.
    pub n_soil: u32,
    /// Stable ids of the anchor (stem and root ball).
    pub anchor: Vec<u32>,
    /// Mass of the pot as it falls, kg: its substrate and the seedling's shoot.
    pub pot_mass: f64,
    /// Of it, the shoot's (stem and leaves, carried by the anchor), kg: not substrate, so
    /// not weighed as matrix.
    pub shoot_mass: f64,
    /// Centre of the pot's footprint on the bed surface.
    pub origin: Vec3,
    /// Speed at release, m/s: that of a free fall from the release height.
    pub impact_speed: f64,
    /// Material index of the soil.
    pub soil_m: u16,
    /// Material index of the pot.
    pub pot_m: u16,
    /// The time step chosen for the pot.
    pub ts: crate::scenario::TimeStepReport,
    /// World time at the release (NaN until [`PotOnSoil::release`]).
    pub released_at: f64,
    /// Facts for summary.json: the bed, the pot, bonds formed, the relaxation.
    pub facts: serde_json::Map<String, serde_json::Value>,
    /// Wall-clock seconds of the bed's relaxation.
    pub relax_seconds: f64,
}

/// The particles and the time step of a run on this recipe, told without building
/// anything (what a batch backend sets a task's time limit by): the bed and the pot counted
/// from their cached snapshots when built, else from their volumes (the bed at its
/// compaction target's solid fraction, else 0.6; the pot at 0.6, its particle density the
/// one that gives it its mass); the step chosen as [`assemble`] chooses it, for one sphere of
/// each at its smallest radius.
pub fn estimated_size(scenario: &Scenario, spec: &PotOnSoilSpec) -> Result<(usize, f64), String> {
    let table = scenario.model.build(&scenario.model_origin)?;
    let material = |name: &str| {
        table
            .index_of(name)
            .ok_or_else(|| format!("{}: material '{name}' is not in the model", scenario.origin))
    };
    let (soil_m, pot_m) = (
        material(&spec.soil.material)?,
        material(&spec.pot.material)?,
    );
    let soil_density = table.material(soil_m).density;
    let cache = cache_dir(scenario, spec);
    let sphere = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let soil_particles = estimated_soil_particles(scenario, &cache, &spec.soil, soil_density);
    let pot_recipe = pot_recipe(scenario, &spec.pot);
    let pot_path = snapshot::cached_path(&cache, "pot", &pot_recipe);
    let built_pot = std::fs::read_to_string(pot_path.with_extension("json"))
        .ok()
        .and_then(|text| serde_json::from_str::<pot::PotReport>(&text).ok());
    let (pot_particles, pot_density) = match built_pot {
        Some(report) => (report.particles, report.particle_density),
        None => {
            let solid = LOOSE_PACKING * spec.pot.volume();
            (
                (solid / sphere(spec.pot.radius)).ceil() as usize,
                spec.pot.mass / solid,
            )
        }
    };
    let mut probe = Particles::new();
    let smallest_soil = spec.soil.radius * (1.0 - spec.soil.radius_spread);
    probe.push(Vec3::ZERO, smallest_soil, soil_m, soil_density);
    probe.push(Vec3::ZERO, spec.pot.radius, pot_m, pot_density);
    let dt = scenario.time_step(&table, &probe)?.dt;
    Ok((soil_particles + pot_particles, dt))
}

/// Solid fraction a bed or pot is estimated at when nothing says better.
const LOOSE_PACKING: f64 = 0.6;

/// The spheres of the soil bed `soil` (particle density `soil_density`), told without
/// building it: counted from its snapshot in `cache` when built, else from the bin's volume
/// at the compaction target's solid fraction (0.6 without one).
pub fn estimated_soil_particles(
    scenario: &Scenario,
    cache: &Path,
    soil: &SoilBedSpec,
    soil_density: f64,
) -> usize {
    let path = snapshot::cached_path(cache, "soil", &soil_recipe(scenario, soil));
    match snapshot::load(&path) {
        Ok(built) => built.len(),
        Err(_) => {
            let fraction = soil
                .compaction
                .as_ref()
                .and_then(|c| c.target_bulk_density)
                .map_or(LOOSE_PACKING, |t| t / soil_density);
            let sphere = 4.0 / 3.0 * std::f64::consts::PI * soil.radius.powi(3);
            (fraction * soil.length * soil.width * soil.depth / sphere).ceil() as usize
        }
    }
}

/// Builds (or reads from the cache) the bed and the pot, bonds them and lets the bed come to
/// rest with the pot held still above it, `release_height` over the surface as far as its
/// release speed goes ([`PotOnSoil::release`] lets it fall). `stop` (an interrupt) ends the
/// builds and the relaxation early with an error, before anything is cached.
pub fn assemble(
    scenario: &Scenario,
    spec: &PotOnSoilSpec,
    release_height: f64,
    stop: &dyn Fn() -> bool,
) -> Result<PotOnSoil, String> {
    let table = scenario.model.build(&scenario.model_origin)?;
    let bond_params = scenario.model.bond_params(&table, &scenario.model_origin)?;
    let cache = cache_dir(scenario, spec);
    let soil_m = table.index_of(&spec.soil.material).ok_or_else(|| {
        format!(
            "{}: drop.soil.material '{}' is not in the model",
            scenario.origin, spec.soil.material
        )
    })?;
    let pot_m = table.index_of(&spec.pot.material).ok_or_else(|| {
        format!(
            "{}: drop.pot.material '{}' is not in the model",
            scenario.origin, spec.pot.material
        )
    })?;
    let (soil_particles, soil_report) = cached_soil_bed(scenario, &cache, &spec.soil, stop)?;
    let pot_recipe = pot_recipe(scenario, &spec.pot);
    let (pot_particles, pot_report) = cached(&cache, "pot", &pot_recipe, || {
        pot::build(&spec.pot, &table, stop)
    })?;

    // Assemble: bed as built, pot centred over the bin just above the surface, falling at the
    // speed of a free fall from the drop height.
    let gravity = scenario
        .spec
        .solver
        .gravity
        .map(crate::dem::vec3)
        .unwrap_or(Vec3::new(0.0, 0.0, -9.81));
    let g = gravity.length();
    let gap = 2e-4;
    let surface = soil_particles
        .iter()
        .map(|(c, r)| c.z + r)
        .fold(f64::NEG_INFINITY, f64::max);
    let origin = Vec3::new(0.5 * spec.soil.length, 0.5 * spec.soil.width, surface + gap);
    let impact_speed = (2.0 * g * (release_height - gap).max(0.0)).sqrt();
    let mut particles = Particles::new();
    let soil_density = table.material(soil_m).density;
    for (c, r) in &soil_particles {
        particles.push(*c, *r, soil_m, soil_density);
    }
    let n_soil = particles.len() as u32;
    let mut anchor = Vec::new();
    for (c, r) in &pot_particles {
        let id = particles.push(*c + origin, *r, pot_m, pot_report.particle_density);
        particles.velocity[id as usize] = Vec3::new(0.0, 0.0, -impact_speed);
        if spec.pot.is_anchor(*c, Vec3::ZERO) {
            anchor.push(id);
        }
    }
    let shoot_mass = spec.seedling.shoot_mass;
    if shoot_mass > 0.0 {
        if anchor.is_empty() {
            return Err(format!(
                "{}: drop.seedling.shoot_mass: the pot has no anchor particles to carry the \
                 shoot (raise drop.pot.anchor_radius or drop.pot.anchor_depth)",
                scenario.origin
            ));
        }
        let share = shoot_mass / anchor.len() as f64;
        for &id in &anchor {
            particles.add_mass(id as usize, share);
        }
    }
    let pot_mass: f64 = (n_soil as usize..particles.len())
        .map(|k| particles.mass[k])
        .sum();
    let walls = soil::bin_walls(
        soil_m,
        spec.soil.length,
        spec.soil.width,
        surface + release_height + 0.2,
    );
    let ts = scenario.time_step(&table, &particles)?;
    for w in &ts.warnings {
        eprintln!("warning: {}: {w}", scenario.origin);
    }
    let config = scenario.spec.solver.world_config(&ts);
    let config = scenario
        .spec
        .guards
        .apply(config, &table, &particles, &walls);
    let mut world = World::new(particles, table.clone(), walls, config)
        .map_err(|e| format!("{}: {e}", scenario.origin))?;
    let soil_rmin = soil_particles
        .iter()
        .map(|(_, r)| *r)
        .fold(f64::INFINITY, f64::min);
    let relaxed = bond_and_relax(
        &mut world,
        &bond_params,
        BondAndRelax {
            roots: spec.roots.place(origin.x, origin.y, spec.pot.bottom_side),
            n_soil,
            bond_radius_factor: spec.bond_radius_factor,
            soil_rmin,
            pot_rayleigh_time: ts.rayleigh_time,
            relax_time: spec.soil_relax_time,
            relax_speed: spec.soil_relax_speed,
        },
        stop,
    )
    .map_err(|e| format!("{}: {e}", scenario.origin))?;
    let relax_seconds = relaxed.relax_seconds;
    let mut facts = serde_json::Map::new();
    facts.insert("pot_particles".into(), json!(pot_report.particles));
    facts.insert("soil_particles".into(), json!(soil_report.particles));
    facts.insert("soil_bed".into(), json!(soil_report));
    facts.insert("pot".into(), json!(pot_report));
    if shoot_mass > 0.0 {
        facts.insert("shoot_mass_kg".into(), json!(shoot_mass));
    }
    relaxed.insert_facts(&mut facts);
    Ok(PotOnSoil {
        world,
        n_soil,
        anchor,
        pot_mass,
        shoot_mass,
        origin,
        impact_speed,
        soil_m,
        pot_m,
        ts,
        released_at: f64::NAN,
        facts,
        relax_seconds,
    })
}

/// Quadratic air drag on a falling pot, F = ½ ρ_a C_d A v² against the motion: what slows
/// the study's pot over its 50–350 mm fall (about 1 % at 350 mm for C_d ≈ 1 on a 40 mm top).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirDrag {
    /// Drag coefficient C_d (0: no drag).
    pub coefficient: f64,
    /// Air density ρ_a, kg/m³.
    pub air_density: f64,
    /// Frontal area A, m².
    pub frontal_area: f64,
}

impl AirDrag {
    /// The speed after falling `height` from rest under gravity `g` with mass `mass`:
    /// v² = v_t² (1 − exp(−2 g h / v_t²)), v_t² = 2 m g / (ρ_a C_d A) the terminal speed
    /// squared (the exact solution of m dv/dt = m g − ½ ρ_a C_d A v²); √(2 g h) without drag.
    pub fn speed_after_fall(&self, mass: f64, g: f64, height: f64) -> f64 {
        let k = 0.5 * self.air_density * self.coefficient * self.frontal_area;
        if k <= 0.0 || height <= 0.0 {
            return (2.0 * g * height.max(0.0)).sqrt();
        }
        let terminal_sq = mass * g / k;
        (terminal_sq * -(-2.0 * g * height / terminal_sq).exp_m1()).sqrt()
    }
}

impl PotOnSoil {
    /// Slows the release speed to what a fall through air with `drag` gives over the same
    /// height (the assembly's speed is the drag-free one).
    pub fn fall_through_air(&mut self, drag: &AirDrag) {
        let g = self.world.config.gravity.length();
        let height = self.impact_speed.powi(2) / (2.0 * g);
        self.impact_speed = drag.speed_after_fall(self.pot_mass, g, height);
    }

    /// Whether the particle at index `k` of `p` belongs to the pot.
    pub fn is_pot(&self, p: &Particles, k: usize) -> bool {
        p.id[k] >= self.n_soil
    }

    /// Releases the held pot: it wakes and falls at the impact speed, and the energy
    /// account starts from here (the release sets it moving by hand). Sets `released_at`.
    pub fn release(&mut self) {
        let n_soil = self.n_soil;
        let world = &mut self.world;
        world.wake_where(|p, k| p.id[k] >= n_soil);
        for k in 0..world.particles.len() {
            if world.particles.id[k] >= n_soil {
                world.particles.velocity[k] = Vec3::new(0.0, 0.0, -self.impact_speed);
            }
        }
        world.restart_energy_account();
        self.released_at = world.time;
    }
}

/// How a freshly loaded bed and pot are bonded and the bed let come to rest.
#[derive(Clone, Debug)]
pub struct BondAndRelax {
    /// Root strands through the pot (none: no axes).
    pub roots: RootStrands,
    /// Particles with ids below this are soil, the rest pot.
    pub n_soil: u32,
    /// Pairs closer than this factor × (R_i + R_j) get a bond.
    pub bond_radius_factor: f64,
    /// Smallest soil radius, m (the bed's own, longer time step comes from it).
    pub soil_rmin: f64,
    /// Rayleigh time of the pot particles the world's time step was chosen for, s.
    pub pot_rayleigh_time: f64,
    /// Longest relaxation, s of world time.
    pub relax_time: f64,
    /// The bed is at rest when no awake particle is faster than this, m/s.
    pub relax_speed: f64,
}

/// What [`bond_and_relax`] did.
#[derive(Clone, Copy, Debug)]
pub struct Relaxed {
    /// Bonds formed within the soil.
    pub soil_bonds: usize,
    /// Bonds formed within the pot.
    pub pot_bonds: usize,
    /// World time at the end of the relaxation, s.
    pub relax_time: f64,
    /// Steps it took.
    pub relax_steps: u64,
    /// Fastest awake particle at its end, m/s.
    pub relax_speed: f64,
    /// Wall-clock seconds it took.
    pub relax_seconds: f64,
    /// Steps of the run's time step per period of the fastest bond spring (see
    /// [`crate::dem::bonds::BondSet::fastest_oscillation`]; `None`: no bond).
    pub bond_steps_per_period: Option<f64>,
}

impl Relaxed {
    /// Records the bonds formed (`bonds_formed`) and the relaxation (`soil_relaxation`) in
    /// a run's facts.
    pub fn insert_facts(&self, facts: &mut serde_json::Map<String, serde_json::Value>) {
        facts.insert(
            "bonds_formed".into(),
            json!({"soil": self.soil_bonds, "pot": self.pot_bonds}),
        );
        facts.insert(
            "soil_relaxation".into(),
            json!({
                "simulated_time_s": self.relax_time,
                "steps": self.relax_steps,
                "max_speed_after_m_s": self.relax_speed,
            }),
        );
        if let Some(steps) = self.bond_steps_per_period {
            facts.insert("bond_steps_per_period".into(), json!(steps));
        }
    }
}

/// Bonds the soil to itself and the pot to itself, then lets the bed find rest with the pot
/// held still (asleep, so that the bed's own, longer time step is stable), before anything
/// moves it. The pot is left asleep and the world's time step as it was; `stop` ends the
/// relaxation early with [`soil::STOPPED`].
pub fn bond_and_relax(
    world: &mut World,
    bond_params: &[(u16, u16, crate::dem::bonds::BondParams)],
    how: BondAndRelax,
    stop: &dyn Fn() -> bool,
) -> Result<Relaxed, String> {
    let n_soil = how.n_soil;
    let lookup = |a: u16, b: u16| {
        bond_params
            .iter()
            .find(|(x, y, _)| *x == a && *y == b)
            .map(|(_, _, p)| *p)
    };
    let soil_bonds = world.form_bonds_where(lookup, how.bond_radius_factor, |a, b| {
        a < n_soil && b < n_soil
    });
    // Bonds with both ends in a root strand's zone are formed first, stronger; the rest of
    // the pot's after, as the model gives them.
    let p = &world.particles;
    let rooted: rustc_hash::FxHashSet<u32> = (0..p.len())
        .filter(|&k| p.id[k] >= n_soil && how.roots.holds(p.position[k].x, p.position[k].y))
        .map(|k| p.id[k])
        .collect();
    let factor = how.roots.strength_factor;
    let strong = |a: u16, b: u16| {
        lookup(a, b).map(|mut q| {
            q.tensile_strength *= factor;
            q.shear_strength *= factor;
            q
        })
    };
    let root_bonds = if rooted.is_empty() {
        0
    } else {
        world.form_bonds_where(strong, how.bond_radius_factor, |a, b| {
            rooted.contains(&a) && rooted.contains(&b)
        })
    };
    let pot_bonds = root_bonds
        + world.form_bonds_where(lookup, how.bond_radius_factor, |a, b| {
            a >= n_soil && b >= n_soil && !(rooted.contains(&a) && rooted.contains(&b))
        });
    // The bed as loaded has lost its contact history (tangential and rolling springs) and
    // has just been bonded: let it find rest again, with the pot held still in the air (so
    // the bed's own, longer time step is stable), before the pot is released.
    let relax_started = Instant::now();
    let pot_dt = world.config.dt;
    let soil_m = (0..world.particles.len())
        .find(|&k| world.particles.id[k] < n_soil)
        .map_or(0, |k| world.particles.material[k]);
    let soil_mat = world.materials.material(soil_m);
    let soil_rayleigh = crate::dem::timestep::rayleigh_time(
        how.soil_rmin,
        soil_mat.density,
        soil_mat.shear_modulus(),
        soil_mat.poisson_ratio,
    );
    let bond_steps_per_period = check_bond_springs(world, pot_dt)?;
    // The bed's own step, unless its bonds' springs need a shorter one.
    let id = &world.particles.id;
    let soil_bond_omega = world
        .bonds
        .fastest_oscillation(&world.particles, |a, b| id[a] < n_soil && id[b] < n_soil)
        .map_or(0.0, |o| o.omega);
    world.config.dt = (pot_dt * soil_rayleigh / how.pot_rayleigh_time)
        .min(crate::dem::timestep::RELAX_BOND_OMEGA_DT / soil_bond_omega)
        .max(pot_dt);
    // The bed's own step is already its slow step: slow forces would step it beyond.
    let slow_forces = world.config.slow_forces.take();
    world.put_to_sleep(|p, k| p.id[k] < n_soil);
    let mut relax_steps = 0u64;
    let wake_speed = world.config.wake_speed;
    let calm = how.relax_speed;
    // Nothing the settling bed does may wake the pot.
    world.config.wake_speed = f64::INFINITY;
    while world.time < how.relax_time {
        for _ in 0..50 {
            world.step().map_err(|e| format!("soil bed: {e}"))?;
        }
        relax_steps += 50;
        if world.max_awake_speed() < calm {
            break;
        }
        if stop() {
            return Err(soil::STOPPED.into());
        }
    }
    let relax_time = world.time;
    let relax_speed = world.max_awake_speed();
    world.config.dt = pot_dt;
    world.config.slow_forces = slow_forces;
    world.config.wake_speed = wake_speed;
    let relax_seconds = relax_started.elapsed().as_secs_f64();
    Ok(Relaxed {
        soil_bonds,
        pot_bonds,
        relax_time,
        relax_steps,
        relax_speed,
        relax_seconds,
        bond_steps_per_period,
    })
}

/// Refuses bonds whose springs the run's step `dt` cannot follow (ω Δt above
/// [`MAX_BOND_OMEGA_DT`]), and with multiple time stepping the bonds between slow particles
/// at the slow step, naming the bond's materials and the key that sets the spring. Returns
/// the steps a period of the fastest spring at `dt`.
fn check_bond_springs(world: &World, dt: f64) -> Result<Option<f64>, String> {
    let p = &world.particles;
    let refuse = |o: BondOscillation, step: f64, which: &str, remedy: &str| {
        let name = |m: u16| world.materials.material(m).name.clone();
        format!(
            "the [[bond]] of materials [{:?}, {:?}]: its {} spring oscillates at {:.3e} rad/s, {:.1} steps of {which} ({step:.3e} s) a period (bond of particles {:?}); expected at least {:.1} (ω Δt at most {MAX_BOND_OMEGA_DT}): lower {} or {remedy}",
            name(o.materials[0]),
            name(o.materials[1]),
            o.spring.name(),
            o.omega,
            o.steps_per_period(step),
            o.ids,
            std::f64::consts::TAU / MAX_BOND_OMEGA_DT,
            o.spring.stiffness_key(),
        )
    };
    let fastest = world.bonds.fastest_oscillation(p, |_, _| true);
    if let Some(o) = fastest.filter(|o| o.omega * dt > MAX_BOND_OMEGA_DT) {
        return Err(refuse(o, dt, "the time step", "time.rayleigh_fraction"));
    }
    if let Some(slow) = &world.config.slow_forces {
        let slow_dt = slow.ratio as f64 * dt;
        let is_slow = |k: usize| slow.is_slow_material(p.material[k]);
        let fastest_slow = world
            .bonds
            .fastest_oscillation(p, |a, b| is_slow(a) && is_slow(b));
        if let Some(o) = fastest_slow.filter(|o| o.omega * slow_dt > MAX_BOND_OMEGA_DT) {
            return Err(refuse(o, slow_dt, "the slow step", "time.max_slow_ratio"));
        }
    }
    Ok(fastest.map(|o| o.steps_per_period(dt)))
}

#[cfg(test)]
mod tests {
    use crate::scenario::{Scenario, DEFAULT_MODEL, DEFAULT_SCENARIO};
    use std::path::Path;

    /// Two touching spheres of "soil", 3 mm, bonded with normal stiffness `s_n`, at step `dt`.
    fn bonded_soil_pair(s_n: f64, dt: f64) -> crate::dem::world::World {
        use crate::dem::bonds::BondParams;
        use crate::dem::contact::Composed;
        use crate::dem::material::{Interaction, Material, MaterialTable, PairElastic};
        use crate::dem::{particles::Particles, world::*, Vec3};
        let mut table = MaterialTable::new();
        let soil = table
            .add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42))
            .unwrap();
        let pe = PairElastic::of(table.material(soil), table.material(soil));
        table.set_interaction(
            soil,
            soil,
            Interaction {
                contact: std::sync::Arc::new(Composed::hertz_mindlin(
                    pe.effective_youngs,
                    pe.effective_shear,
                    0.5,
                    0.4,
                )),
                rolling: None,
            },
        );
        let mut p = Particles::new();
        p.push(Vec3::ZERO, 0.003, soil, 1452.0);
        p.push(Vec3::new(0.006, 0.0, 0.0), 0.003, soil, 1452.0);
        let config = WorldConfig {
            dt,
            ..WorldConfig::default()
        };
        let mut world = World::new(p, table, vec![], config).unwrap();
        let params = BondParams::new(s_n, 0.7 * s_n, 2.35e5, 1.86e5, 0.0035);
        assert_eq!(world.form_bonds(|_, _| Some(params), 1.01), 1);
        world
    }

    #[test]
    fn bonds_too_stiff_for_the_step_are_refused_naming_the_bond_and_its_key() {
        // The study's soil bonds (Table 1) at the transplant's step: 73 steps a period.
        let world = bonded_soil_pair(2.4e7, 1.634e-5);
        let steps = super::check_bond_springs(&world, 1.634e-5)
            .unwrap()
            .unwrap();
        assert!(steps > 40.0 && steps < 80.0, "{steps}");
        // Two hundred times stiffer: ω Δt above 1.
        let world = bonded_soil_pair(5e9, 1.634e-5);
        let e = super::check_bond_springs(&world, 1.634e-5).unwrap_err();
        for needed in [
            "[[bond]] of materials [\"soil\", \"soil\"]",
            "shear spring oscillates",
            "lower shear_stiffness",
            "expected at least 6.3",
            "time.rayleigh_fraction",
        ] {
            assert!(e.contains(needed), "{needed:?} missing from: {e}");
        }
        // Stepped slow at three times the step, the bed's bonds are refused at the slow step.
        let mut world = bonded_soil_pair(1e9, 1.634e-5);
        assert!(super::check_bond_springs(&world, 1.634e-5).is_ok());
        world.config.slow_forces = crate::dem::slow::SlowForces::new(&[0], 3).ok();
        let e = super::check_bond_springs(&world, 1.634e-5).unwrap_err();
        assert!(
            e.contains("the slow step") && e.contains("time.max_slow_ratio"),
            "{e}"
        );
    }

    #[test]
    fn a_drop_not_built_yet_is_sized_from_its_volumes() {
        // The shipped drop's bed and pot, never built (an empty cache): the built ones hold
        // 19,373 spheres; the estimate from the volumes comes within a fifth of that.
        let empty = std::env::temp_dir().join(format!("dibble-no-cache-{}", std::process::id()));
        let text = DEFAULT_SCENARIO.replacen(
            "[drop]\n",
            &format!("[drop]\ncache_dir = {:?}\n", empty.display().to_string()),
            1,
        );
        let scenario = Scenario::from_str(
            &text,
            "fresh drop",
            Path::new("scenarios"),
            Some(DEFAULT_MODEL),
        )
        .unwrap();
        let spec = &scenario
            .settings
            .as_any()
            .downcast_ref::<crate::experiments::drop::DropSettings>()
            .unwrap()
            .drop
            .assembly;
        let (particles, dt) = super::estimated_size(&scenario, spec).unwrap();
        assert!(
            (15_500..=23_300).contains(&particles),
            "{particles} particles estimated"
        );
        // The step is the run's: 0.2 of the pot's Rayleigh time, a few microseconds.
        assert!(dt > 1e-6 && dt < 2e-5, "dt {dt}");
        assert!(!empty.exists(), "sizing built nothing");
    }

    #[test]
    fn air_drag_speed_is_the_integrated_fall() {
        // m dv/dt = m g − k v², integrated in small midpoint steps, against the closed form.
        let drag = super::AirDrag {
            coefficient: 1.0,
            air_density: 1.2,
            frontal_area: 0.0016,
        };
        let (m, g, h) = (0.015, 9.81, 0.35);
        let k = 0.5 * 1.2 * 1.0 * 0.0016;
        let (mut z, mut v, dt) = (0.0, 0.0f64, 1e-6);
        while z < h {
            let v_mid = v + 0.5 * dt * (g - k * v * v / m);
            let step = dt.min((h - z) / v_mid.max(1e-12));
            z += step * v_mid;
            v += step * (g - k * v_mid * v_mid / m);
        }
        let exact = drag.speed_after_fall(m, g, h);
        assert!((v - exact).abs() < 1e-6 * exact, "{v} vs {exact}");
        let free = (2.0 * g * h).sqrt();
        assert!(
            exact < 0.995 * free && exact > 0.98 * free,
            "{exact} vs {free}"
        );
        let none = super::AirDrag {
            coefficient: 0.0,
            ..drag
        };
        assert_eq!(none.speed_after_fall(m, g, h), free);
    }
}
