//! The soil bed builder: a jittered lattice of spheres poured into a bin, left to settle under
//! gravity until it rests, then trimmed flat at the bed depth. The count is whatever fills the
//! bin at the packing the pour reaches (about 0.53 for the study's bin, R = 3 mm, friction
//! 0.4 and rolling resistance): the study's 31 239 particles of R = 3 mm would need a solid
//! fraction of 0.97 in its 245.9 × 245.9 × 60 mm bin, which equal spheres cannot reach, so
//! the report says how the count came about.
//!
//! # Compaction to a target bulk density
//! Optionally ([`SoilBedSpec::compaction`]) the settled pour is compacted before the trim
//! until its solid fraction below the bed depth, φ = (volume of the spheres lying wholly
//! below it) / (bin area × depth), the same measure the report gives, reaches the target
//! bulk density over the particle density. Frictional spheres pressed as they are barely
//! rearrange: a pressed bed densifies mostly by overlapping, and springs back when let go.
//! The packing a frictional assembly jams at falls with the friction it had while it was
//! assembled (from random close packing, ≈ 0.64, without friction to ≈ 0.55 for large
//! friction), so DEM practice prepares a dense packing with the friction reduced and then
//! restores it. Here:
//! 1. A lid (the bin's top plane) comes down onto the bed and is held at
//!    [`CompactionSpec::lid_pressure`] by a servo: its speed is proportional to the shortfall
//!    or excess of the pressure the bed pushes back with, at most 0.05 m/s.
//! 2. Meanwhile the soil's tangential contact forces and rolling torques are scaled down
//!    linearly over [`CompactionSpec::ramp_time`] from the model's to
//!    [`CompactionSpec::friction_floor`] of them (sliding and rolling friction and the
//!    tangential stiffness alike; the normal law is untouched, and the scaled history keeps
//!    the force continuous). Contacts slide, the bed rearranges and densifies, and φ is
//!    watched every 100 steps.
//! 3. Once φ reaches the aim, the model's contact laws come back, the lid is lifted away and
//!    the bed settles under gravity to the pour's rest. The lift lets the bed spring back a
//!    little (0.002 in φ for the study's bin at 1 kPa); if φ then lies short of the target
//!    by more than half the tolerance, another round presses to the target plus the
//!    spring-back just seen, the easing going on where it stopped.
//!
//! The bed that is trimmed is thus a packing at rest under gravity with the model's full
//! friction, densified by rearrangement, not held dense by overlaps. The trim and the last
//! settling follow as without compaction; the trim keeps the spheres φ counted, and the
//! built bed's φ must lie within [`CompactionSpec::tolerance`] of the target, or the build
//! fails naming what it reached. For the study's bin, a target of 0.60 (871.2 kg/m³) takes
//! one round: 0.529 → 0.596 with the friction eased to 0.08 of the model's over 0.46 s
//! under the lid, 19 112 spheres instead of 16 997 (`scenarios/drop-350mm-compacted.toml`).
//! A target looser than the pour, at or past random close packing, or that the bin cannot
//! pack to (φ stops growing with the friction at its floor, or the time runs out) is an
//! error naming `compaction.target_bulk_density` and the fraction reached; nothing is cached.
//! Walls and the floor loosen the layers next to them, so a small bin packs looser than the
//! study's, with or without compaction.
//!
//! # Compaction to refusal
//! Without a target ([`CompactionSpec::target_bulk_density`] left out) the bed is pressed
//! the same way, in one round, until it stops densifying with the friction at its floor (0.1 s
//! more under the lid gains less than 0.001 in φ): a preparation rather than a density, so a
//! bin of any size gets the same treatment and packs as dense as its walls let it, as a hand
//! compaction by a fixed routine would. The floor sets how far it goes: in the study's bin
//! eased to nothing the bed refuses at φ ≈ 0.613.
//!
//! # Formed elastic
//! A bed is formed with the soil's contact with itself elastic (Hertz, [`forming_model`])
//! whatever normal law the model gives it: pouring, settling and pressing are the way to a
//! packing at the asked density, not a test of the soil, and under a yielding law (hysteretic,
//! plastic) every collision of the pour keeps a permanent overlap, so the spheres sink into
//! each other and the bed packs denser than equal spheres can (a solid fraction of 0.615 in
//! the transplant bin, where Hertz pours 0.537). The model's own law acts from the run on,
//! each contact of the formed bed starting to yield from the overlap it has.

use crate::dem::contact::{
    ContactForce, ContactGeometry, ContactHistory, ContactLaw, RollingLaw, RollingTorques,
};
use crate::dem::material::{Interaction, MaterialTable};
use crate::dem::particles::Particles;
use crate::dem::timestep::rayleigh_time;
use crate::dem::walls::Wall;
use crate::dem::world::{World, WorldConfig};
use crate::dem::Vec3;
use crate::model::ModelSpec;
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The model a bed of `soil` is formed with (see "Formed elastic" above): `model` with the
/// soil's contact with itself made elastic where it yields (its normal law Hertz, the keys only
/// a yielding law reads left out, a preset `law` written out as its roles). The same model
/// where the contact is elastic already, so such beds keep their cached snapshots.
pub fn forming_model(model: &ModelSpec, soil: &str) -> ModelSpec {
    let mut formed = model.clone();
    let own = formed.interaction.iter_mut().find(|t| {
        t.get("materials")
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.len() == 2 && a.iter().all(|s| s.as_str() == Some(soil)))
    });
    let Some(entry) = own else {
        return formed;
    };
    let preset = entry
        .get("law")
        .and_then(|v| v.as_str())
        .and_then(crate::dem::contact::registry::preset);
    let normal = match entry.get("normal").and_then(|v| v.as_str()) {
        Some(n) => n,
        None => preset.map_or("hertz", |p| p.normal),
    };
    if normal == "hertz" {
        return formed;
    }
    for key in YIELDING_NORMAL_KEYS {
        entry.remove(key);
    }
    // Hertz is the default normal law: without a preset the key goes; a preset becomes its
    // Hertz twin (hertz_mindlin_hysteretic → hertz_mindlin), or its roles written out.
    entry.remove("normal");
    if let Some(p) = preset {
        let role = |name: &str, of_preset: &'static str| -> String {
            entry
                .get(name)
                .and_then(|v| v.as_str())
                .unwrap_or(of_preset)
                .to_string()
        };
        let (adhesion, damping, tangential) = (
            role("adhesion", p.adhesion),
            role("damping", p.damping),
            role("tangential", p.tangential),
        );
        let default = crate::dem::contact::registry::RoleChoice::default();
        let twin =
            crate::dem::contact::registry::preset_of("hertz", &adhesion, &damping, &tangential);
        match twin {
            // The default preset is what an entry without `law` has.
            Some(_)
                if adhesion == default.adhesion
                    && damping == default.damping
                    && tangential == default.tangential =>
            {
                entry.remove("law");
            }
            Some(twin) => {
                entry.insert("law".into(), toml::Value::String(twin.into()));
            }
            None => {
                entry.remove("law");
                for (name, choice) in [
                    ("normal", "hertz".to_string()),
                    ("adhesion", adhesion),
                    ("damping", damping),
                    ("tangential", tangential),
                ] {
                    entry.insert(name.into(), toml::Value::String(choice));
                }
            }
        }
    }
    formed
}

/// The keys of a contact's entry that only a yielding normal law reads.
const YIELDING_NORMAL_KEYS: [&str; 2] = ["plastic_restitution", "yield_pressure"];

/// What to build.
#[derive(Clone, Serialize, Deserialize, PartialEq)]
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
    /// Compact the settled pour to a target bulk density before the trim (none: as poured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compaction: Option<CompactionSpec>,
}

// Written out rather than derived: a bed's cache recipe holds this text, and a bed built
// without compaction must keep the text (and so the cached snapshot) it had before the
// `compaction` field existed.
impl std::fmt::Debug for SoilBedSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("SoilBedSpec");
        d.field("length", &self.length)
            .field("width", &self.width)
            .field("depth", &self.depth)
            .field("radius", &self.radius)
            .field("radius_spread", &self.radius_spread)
            .field("material", &self.material)
            .field("seed", &self.seed)
            .field("max_settle_time", &self.max_settle_time)
            .field("rest_ratio", &self.rest_ratio);
        if let Some(c) = &self.compaction {
            d.field("compaction", c);
        }
        d.finish()
    }
}

/// Compaction of the settled pour, to a target bulk density or to refusal (see the module
/// notes).
#[derive(Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CompactionSpec {
    /// Bulk density to reach, kg/m³: the bed's solid fraction times the particle density.
    /// Without it the bed is pressed to refusal: with the friction at `friction_floor` until
    /// it stops densifying, whatever density that is in its bin.
    #[serde(default)]
    pub target_bulk_density: Option<f64>,
    /// How far the built bed's solid fraction may end from the target's.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Pressure the lid holds on the bed while the friction is eased, Pa.
    #[serde(default = "default_lid_pressure")]
    pub lid_pressure: f64,
    /// Time over which the soil's friction and rolling resistance are eased from the
    /// model's down to `friction_floor` of it, s.
    #[serde(default = "default_ramp_time")]
    pub ramp_time: f64,
    /// The lowest fraction of the model's friction the easing goes down to, in [0, 1).
    #[serde(default)]
    pub friction_floor: f64,
    /// Longest time under the lid, all rounds together, s.
    #[serde(default = "default_compaction_time")]
    pub max_time: f64,
}

// Written out: a bed's cache recipe holds this text, and a bed compacted to a target must
// keep the text (and so the cached snapshot) it had before a target became optional.
impl std::fmt::Debug for CompactionSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("CompactionSpec");
        match self.target_bulk_density {
            Some(target) => d.field("target_bulk_density", &target),
            None => d.field("to_refusal", &true),
        };
        d.field("tolerance", &self.tolerance)
            .field("lid_pressure", &self.lid_pressure)
            .field("ramp_time", &self.ramp_time)
            .field("friction_floor", &self.friction_floor)
            .field("max_time", &self.max_time)
            .finish()
    }
}

fn default_tolerance() -> f64 {
    0.01
}
fn default_lid_pressure() -> f64 {
    1000.0
}
fn default_ramp_time() -> f64 {
    0.5
}
fn default_compaction_time() -> f64 {
    2.0
}

impl CompactionSpec {
    /// A compaction to `target_bulk_density` (kg/m³) with the default settings.
    pub fn to(target_bulk_density: f64) -> Self {
        Self {
            target_bulk_density: Some(target_bulk_density),
            tolerance: default_tolerance(),
            lid_pressure: default_lid_pressure(),
            ramp_time: default_ramp_time(),
            friction_floor: 0.0,
            max_time: default_compaction_time(),
        }
    }
}

/// Random close packing of equal spheres: no compaction of a disordered bed gets past it.
pub const RANDOM_CLOSE_PACKING: f64 = 0.64;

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
            compaction: None,
        }
    }
}

impl SoilBedSpec {
    /// Checks the ranges that need no model; `prefix` is prepended to the key names in the
    /// errors (`"drop.soil."` in a scenario).
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let bad = |key: &str, found: f64, expected: &str| {
            Err(format!(
                "key '{prefix}{key}': found {found}, expected {expected}"
            ))
        };
        let Some(c) = &self.compaction else {
            return Ok(());
        };
        if let Some(target) = c.target_bulk_density {
            if !(target > 0.0 && target.is_finite()) {
                return bad(
                    "compaction.target_bulk_density",
                    target,
                    "a bulk density > 0 (kg/m³): solid fraction × particle density",
                );
            }
        }
        if !(c.tolerance > 0.0 && c.tolerance <= 0.05) {
            return bad(
                "compaction.tolerance",
                c.tolerance,
                "a solid fraction in (0, 0.05]",
            );
        }
        if !(c.lid_pressure > 0.0 && c.lid_pressure <= 1e5) {
            return bad(
                "compaction.lid_pressure",
                c.lid_pressure,
                "a pressure in (0, 1e5] (Pa)",
            );
        }
        if !(c.ramp_time > 0.0 && c.ramp_time.is_finite()) {
            return bad("compaction.ramp_time", c.ramp_time, "a time > 0 (s)");
        }
        if !(0.0..1.0).contains(&c.friction_floor) {
            return bad(
                "compaction.friction_floor",
                c.friction_floor,
                "a fraction of the model's friction in [0, 1)",
            );
        }
        if !(c.max_time > 0.0 && c.max_time.is_finite()) {
            return bad("compaction.max_time", c.max_time, "a time > 0 (s)");
        }
        Ok(())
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
    /// How the compaction went, when one was asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compaction: Option<CompactionReport>,
}

/// What a compaction reached.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CompactionReport {
    /// The target, kg/m³ (none: pressed to refusal).
    #[serde(default)]
    pub target_bulk_density: Option<f64>,
    /// The target as a solid fraction.
    #[serde(default)]
    pub target_fraction: Option<f64>,
    /// Solid fraction below the bed depth as poured and settled, before compaction.
    pub poured_fraction: f64,
    /// Solid fraction below the bed depth after the lid was lifted and the bed settled.
    pub compacted_fraction: f64,
    /// Solid fraction of the built bed (after the trim and the last settling).
    pub fraction: f64,
    /// Bulk density of the built bed, kg/m³.
    pub bulk_density: f64,
    /// Simulated time under the lid, all rounds, s.
    pub lid_time_s: f64,
    /// Simulated settling time after the lid was lifted, all rounds, s.
    pub release_time_s: f64,
    /// Rounds of pressing and lifting.
    pub rounds: usize,
    /// Pressure the lid held, Pa.
    pub lid_pressure_pa: f64,
    /// Lowest fraction of the model's friction the contacts had while pressed.
    pub friction_scale: f64,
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
    spec.validate("").map_err(|e| format!("soil bed: {e}"))?;
    // The compaction and its target as a solid fraction (none: to refusal).
    let target = match &spec.compaction {
        Some(c) => {
            let fraction = c.target_bulk_density.map(|t| t / mat.density);
            if let (Some(t), Some(fraction)) = (c.target_bulk_density, fraction) {
                if fraction >= RANDOM_CLOSE_PACKING {
                    return Err(format!(
                        "soil bed: key 'compaction.target_bulk_density': found {t} kg/m³ (solid fraction {fraction:.3} of the {} kg/m³ spheres), expected less than {:.0} kg/m³ (random close packing, {RANDOM_CLOSE_PACKING})",
                        mat.density,
                        RANDOM_CLOSE_PACKING * mat.density
                    ));
                }
            }
            Some((c, fraction))
        }
        None => None,
    };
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
    // The pour's rest: the kinetic energy the later settlings come down to.
    let rest_energy = world.particles.kinetic_energy();
    let rest_energy = (rest_energy.0 + rest_energy.1).max(1e-300);
    let compacted = match target {
        Some((c, fraction)) => Some(compact(
            &mut world,
            spec,
            c,
            fraction,
            m,
            rest_energy,
            stop,
        )?),
        None => None,
    };
    // Trim flat: keep particles lying wholly below the bed depth.
    let trimmed = lying_below(&world, spec.depth);
    if trimmed.is_empty() {
        return Err("soil bed: nothing settled below the bed depth".into());
    }
    // Taking the top off unloads the bed, which springs back: let it come to rest again, so
    // that a bed loaded from the snapshot starts still (down to the same kinetic energy as
    // the pour's rest).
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
    let mut settle_time_s = poured_time + resettle_time;
    let mut came_to_rest = poured_rest && resettled;
    let volume = solid_volume(&kept);
    let packing_fraction = volume / (spec.length * spec.width * spec.depth);
    let rest_note = |rested: bool| {
        if rested {
            " to rest"
        } else {
            " (time limit reached before rest)"
        }
    };
    let compaction = match (&target, &compacted) {
        (Some((c, fraction)), Some(k)) => {
            settle_time_s += k.release_time;
            came_to_rest &= k.rested;
            if let (Some(t), Some(fraction)) = (c.target_bulk_density, fraction) {
                if (packing_fraction - fraction).abs() > c.tolerance {
                    return Err(format!(
                        "soil bed: key 'compaction.target_bulk_density': {t:.1} kg/m³ (solid fraction {fraction:.3} ± {}) not reached: the bed compacted to {:.3} below {:.1} mm, and after the trim and the last settling it is at {packing_fraction:.3} ({:.0} kg/m³); a longer compaction.ramp_time presses more gently",
                        c.tolerance,
                        k.compacted,
                        spec.depth * 1e3,
                        packing_fraction * mat.density
                    ));
                }
            }
            Some(CompactionReport {
                target_bulk_density: c.target_bulk_density,
                target_fraction: *fraction,
                poured_fraction: k.poured,
                compacted_fraction: k.compacted,
                fraction: packing_fraction,
                bulk_density: packing_fraction * mat.density,
                lid_time_s: k.lid_time,
                release_time_s: k.release_time,
                rounds: k.rounds,
                lid_pressure_pa: c.lid_pressure,
                friction_scale: k.scale,
            })
        }
        _ => None,
    };
    let pressed = match &compaction {
        None => String::new(),
        Some(k) if k.rounds == 0 => format!(
            ", found it at solid fraction {:.3} below {:.1} mm, already within {} of the target {:.3} ({:.1} kg/m³), and pressed nothing",
            k.poured_fraction,
            spec.depth * 1e3,
            target.map_or(0.0, |(c, _)| c.tolerance),
            k.target_fraction.unwrap_or(f64::NAN),
            k.target_bulk_density.unwrap_or(f64::NAN)
        ),
        Some(k) => format!(
            ", compacted it {} under a lid held at {:.0} Pa while the soil's friction and rolling resistance were eased to {:.2} of the model's ({} round{} of pressing, then lifting the lid and settling: {:.2} s under the lid, {:.2} s settling{}): solid fraction below {:.1} mm {:.3} → {:.3}",
            match (k.target_bulk_density, k.target_fraction) {
                (Some(t), Some(f)) => format!("towards {t:.1} kg/m³ (solid fraction {f:.3})"),
                _ => "to refusal (until it stopped densifying)".into(),
            },
            k.lid_pressure_pa,
            k.friction_scale,
            k.rounds,
            if k.rounds == 1 { "" } else { "s" },
            k.lid_time_s,
            k.release_time_s,
            rest_note(compacted.as_ref().is_some_and(|c| c.rested)),
            spec.depth * 1e3,
            k.poured_fraction,
            k.compacted_fraction
        ),
    };
    let how = format!(
        "poured {poured} spheres (a {nx} × {ny} × {nz} lattice), settled {poured_time:.2} s{}{pressed}, kept the {} lying below {:.1} mm and let them settle again for {resettle_time:.2} s{}: solid fraction {packing_fraction:.3}{}",
        rest_note(poured_rest),
        kept.len(),
        spec.depth * 1e3,
        rest_note(resettled),
        match &compaction {
            Some(k) => format!(", bulk density {:.0} kg/m³", k.bulk_density),
            None => String::new(),
        }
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
            compaction,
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

/// Fastest the lid moves, m/s: slow enough to press the study's bin quasi-statically
/// (inertial number about 1e-3), fast enough to follow the bed's settlement over the ramp.
const LID_SPEED: f64 = 0.05;

/// Most rounds of pressing and lifting a compaction takes.
const MAX_ROUNDS: usize = 6;

/// What [`compact`] did.
struct Compacted {
    poured: f64,
    compacted: f64,
    lid_time: f64,
    release_time: f64,
    rounds: usize,
    scale: f64,
    rested: bool,
}

/// Presses the settled pour in `world` under a servo-held lid while easing the soil's
/// friction, until its solid fraction below the bed depth reaches `target`, or, without one,
/// until it stops densifying with the friction at its floor (see the module notes); returns
/// with the model's friction back, the lid parked and the bed at rest.
fn compact(
    world: &mut World,
    spec: &SoilBedSpec,
    c: &CompactionSpec,
    target: Option<f64>,
    m: u16,
    rest_energy: f64,
    stop: &dyn Fn() -> bool,
) -> Result<Compacted, String> {
    let density = world.materials.material(m).density;
    let fraction = |w: &World| {
        solid_volume(&lying_below(w, spec.depth)) / (spec.length * spec.width * spec.depth)
    };
    let poured = fraction(world);
    let mut done = Compacted {
        poured,
        compacted: poured,
        lid_time: 0.0,
        release_time: 0.0,
        rounds: 0,
        scale: 1.0,
        rested: true,
    };
    // To refusal: one round, pressed until the plateau check below ends it.
    let refusal = target.is_none();
    let target = target.unwrap_or(1.0);
    let (low, high) = (target - c.tolerance, target + c.tolerance);
    if poured > high {
        return Err(format!(
            "soil bed: key 'compaction.target_bulk_density': found {:.1} kg/m³ (solid fraction {target:.3}), but the poured bed is denser already: solid fraction {poured:.3} ({:.0} kg/m³) below {:.1} mm; compaction only densifies, so ask for at least {:.0} kg/m³ or leave compaction out",
            target * density,
            poured * density,
            spec.depth * 1e3,
            (poured - c.tolerance) * density
        ));
    }
    if poured >= low {
        return Ok(done);
    }
    let original = world
        .materials
        .interaction(m, m)
        .cloned()
        .ok_or("soil bed: the soil has no interaction with itself")?;
    let lid = world
        .walls
        .iter()
        .position(|w| w.name == "bin.lid")
        .ok_or("soil bed: the bin has no lid")?;
    let parked = world.walls[lid].pose;
    let area = spec.length * spec.width;
    let dt = world.dt();
    // Time spent eased, carried over rounds so that the ramp goes on where it stopped.
    let mut eased_time = 0.0;
    // The fraction pressed to; raised after each round by the spring-back the lift showed.
    let mut aim = target;
    let mut plateaued = false;
    while done.rounds < MAX_ROUNDS && !plateaued && done.lid_time < c.max_time {
        done.rounds += 1;
        let top = {
            let p = &world.particles;
            (0..p.len())
                .map(|k| p.position[k].z + p.radius[k])
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let mut pose = parked;
        pose.translation.z = top + 0.1 * spec.radius;
        world.walls[lid].set_motion(pose, Vec3::ZERO, Vec3::ZERO);
        let mut pressed = fraction(world);
        // (time, fraction) at the start of the current window of the plateau check.
        let mut window = (done.lid_time, pressed);
        let mut step: u64 = 0;
        loop {
            if step.is_multiple_of(50) {
                done.scale = (1.0 - eased_time / c.ramp_time).max(c.friction_floor);
                world
                    .materials
                    .set_interaction(m, m, eased(&original, done.scale));
            }
            // Servo: the lid closes in while the bed pushes back less than the pressure asked
            // for and backs off when it pushes more, at a speed proportional to the mismatch.
            // The lid is driven from outside: its pose after the step is prescribed, and its
            // load is read back after the step.
            let pressure = world.walls[lid].force.z / area;
            let closing = LID_SPEED * (1.0 - pressure / c.lid_pressure).clamp(-1.0, 1.0);
            let velocity = Vec3::new(0.0, 0.0, -closing);
            let mut next = world.walls[lid].pose;
            next.translation += velocity * dt;
            world.walls[lid].prescribe_next(next, velocity, Vec3::ZERO);
            world.step().map_err(|e| e.to_string())?;
            step += 1;
            done.lid_time += dt;
            eased_time += dt;
            if step.is_multiple_of(500) && stop() {
                return Err(STOPPED.into());
            }
            if step.is_multiple_of(100) {
                pressed = fraction(world);
                if pressed >= aim || done.lid_time >= c.max_time {
                    break;
                }
                // With the friction at its floor, the bed has packed all it will once 0.1 s
                // more gains less than 0.001.
                if done.scale > c.friction_floor {
                    window = (done.lid_time, pressed);
                } else if done.lid_time - window.0 >= 0.1 {
                    if pressed - window.1 < 1e-3 {
                        plateaued = true;
                        break;
                    }
                    window = (done.lid_time, pressed);
                }
            }
        }
        // The model's friction back, the lid away, and the bed left to come to rest.
        world.materials.set_interaction(m, m, original.clone());
        world.walls[lid].set_motion(parked, Vec3::ZERO, Vec3::ZERO);
        let (t, rested) = settle_below(world, spec.max_settle_time, rest_energy, stop)?;
        done.release_time += t;
        done.rested &= rested;
        done.compacted = fraction(world);
        if refusal {
            return Ok(done);
        }
        // The trim keeps just the spheres counted here, so this is the built bed's fraction:
        // within half the tolerance is done; otherwise another round gets nearer (and a bed
        // short by less than the tolerance is taken when no round is left).
        if done.compacted >= target - 0.5 * c.tolerance {
            return Ok(done);
        }
        aim = aim.max(target + (pressed - done.compacted));
    }
    if done.compacted >= low {
        return Ok(done);
    }
    Err(format!(
        "soil bed: key 'compaction.target_bulk_density': {:.1} kg/m³ (solid fraction {target:.3} ± {}) not reached: {} round{} of pressing at {:.0} Pa with the friction eased to {:.2} of the model's, {:.2} s under the lid, left the bed at solid fraction {:.3} ({:.0} kg/m³) below {:.1} mm{}",
        target * density,
        c.tolerance,
        done.rounds,
        if done.rounds == 1 { "" } else { "s" },
        c.lid_pressure,
        done.scale,
        done.lid_time,
        done.compacted,
        done.compacted * density,
        spec.depth * 1e3,
        if plateaued {
            "; it had stopped densifying, so this bin and sphere size pack no closer this way: ask for less"
        } else if done.lid_time >= c.max_time {
            "; compaction.max_time ran out: more time, or a lower target"
        } else {
            "; the rounds ran out: a longer compaction.ramp_time presses more gently"
        }
    ))
}

/// The soil's interaction with its tangential forces and rolling torques scaled by `scale`.
fn eased(original: &Interaction, scale: f64) -> Interaction {
    Interaction {
        contact: Arc::new(EasedContact {
            inner: original.contact.clone(),
            scale,
        }),
        rolling: original.rolling.as_ref().map(|r| {
            Arc::new(EasedRolling {
                inner: r.clone(),
                scale,
            }) as Arc<dyn RollingLaw>
        }),
    }
}

/// A stored spring of an eased law, as the unscaled law sees it (none at scale 0).
fn unscaled(spring: Vec3, scale: f64) -> Vec3 {
    if scale > 0.0 {
        spring / scale
    } else {
        Vec3::ZERO
    }
}

/// A contact law with its tangential force scaled: friction μ and tangential stiffness
/// both times `scale`, the normal law untouched. The history holds the scaled spring, so
/// the force is continuous when the scale changes or the model's law comes back.
struct EasedContact {
    inner: Arc<dyn ContactLaw>,
    scale: f64,
}

impl ContactLaw for EasedContact {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        let s = self.scale;
        history.tangential = unscaled(history.tangential, s);
        let mut f = self.inner.force(g, history);
        history.tangential *= s;
        let normal = g.normal * f.force.dot(g.normal);
        f.force = normal + (f.force - normal) * s;
        f
    }
    fn max_gap(&self, max_radius: f64) -> f64 {
        self.inner.max_gap(max_radius)
    }
    fn restitution(&self) -> Option<f64> {
        self.inner.restitution()
    }
    fn adhesion_energy_bound(&self, max_radius: f64) -> f64 {
        self.inner.adhesion_energy_bound(max_radius)
    }
    fn stiffening(&self) -> f64 {
        self.inner.stiffening()
    }
}

/// A rolling law with its torques (limit and stiffness) scaled, as [`EasedContact`].
struct EasedRolling {
    inner: Arc<dyn RollingLaw>,
    scale: f64,
}

impl RollingLaw for EasedRolling {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn torques(
        &self,
        g: &ContactGeometry,
        contact: &ContactForce,
        history: &mut ContactHistory,
    ) -> RollingTorques {
        let s = self.scale;
        history.rolling = unscaled(history.rolling, s);
        let t = self.inner.torques(g, contact, history);
        history.rolling *= s;
        RollingTorques {
            on_i: t.on_i * s,
            on_j: t.on_j * s,
            resisting_i: t.resisting_i * s,
            resisting_j: t.resisting_j * s,
        }
    }
}
