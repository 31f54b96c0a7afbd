//! The `[guards]` table of a scenario: how often the solver checks itself and the limits of
//! its guards (see [`crate::dem::world::guards`]). Every key is optional:
//!
//! ```toml
//! [guards]
//! every = 50                  # steps between checks (0: never)
//! max_overlap_ratio = 0.5     # largest overlap / smaller radius (0: no overlap check)
//! domain = true               # particles must stay inside the domain box
//! domain_min = [-0.1, -0.1, -0.1]   # the box; by default the particles' and walls' extent
//! domain_max = [0.2, 0.2, 0.4]      # ... widened on each side by domain_margin
//! domain_margin = 0.5         # × the largest side of the default box
//! energy = true               # kinetic + gravitational energy must not rise without work
//! energy_tolerance = 0.5      # × the energy throughput
//! energy_allowance_j = 0.0    # energy stored at the start (a pre-stressed packing), J
//! ```

use crate::dem::material::MaterialTable;
use crate::dem::neighbours::bounding_box;
use crate::dem::particles::Particles;
use crate::dem::walls::{Wall, WallGeometry};
use crate::dem::world::guards::{DomainBox, EnergyGuard, GuardConfig};
use crate::dem::world::WorldConfig;
use crate::dem::{vec3, Vec3};
use serde::{Deserialize, Serialize};

/// Contacts per particle the adhesion allowance counts (a dense packing has about six pairs
/// per particle, plus a wall).
const CONTACTS_PER_PARTICLE: f64 = 7.0;

/// The `[guards]` table.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GuardSpec {
    /// Steps between checks (0: never).
    #[serde(default = "default_every")]
    pub every: u64,
    /// Largest overlap allowed as a fraction of the smaller radius (0: not checked).
    #[serde(default = "default_overlap")]
    pub max_overlap_ratio: f64,
    /// Whether particles must stay inside the domain.
    #[serde(default = "yes")]
    pub domain: bool,
    /// Lower corner of the domain, m (with `domain_max`).
    pub domain_min: Option<[f64; 3]>,
    /// Upper corner of the domain, m.
    pub domain_max: Option<[f64; 3]>,
    /// Margin added on every side of the default domain, as a fraction of its largest side.
    #[serde(default = "default_margin")]
    pub domain_margin: f64,
    /// Whether the energy balance is checked.
    #[serde(default = "yes")]
    pub energy: bool,
    /// Excess energy tolerated, as a fraction of the energy throughput.
    #[serde(default = "default_tolerance")]
    pub energy_tolerance: f64,
    /// Extra energy tolerated, J.
    #[serde(default)]
    pub energy_allowance_j: f64,
}

fn default_every() -> u64 {
    50
}
fn default_overlap() -> f64 {
    0.5
}
fn yes() -> bool {
    true
}
fn default_margin() -> f64 {
    0.5
}
fn default_tolerance() -> f64 {
    0.5
}

impl Default for GuardSpec {
    fn default() -> Self {
        Self {
            every: default_every(),
            max_overlap_ratio: default_overlap(),
            domain: true,
            domain_min: None,
            domain_max: None,
            domain_margin: default_margin(),
            energy: true,
            energy_tolerance: default_tolerance(),
            energy_allowance_j: 0.0,
        }
    }
}

impl GuardSpec {
    /// Checks the values; `at` names the scenario file.
    pub fn validate(&self, at: &str) -> Result<(), String> {
        let bad = |key: &str, found: String, expected: &str| {
            Err(format!(
                "{at}: key 'guards.{key}': found {found}, expected {expected}"
            ))
        };
        let non_negative = |v: f64| v >= 0.0 && v.is_finite();
        if !non_negative(self.max_overlap_ratio) {
            return bad(
                "max_overlap_ratio",
                self.max_overlap_ratio.to_string(),
                "a fraction ≥ 0 (0: no overlap check)",
            );
        }
        if !non_negative(self.domain_margin) {
            return bad(
                "domain_margin",
                self.domain_margin.to_string(),
                "a fraction ≥ 0",
            );
        }
        if !(self.energy_tolerance > 0.0 && self.energy_tolerance.is_finite()) {
            return bad(
                "energy_tolerance",
                self.energy_tolerance.to_string(),
                "a fraction > 0 (energy = false disables the check)",
            );
        }
        if !non_negative(self.energy_allowance_j) {
            return bad(
                "energy_allowance_j",
                self.energy_allowance_j.to_string(),
                "an energy ≥ 0 (J)",
            );
        }
        match (self.domain_min, self.domain_max) {
            (Some(lo), Some(hi)) => {
                if !(0..3).all(|a| lo[a].is_finite() && hi[a].is_finite() && hi[a] > lo[a]) {
                    return bad(
                        "domain_max",
                        format!("{hi:?}"),
                        &format!("finite coordinates, each > domain_min {lo:?}"),
                    );
                }
            }
            (None, None) => {}
            (Some(_), None) => return bad("domain_max", "nothing".into(), "it with domain_min"),
            (None, Some(_)) => return bad("domain_min", "nothing".into(), "it with domain_max"),
        }
        Ok(())
    }

    /// `config` with these guards for a world of `particles` and `walls` built from `table`.
    pub fn apply(
        &self,
        mut config: WorldConfig,
        table: &MaterialTable,
        particles: &Particles,
        walls: &[Wall],
    ) -> WorldConfig {
        config.guard_every = self.every;
        config.max_overlap_ratio = self.max_overlap_ratio;
        config.guards = GuardConfig {
            domain: self.domain.then(|| self.domain_box(particles, walls)),
            energy: self.energy.then(|| EnergyGuard {
                tolerance: self.energy_tolerance,
                allowance_j: self.energy_allowance_j + adhesion_allowance(table, particles),
            }),
        };
        config
    }

    /// The explicit domain, or the box around the particles, the shaped walls and the planes
    /// facing along an axis (box containers, bins), widened by the margin.
    fn domain_box(&self, particles: &Particles, walls: &[Wall]) -> DomainBox {
        if let (Some(lo), Some(hi)) = (self.domain_min, self.domain_max) {
            return DomainBox {
                min: vec3(lo),
                max: vec3(hi),
            };
        }
        let (mut lo, mut hi) = bounding_box(&particles.position);
        for w in walls {
            match &w.geometry {
                WallGeometry::Shape { shape, .. } => {
                    let aabb = shape.compute_aabb(&w.pose);
                    lo = lo.min(aabb.mins);
                    hi = hi.max(aabb.maxs);
                }
                WallGeometry::Plane { normal } => {
                    // A plane facing along an axis bounds the particles on that side: a floor
                    // at z₀ facing +z extends the box down to z₀, a lid facing −z up to it.
                    let n = w.pose.rotation * *normal;
                    let o = w.pose.translation;
                    for axis in 0..3 {
                        if (n[axis].abs() - 1.0).abs() < 1e-9 {
                            lo[axis] = lo[axis].min(o[axis]);
                            hi[axis] = hi[axis].max(o[axis]);
                        }
                    }
                }
            }
        }
        let side = (hi - lo).max_element().max(20.0 * particles.max_radius());
        let margin = Vec3::splat(self.domain_margin * side);
        DomainBox {
            min: lo - margin,
            max: hi + margin,
        }
    }
}

/// The most kinetic energy adhesion can release in this world, J: for each cohesive pair of
/// materials, its per-contact bound times the contacts the fewer of its particles can hold.
fn adhesion_allowance(table: &MaterialTable, particles: &Particles) -> f64 {
    let n = table.materials().len();
    let mut count = vec![0usize; n];
    for &m in &particles.material {
        count[m as usize] += 1;
    }
    let r = particles.max_radius();
    let mut total = 0.0;
    for a in 0..n {
        for b in a..n {
            if let Some(ix) = table.interaction(a as u16, b as u16) {
                let bound = ix.contact.adhesion_energy_bound(r);
                total += bound * CONTACTS_PER_PARTICLE * count[a].min(count[b]) as f64;
            }
        }
    }
    total
}
