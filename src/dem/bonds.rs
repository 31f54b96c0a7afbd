//! Bonded particles: elastic beams of circular cross-section glued between pairs of spheres
//! (the parallel-bond model of Potyondy & Cundall), acting alongside the ordinary contact law
//! until they break.
//!
//! # The bond
//! A bond between particles i and j (stored by their stable ids, i the smaller) is a disk of
//! radius R_B at the bond point on the line of centres, the point where the contact law also
//! acts (at R_i − δ/2 from i's centre, δ = R_i + R_j − distance). With A = π R_B² and
//! J = π R_B⁴ / 2 it carries
//! - a normal force F_n (scalar along n),
//! - a shear force F_t (vector in the tangent plane),
//! - a twist moment M_n (vector along n),
//! - a bending moment M_t (vector in the tangent plane),
//!
//! all starting at zero when the bond forms and grown incrementally each step from the relative
//! motion of the two particles at the bond point:
//!
//! ```text
//! ΔF_n = −v_n S_n A Δt        ΔF_t = −v_t S_t A Δt
//! ΔM_n = −ω_n S_t J Δt        ΔM_t = −ω_t S_n (J/2) Δt
//! ```
//!
//! with S_n, S_t the normal and shear stiffness per unit area (N/m³).
//!
//! # Damping (optional, off unless asked)
//! By default the bond is purely elastic and energy leaves only through the contact laws. A
//! bond material with `damping_ratio` ζ > 0 adds a dashpot to each of the four springs, at the
//! fraction ζ of the critical damping of the pair acting on that spring alone:
//!
//! ```text
//! F_n^d = −2ζ √(S_n A m*) v_n         F_t^d = −2ζ √(S_t A m*) v_t
//! M_n^d = −2ζ √(S_t J I*) ω_n         M_t^d = −2ζ √(S_n J/2 I*) ω_t
//! ```
//!
//! with m* and I* the pair's reduced mass and moment of inertia. It stands for the viscous
//! and plastic losses inside a wet, fibrous matrix (a peat plug) that an elastic beam lacks.
//! The dashpot loads act on the particles but are not stored and do not count toward
//! breakage, which is tested on the elastic loads alone.
//!
//! # Hysteresis in compression (optional, off unless asked)
//! A dashpot loses energy in proportion to the rate of deformation: it damps a bond's own fast
//! vibration but hardly the slow bulk deformation of a bonded bed under an impact, which
//! therefore springs back. A bond material with `compression_restitution` e_b < 1 makes the
//! normal spring hysteretic in compression instead (Walton and Braun's bilinear spring, on
//! the bond's force): it loads at S_n A up to the largest compression it has carried,
//! F_max (kept with the bond), and unloads and reloads below F_max at S_n A / e_b². A cycle
//! returns e_b² of its work at any rate, and the bond keeps a permanent set of (1 − e_b²) of
//! its largest compression, as a soil that compacts does. Tension is elastic, and cycles below
//! F_max lose nothing. The stiffer branch shortens the bond's period by e_b.
//!
//! # Yield in tension and shear (optional, off unless asked)
//! With the strengths alone a bond is elastic up to the stress at which it breaks. A soft
//! bond that is strong (a soil's: S_n 2.4e7 N/m³, σ_c 235 kPa) then stretches by σ_c / S_n ≈
//! 10 mm, more than its spheres' diameter, before it gives: a bonded bed deformed by a tool
//! stores all of that and springs back when the tool leaves, closing the hole it made. A bond
//! material with a `tensile_yield` σ_y or a `shear_yield` τ_y below its strengths is elastic–
//! perfectly plastic instead: when a step's loads would raise the tensile stress above σ_y,
//! the loads that make it (the tension and the bending; the bending alone under compression)
//! are scaled back until it equals σ_y, and likewise the shear force and twist for τ_y. What
//! was scaled away is plastic flow: the spring's rest length moves with it, so the bond
//! unloads elastically and keeps the set. Its plastic displacement (the normal and shear
//! force taken away over their stiffnesses, the moments over theirs times R_B, summed over the
//! bond's life) is kept with the bond, and the bond tears when that passes its
//! `plastic_limit` (default R_B): a yielded bridge of soil does not hold two spheres together
//! whatever they have done. Compression is never capped (a compacting bond's hysteresis, above,
//! is the law there). A yield at or above a strength changes nothing: the bond breaks first.
//!
//! # Sign conventions
//! - n is the unit vector from i to j.
//! - The relative motion is that of j with respect to i: v = u_j − u_i at the bond point
//!   (u the surface velocity, translation plus spin), split into v_n = v·n (positive when the
//!   pair separates) and v_t = v − v_n n; ω = ω_j − ω_i, split into ω_n (along n, twist) and
//!   ω_t (tangent plane, bending).
//! - The stored loads are those the bond exerts on j: force F_n n + F_t and moment M_n + M_t.
//!   Particle i feels the opposite force and the moment −(M_n + M_t); the shear force also
//!   gives each particle a torque through its lever arm to the bond point, so that angular
//!   momentum is conserved.
//! - Hence **F_n > 0 is compression** (it pushes j away from i, like a contact's repulsive
//!   normal force) and F_n < 0 is tension.
//!
//! # The bond frame follows the particles
//! Each step the stored shear force and bending moment are rotated with the pair before the
//! increment is added: first by the smallest rotation that takes the previous normal onto the
//! current one, then about the normal by the pair's mean spin ½(ω_i + ω_j)·n Δt. The twist
//! moment stays along the current normal with its signed magnitude. A pair turning as a rigid
//! body therefore keeps its loads, seen from the particles.
//!
//! # Breakage
//! With the beam formulas σ = F/A + M R_B / I (I = J/2 for bending) the bond breaks when
//!
//! ```text
//! tensile stress  σ = −F_n / A + 2 |M_t| R_B / J  >  σ_c      (tension or bending)
//! shear stress    τ =  |F_t| / A +  |M_n| R_B / J  >  τ_c      (shear or twist)
//! ```
//!
//! The sign of F_n is kept: compression lowers σ, so a bond squeezed without bending never
//! breaks however hard it is pressed. Bending breaks it on the stretched side whatever the
//! normal force. A broken bond stays broken and exerts nothing from the step it broke on; the
//! pair then interacts through its contact law only. The breaking step, time, mode (the
//! criterion exceeded by the larger ratio to its strength) and both stresses are kept.
//!
//! # What it avoids
//! Bond state lives with the bond, keyed by stable ids, never with a thread's share of the
//! work; there is no hidden damping factor; breakage keeps the sign of the normal force; and
//! the moment terms of both criteria are stated above.
//!
//! # Determinism
//! Bond loads are computed per bond in parallel into a buffer, then added per particle in the
//! world's gather over a compressed incidence list in ascending bond order: the sums do not
//! depend on the thread count. Bonds are keyed by stable ids, so they survive neighbour-list
//! rebuilds and particle reordering; their array indices are looked up again after every list
//! build (the only place particles are reordered). When the particles are reordered the bonds
//! are sorted along them (by the smaller, then the larger array index of their ends), which
//! depends on the particle order alone.
//!
//! # Storage
//! Every step streams through every bond, so [`BondSet`] keeps only what a step reads and
//! writes together (normal, loads, largest compression, plastic displacement, an index to
//! its constants): 128 bytes a bond. The constants, with the spring stiffnesses and stress factors set up once, are
//! stored once per distinct [`BondProperties`]; ids and breakage records sit in arrays of
//! their own. [`BondSet::bond`] and [`BondSet::bonds`] hand out whole [`Bond`] values.
//! Sorting the bonds along the particles makes the update read the particle arrays nearly in
//! order; a bond between two sleepers is skipped without reading its state or writing its
//! load slot.
//!
//! ```
//! use dibble::dem::bonds::BondParams;
//! use dibble::dem::contact::Composed;
//! use dibble::dem::{material::*, particles::Particles, world::*, Vec3};
//! use std::sync::Arc;
//! let mut table = MaterialTable::new();
//! let m = table.add_material(Material::from_shear("m", 1000.0, 1e6, 0.3)).unwrap();
//! let pe = PairElastic::of(table.material(m), table.material(m));
//! table.set_interaction(m, m, Interaction {
//!     contact: Arc::new(Composed::hertz_mindlin(pe.effective_youngs, pe.effective_shear, 0.5, 0.4)),
//!     rolling: None,
//! });
//! let mut particles = Particles::new();
//! particles.push(Vec3::ZERO, 0.002, m, 1000.0);
//! particles.push(Vec3::new(0.0, 0.0, 0.004), 0.002, m, 1000.0);
//! let config = WorldConfig { dt: 1e-5, gravity: Vec3::ZERO, ..WorldConfig::default() };
//! let mut world = World::new(particles, table, vec![], config).unwrap();
//! let params = BondParams::new(1e9, 1e9, 1e6, 1e6, 0.001);
//! assert_eq!(world.form_bonds(|_, _| Some(params), 1.01), 1);
//! // Pull the pair apart at 2 mm/s for 100 steps: 2 µm of stretch.
//! for k in 0..2 {
//!     world.particles.fix(k);
//! }
//! world.particles.velocity[0] = Vec3::new(0.0, 0.0, -0.001);
//! world.particles.velocity[1] = Vec3::new(0.0, 0.0, 0.001);
//! for _ in 0..100 {
//!     world.step().unwrap();
//! }
//! let bond = world.bonds.bond(0);
//! let expected = -bond.properties.normal_stiffness * bond.properties.area() * 2e-6;
//! assert!((bond.normal_force / expected - 1.0).abs() < 1e-9);
//! assert_eq!(world.bonds.intact_count(), 1);
//! ```

use super::particles::Particles;
use super::slow::SlowPass;
use super::Vec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};
use std::f64::consts::PI;

/// How the radius of a bond's disk is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BondRadius {
    /// The same radius R_B (m) for every bond.
    Fixed(f64),
    /// R_B = ratio × min(R_i, R_j), for polydisperse packings.
    RatioOfSmaller(f64),
}

/// Parameters of the bonds between two materials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondParams {
    /// Normal stiffness per unit area S_n^b, N/m³.
    pub normal_stiffness: f64,
    /// Shear stiffness per unit area S_t^b, N/m³.
    pub shear_stiffness: f64,
    /// Tensile strength σ_c, Pa.
    pub tensile_strength: f64,
    /// Shear strength τ_c, Pa.
    pub shear_strength: f64,
    /// Radius of the bond disk.
    pub radius: BondRadius,
    /// Fraction ζ of critical damping of each bond spring (0: purely elastic).
    pub damping_ratio: f64,
    /// Restitution e_b of the normal spring in compression (1: elastic; below 1 the bond
    /// unloads 1/e_b² times stiffer than it loads and keeps a permanent set).
    pub compression_restitution: f64,
    /// Tensile yield stress σ_y, Pa (∞: elastic up to the strength).
    pub tensile_yield: f64,
    /// Shear yield stress τ_y, Pa (∞: elastic up to the strength).
    pub shear_yield: f64,
    /// Plastic displacement at which a yielded bond tears, m (`None`: the bond radius).
    pub plastic_limit: Option<f64>,
}

impl BondParams {
    /// Parameters with a fixed bond radius `radius` (m).
    pub fn new(
        normal_stiffness: f64,
        shear_stiffness: f64,
        tensile_strength: f64,
        shear_strength: f64,
        radius: f64,
    ) -> Self {
        Self {
            normal_stiffness,
            shear_stiffness,
            tensile_strength,
            shear_strength,
            radius: BondRadius::Fixed(radius),
            damping_ratio: 0.0,
            compression_restitution: 1.0,
            tensile_yield: f64::INFINITY,
            shear_yield: f64::INFINITY,
            plastic_limit: None,
        }
    }

    /// The same parameters yielding at `tensile` and `shear` (Pa) instead of staying elastic
    /// up to the strengths, tearing after `plastic_limit` (m; `None`: the bond radius) of
    /// plastic displacement (see the module documentation).
    pub fn with_yield(self, tensile: f64, shear: f64, plastic_limit: Option<f64>) -> Self {
        Self {
            tensile_yield: tensile,
            shear_yield: shear,
            plastic_limit,
            ..self
        }
    }

    /// The same parameters with dashpots at the fraction `ratio` of critical damping.
    pub fn with_damping(self, ratio: f64) -> Self {
        Self {
            damping_ratio: ratio,
            ..self
        }
    }

    /// The same parameters with a normal spring that returns the fraction `restitution`² of
    /// the work of a compression cycle (see the module documentation).
    pub fn with_compression_restitution(self, restitution: f64) -> Self {
        Self {
            compression_restitution: restitution,
            ..self
        }
    }

    /// Parameters whose bond radius is `ratio` × the smaller particle radius.
    pub fn with_radius_ratio(
        normal_stiffness: f64,
        shear_stiffness: f64,
        tensile_strength: f64,
        shear_strength: f64,
        ratio: f64,
    ) -> Self {
        Self {
            radius: BondRadius::RatioOfSmaller(ratio),
            ..Self::new(
                normal_stiffness,
                shear_stiffness,
                tensile_strength,
                shear_strength,
                0.0,
            )
        }
    }

    /// Checks that stiffnesses and the radius are positive and finite and the strengths
    /// positive (an infinite strength makes an unbreakable bond).
    pub fn validate(&self) -> Result<(), String> {
        let positive_finite = [
            ("normal_stiffness", self.normal_stiffness),
            ("shear_stiffness", self.shear_stiffness),
            match self.radius {
                BondRadius::Fixed(r) => ("radius", r),
                BondRadius::RatioOfSmaller(r) => ("radius_ratio", r),
            },
        ];
        for (name, value) in positive_finite {
            if !(value > 0.0 && value.is_finite()) {
                return Err(format!("bond {name} must be > 0 and finite, found {value}"));
            }
        }
        if !(self.damping_ratio >= 0.0 && self.damping_ratio.is_finite()) {
            return Err(format!(
                "bond damping_ratio must be >= 0 and finite, found {}",
                self.damping_ratio
            ));
        }
        if !(self.compression_restitution > 0.0 && self.compression_restitution <= 1.0) {
            return Err(format!(
                "bond compression_restitution must be in (0, 1], found {}",
                self.compression_restitution
            ));
        }
        if let Some(limit) = self.plastic_limit {
            if limit.is_nan() || limit <= 0.0 {
                return Err(format!("bond plastic_limit must be > 0 (m), found {limit}"));
            }
        }
        for (name, value) in [
            ("tensile_strength", self.tensile_strength),
            ("shear_strength", self.shear_strength),
            ("tensile_yield", self.tensile_yield),
            ("shear_yield", self.shear_yield),
        ] {
            if value.is_nan() || value <= 0.0 {
                return Err(format!("bond {name} must be > 0, found {value}"));
            }
        }
        Ok(())
    }

    /// The properties of one bond between spheres of radii `ri` and `rj`.
    pub fn resolve(&self, ri: f64, rj: f64) -> BondProperties {
        let radius = match self.radius {
            BondRadius::Fixed(r) => r,
            BondRadius::RatioOfSmaller(ratio) => ratio * ri.min(rj),
        };
        BondProperties {
            normal_stiffness: self.normal_stiffness,
            shear_stiffness: self.shear_stiffness,
            tensile_strength: self.tensile_strength,
            shear_strength: self.shear_strength,
            radius,
            damping_ratio: self.damping_ratio,
            compression_restitution: self.compression_restitution,
            tensile_yield: self.tensile_yield,
            shear_yield: self.shear_yield,
            plastic_limit: self.plastic_limit.unwrap_or(radius),
        }
    }
}

/// The constants of one bond (its radius resolved).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondProperties {
    /// S_n^b, N/m³.
    pub normal_stiffness: f64,
    /// S_t^b, N/m³.
    pub shear_stiffness: f64,
    /// σ_c, Pa.
    pub tensile_strength: f64,
    /// τ_c, Pa.
    pub shear_strength: f64,
    /// R_B, m.
    pub radius: f64,
    /// ζ, the fraction of critical damping of each spring (0: none).
    pub damping_ratio: f64,
    /// e_b, the restitution of the normal spring in compression (1: elastic).
    pub compression_restitution: f64,
    /// σ_y, Pa (∞: no yield).
    pub tensile_yield: f64,
    /// τ_y, Pa (∞: no yield).
    pub shear_yield: f64,
    /// Plastic displacement at which a yielded bond tears, m.
    pub plastic_limit: f64,
}

impl BondProperties {
    /// Cross-section area A = π R_B².
    pub fn area(&self) -> f64 {
        PI * self.radius * self.radius
    }

    /// Polar moment of area J = π R_B⁴ / 2 (the bending moment of area is J / 2).
    pub fn polar_moment(&self) -> f64 {
        0.5 * PI * self.radius.powi(4)
    }
}

/// Which strength a bond exceeded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BreakMode {
    /// Tensile stress −F_n/A + 2|M_t|R_B/J above σ_c (tension and/or bending).
    Tension,
    /// Shear stress |F_t|/A + |M_n|R_B/J above τ_c (shear and/or twist).
    Shear,
}

/// When and why a bond broke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Breakage {
    /// `World::step_count` at the end of the step in which it broke.
    pub step: u64,
    /// Simulated time at the end of that step, s.
    pub time: f64,
    /// The criterion exceeded (the larger stress-to-strength ratio when both were).
    pub mode: BreakMode,
    /// Tensile stress at breakage, Pa.
    pub tensile_stress: f64,
    /// Shear stress at breakage, Pa.
    pub shear_stress: f64,
}

/// One bond and its state, as handed out and taken in by [`BondSet`] (which stores it more
/// compactly). Loads are those the bond exerts on the second particle (see the module
/// documentation for the signs); a broken bond keeps the loads it carried when it broke but
/// no longer applies them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bond {
    /// Stable ids of the two particles, smaller first.
    pub ids: [u32; 2],
    /// Stiffnesses, strengths and radius.
    pub properties: BondProperties,
    /// Normal force along n, N (positive: compression).
    pub normal_force: f64,
    /// Shear force in the tangent plane, N.
    pub shear_force: Vec3,
    /// Twist moment along n, N m.
    pub twist_moment: Vec3,
    /// Bending moment in the tangent plane, N m.
    pub bending_moment: Vec3,
    /// Unit normal from the first to the second particle at the last update.
    pub normal: Vec3,
    /// Largest compressive normal force the bond has carried, N (kept for bonds whose normal
    /// spring is hysteretic; 0 otherwise).
    pub max_compression: f64,
    /// Plastic displacement the bond has flowed by, m (0 unless it yields).
    pub plastic_displacement: f64,
    /// Set once the bond has broken.
    pub broken: Option<Breakage>,
}

impl Bond {
    /// A bond without load between particles `ids`, `normal` being the current unit vector
    /// from `ids[0]` to `ids[1]` (both are swapped if the ids come larger first).
    pub fn new(ids: [u32; 2], properties: BondProperties, normal: Vec3) -> Self {
        let (ids, normal) = if ids[0] <= ids[1] {
            (ids, normal)
        } else {
            ([ids[1], ids[0]], -normal)
        };
        Self {
            ids,
            properties,
            normal_force: 0.0,
            shear_force: Vec3::ZERO,
            twist_moment: Vec3::ZERO,
            bending_moment: Vec3::ZERO,
            normal,
            max_compression: 0.0,
            plastic_displacement: 0.0,
            broken: None,
        }
    }

    /// True until the bond breaks.
    pub fn is_intact(&self) -> bool {
        self.broken.is_none()
    }

    /// Tensile stress −F_n/A + 2|M_t|R_B/J, Pa (negative under pure compression).
    pub fn tensile_stress(&self) -> f64 {
        BondKind::of(self.properties).tensile_stress(self.normal_force, self.bending_moment)
    }

    /// Shear stress |F_t|/A + |M_n|R_B/J, Pa.
    pub fn shear_stress(&self) -> f64 {
        BondKind::of(self.properties).shear_stress(self.shear_force, self.twist_moment.length())
    }
}

/// Loads of one bond in the last force evaluation.
#[derive(Clone, Copy, Debug, Default)]
struct BondLoad {
    force_on_first: Vec3,
    torque_on_first: Vec3,
    torque_on_second: Vec3,
}

/// Marks a bond end whose particle no longer exists.
const MISSING: u32 = u32::MAX;

/// The part of a bond that every step reads and writes, kept small because the bond update
/// streams through all of them: the constants live once per distinct [`BondProperties`] in
/// [`BondKind`], the ids and breakage records in their own arrays.
#[derive(Clone, Copy, Debug)]
struct BondState {
    normal: Vec3,
    shear_force: Vec3,
    twist_moment: Vec3,
    bending_moment: Vec3,
    normal_force: f64,
    max_compression: f64,
    plastic_displacement: f64,
    /// Index into [`BondSet::kinds`].
    kind: u32,
    intact: bool,
}

/// The constants shared by all bonds of the same properties, with the four spring
/// stiffnesses (from A and J) and the stress factors set up once: a step then multiplies
/// where it would divide.
#[derive(Clone, Copy, Debug)]
struct BondKind {
    properties: BondProperties,
    /// S_n A, S_t A, S_t J and S_n J / 2: normal, shear, twist and bending stiffness.
    normal_spring: f64,
    shear_spring: f64,
    twist_spring: f64,
    bending_spring: f64,
    /// 1 / A, 2 R_B / J and R_B / J, the stress per unit force and moment.
    inv_area: f64,
    bending_stress: f64,
    twist_stress: f64,
    /// 1 / σ_c and 1 / τ_c.
    inv_tensile_strength: f64,
    inv_shear_strength: f64,
    /// Whether a yield stress lies below its strength (else the bond breaks before it yields).
    yields: bool,
}

impl BondKind {
    fn of(properties: BondProperties) -> Self {
        let area = properties.area();
        let polar = properties.polar_moment();
        Self {
            properties,
            normal_spring: properties.normal_stiffness * area,
            shear_spring: properties.shear_stiffness * area,
            twist_spring: properties.shear_stiffness * polar,
            bending_spring: properties.normal_stiffness * 0.5 * polar,
            inv_area: 1.0 / area,
            bending_stress: 2.0 * properties.radius / polar,
            twist_stress: properties.radius / polar,
            inv_tensile_strength: 1.0 / properties.tensile_strength,
            inv_shear_strength: 1.0 / properties.shear_strength,
            yields: properties.tensile_yield < properties.tensile_strength
                || properties.shear_yield < properties.shear_strength,
        }
    }

    /// −F_n/A + 2|M_t|R_B/J, as [`Bond::tensile_stress`].
    #[inline]
    fn tensile_stress(&self, normal_force: f64, bending_moment: Vec3) -> f64 {
        -normal_force * self.inv_area + bending_moment.length() * self.bending_stress
    }

    /// |F_t|/A + |M_n|R_B/J, as [`Bond::shear_stress`].
    #[inline]
    fn shear_stress(&self, shear_force: Vec3, twist_magnitude: f64) -> f64 {
        shear_force.length() * self.inv_area + twist_magnitude * self.twist_stress
    }
}

/// The bit pattern of a [`BondProperties`], to find bonds that share one [`BondKind`].
fn kind_key(p: &BondProperties) -> [u64; 10] {
    [
        p.normal_stiffness.to_bits(),
        p.shear_stiffness.to_bits(),
        p.tensile_strength.to_bits(),
        p.shear_strength.to_bits(),
        p.radius.to_bits(),
        p.damping_ratio.to_bits(),
        p.compression_restitution.to_bits(),
        p.tensile_yield.to_bits(),
        p.shear_yield.to_bits(),
        p.plastic_limit.to_bits(),
    ]
}

/// One of a bond's four springs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BondSpring {
    /// Along the line of centres.
    Normal,
    /// Along the line of centres, on the unloading branch of a compacting bond (1/e_b²
    /// stiffer).
    CompactedNormal,
    /// Across it, with the particles' lever arms to the bond point.
    Shear,
    /// About the line of centres.
    Twist,
    /// Bending across it.
    Bending,
}

impl BondSpring {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            BondSpring::Normal => "normal",
            BondSpring::CompactedNormal => "normal (unloading from compaction)",
            BondSpring::Shear => "shear",
            BondSpring::Twist => "twist",
            BondSpring::Bending => "bending",
        }
    }

    /// The model keys that set this spring's stiffness.
    pub fn stiffness_key(self) -> &'static str {
        match self {
            BondSpring::Normal | BondSpring::Bending => "normal_stiffness",
            BondSpring::CompactedNormal => "normal_stiffness (or raise compression_restitution)",
            BondSpring::Shear | BondSpring::Twist => "shear_stiffness",
        }
    }
}

/// The fastest free oscillation of a set of bonds ([`BondSet::fastest_oscillation`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondOscillation {
    /// Stable ids of the bond's particles, smaller first.
    pub ids: [u32; 2],
    /// Their materials.
    pub materials: [u16; 2],
    /// Which of its springs.
    pub spring: BondSpring,
    /// Its angular frequency, rad/s.
    pub omega: f64,
}

impl BondOscillation {
    /// Steps of `dt` per period 2π/ω.
    pub fn steps_per_period(&self, dt: f64) -> f64 {
        std::f64::consts::TAU / (self.omega * dt)
    }
}

/// All bonds of a world, with the per-particle incidence lists the gather walks.
#[derive(Clone, Debug, Default)]
pub struct BondSet {
    /// Stable ids of each bond's particles, smaller first.
    ids: Vec<[u32; 2]>,
    states: Vec<BondState>,
    /// When and why each bond broke (`None` while intact).
    breakages: Vec<Option<Breakage>>,
    kinds: Vec<BondKind>,
    kind_of: FxHashMap<[u64; 10], u32>,
    /// Array indices of each bond's particles (`MISSING` where gone).
    ends: Vec<[u32; 2]>,
    /// `offsets[p]..offsets[p + 1]` index `incidence` for particle p.
    offsets: Vec<u32>,
    /// Bond index × 2 + side (0: the particle is the first of the bond, 1: the second).
    incidence: Vec<u32>,
    loads: Vec<BondLoad>,
    /// Neighbour-list build count at which `ends` was last computed (`None`: stale).
    indexed_at_build: Option<u64>,
    /// Multiple time stepping: the bonds with a fast particle, evaluated between slow passes,
    /// listed for the slow classes of generation `fast_listed_for` (`None`: stale, as after
    /// every look-up of the indices).
    fast: Vec<u32>,
    fast_listed_for: Option<u64>,
    /// How many times the fast list was made (its users know when to look again).
    fast_generation: u64,
}

impl BondSet {
    /// No bonds.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bond `k` in storage order: bonds are appended as they are formed, and each time the
    /// world reorders its particles (see [`crate::dem::world::World::refresh_lists`]) they are sorted along the
    /// new particle order.
    ///
    /// # Panics
    /// If `k` is not below [`BondSet::len`].
    pub fn bond(&self, k: usize) -> Bond {
        let s = &self.states[k];
        Bond {
            ids: self.ids[k],
            properties: self.kinds[s.kind as usize].properties,
            normal_force: s.normal_force,
            shear_force: s.shear_force,
            twist_moment: s.twist_moment,
            bending_moment: s.bending_moment,
            normal: s.normal,
            max_compression: s.max_compression,
            plastic_displacement: s.plastic_displacement,
            broken: self.breakages[k],
        }
    }

    /// A copy of every bond, in storage order (as [`BondSet::bond`]).
    pub fn bonds(&self) -> Vec<Bond> {
        (0..self.len()).map(|k| self.bond(k)).collect()
    }

    /// Number of bonds, intact or broken.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// True when there are no bonds.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Number of intact bonds.
    pub fn intact_count(&self) -> usize {
        self.states.iter().filter(|s| s.intact).count()
    }

    /// Number of broken bonds.
    pub fn broken_count(&self) -> usize {
        self.len() - self.intact_count()
    }

    /// Number of broken bonds whose particles' stable ids (smaller first) `which` picks (those
    /// of one body: both ids in its range).
    pub fn broken_count_where(&self, which: impl Fn([u32; 2]) -> bool) -> usize {
        self.ids
            .iter()
            .zip(&self.states)
            .filter(|(&ids, s)| !s.intact && which(ids))
            .count()
    }

    /// The fastest free oscillation of the intact bonds whose particles (array indices, the
    /// smaller id first) `which` picks, on the masses and moments of inertia of their
    /// particles: for each of the four springs ω² = stiffness × the sum of its ends' inverse
    /// masses (inertias), the shear spring with its ends' lever arms (r²/I) and a compacting
    /// bond's normal spring on its unloading branch (1/e_b² stiffer). Velocity Verlet is
    /// stable for ω Δt < 2 and follows the oscillation for ω Δt well below 1; `None` when no
    /// bond is picked or every picked bond joins fixed particles.
    pub fn fastest_oscillation(
        &self,
        particles: &Particles,
        which: impl Fn(usize, usize) -> bool,
    ) -> Option<BondOscillation> {
        let index = particles.index_of_ids();
        let at = |id: u32| {
            index
                .get(id as usize)
                .copied()
                .flatten()
                .map(|k| k as usize)
        };
        let mut fastest: Option<BondOscillation> = None;
        for (&ids, state) in self.ids.iter().zip(&self.states) {
            if !state.intact {
                continue;
            }
            let (Some(a), Some(b)) = (at(ids[0]), at(ids[1])) else {
                continue;
            };
            if !which(a, b) {
                continue;
            }
            let kind = &self.kinds[state.kind as usize];
            let p = particles;
            let inv_mass = p.inv_mass[a] + p.inv_mass[b];
            let inv_inertia = p.inv_inertia[a] + p.inv_inertia[b];
            let levers = p.radius[a] * p.radius[a] * p.inv_inertia[a]
                + p.radius[b] * p.radius[b] * p.inv_inertia[b];
            let e_b = kind.properties.compression_restitution;
            let (normal, unloading) = if e_b < 1.0 {
                (BondSpring::CompactedNormal, 1.0 / (e_b * e_b))
            } else {
                (BondSpring::Normal, 1.0)
            };
            let springs = [
                (normal, kind.normal_spring * unloading * inv_mass),
                (BondSpring::Shear, kind.shear_spring * (inv_mass + levers)),
                (BondSpring::Twist, kind.twist_spring * inv_inertia),
                (BondSpring::Bending, kind.bending_spring * inv_inertia),
            ];
            for (spring, omega2) in springs {
                let omega = omega2.sqrt();
                if omega > 0.0 && fastest.is_none_or(|f| omega > f.omega) {
                    fastest = Some(BondOscillation {
                        ids,
                        materials: [p.material[a], p.material[b]],
                        spring,
                        omega,
                    });
                }
            }
        }
        fastest
    }

    /// Bonds that broke after step `step` (`World::step_count`), in bond order.
    pub fn broken_since(&self, step: u64) -> Vec<Bond> {
        (0..self.len())
            .filter(|&k| self.breakages[k].is_some_and(|b| b.step > step))
            .map(|k| self.bond(k))
            .collect()
    }

    /// The bond between the particles with stable ids `a` and `b`, if any (a linear search).
    pub fn between(&self, a: u32, b: u32) -> Option<Bond> {
        let key = if a <= b { [a, b] } else { [b, a] };
        self.ids
            .iter()
            .position(|&ids| ids == key)
            .map(|k| self.bond(k))
    }

    /// Intact bonds with one end at the particle of stable id `id`.
    pub fn intact_count_at(&self, id: u32) -> usize {
        self.ids
            .iter()
            .zip(&self.states)
            .filter(|(ids, s)| s.intact && ids.contains(&id))
            .count()
    }

    /// Adds bonds (their loads as given); pairs that already have a bond are skipped. Returns
    /// how many were added.
    pub fn add(&mut self, bonds: impl IntoIterator<Item = Bond>) -> usize {
        let mut existing: FxHashSet<[u32; 2]> = self.ids.iter().copied().collect();
        let before = self.len();
        for bond in bonds {
            if !existing.insert(bond.ids) {
                continue;
            }
            let kinds = &mut self.kinds;
            let kind = *self
                .kind_of
                .entry(kind_key(&bond.properties))
                .or_insert_with(|| {
                    kinds.push(BondKind::of(bond.properties));
                    (kinds.len() - 1) as u32
                });
            self.ids.push(bond.ids);
            self.states.push(BondState {
                normal: bond.normal,
                shear_force: bond.shear_force,
                twist_moment: bond.twist_moment,
                bending_moment: bond.bending_moment,
                normal_force: bond.normal_force,
                max_compression: bond.max_compression,
                plastic_displacement: bond.plastic_displacement,
                kind,
                intact: bond.broken.is_none(),
            });
            self.breakages.push(bond.broken);
        }
        self.invalidate_indices();
        self.len() - before
    }

    /// Removes every bond.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Forces the particle indices to be looked up again at the next evaluation; needed only
    /// if particles are reordered or replaced outside [`crate::dem::world::World::refresh_lists`].
    pub fn invalidate_indices(&mut self) {
        self.indexed_at_build = None;
    }

    /// Stable ids of every particle connected to one of `seed_ids` through intact bonds (the
    /// seeds included), ascending.
    pub fn bonded_components(&self, seed_ids: &[u32]) -> Vec<u32> {
        let mut adjacent: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
        for (&[a, b], _) in self.ids.iter().zip(&self.states).filter(|(_, s)| s.intact) {
            adjacent.entry(a).or_default().push(b);
            adjacent.entry(b).or_default().push(a);
        }
        let mut reached: FxHashSet<u32> = seed_ids.iter().copied().collect();
        let mut frontier: Vec<u32> = reached.iter().copied().collect();
        while let Some(id) = frontier.pop() {
            for &next in adjacent.get(&id).map_or(&[][..], |v| v.as_slice()) {
                if reached.insert(next) {
                    frontier.push(next);
                }
            }
        }
        let mut ids: Vec<u32> = reached.into_iter().collect();
        ids.sort_unstable();
        ids
    }

    /// For every stable id below `n_ids`, the smallest id it is joined to through intact
    /// bonds (itself when it has none): particles with the same root are one bonded piece.
    pub fn component_roots(&self, n_ids: usize) -> Vec<u32> {
        let mut parent: Vec<u32> = (0..n_ids as u32).collect();
        fn root(parent: &mut [u32], mut x: u32) -> u32 {
            while parent[x as usize] != x {
                let up = parent[parent[x as usize] as usize];
                parent[x as usize] = up;
                x = up;
            }
            x
        }
        for (&[a, b], _) in self.ids.iter().zip(&self.states).filter(|(_, s)| s.intact) {
            if (a as usize) >= n_ids || (b as usize) >= n_ids {
                continue;
            }
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            // The smaller root stays a root, so every root is its piece's smallest id.
            match ra.cmp(&rb) {
                std::cmp::Ordering::Less => parent[rb as usize] = ra,
                std::cmp::Ordering::Greater => parent[ra as usize] = rb,
                std::cmp::Ordering::Equal => {}
            }
        }
        (0..n_ids as u32).map(|x| root(&mut parent, x)).collect()
    }

    /// Puts the bonds in the order of their particles (by the smaller array index of their
    /// ends, then the larger), so that the bond update walks the particle arrays nearly in
    /// order instead of at random; called after the particles were reordered. Bonds whose
    /// particles are gone go last, in the order they had. The order depends only on the
    /// particle order and the previous bond order (a serial, stable sort), so it is the same
    /// on any number of threads.
    pub(crate) fn sort_along(&mut self, particles: &Particles) {
        if self.is_empty() {
            return;
        }
        let keys: Vec<(u32, u32)> = self
            .end_indices(particles)
            .into_iter()
            .map(|[ia, ib]| {
                if ia == MISSING || ib == MISSING {
                    (MISSING, MISSING)
                } else {
                    (ia.min(ib), ia.max(ib))
                }
            })
            .collect();
        if keys.windows(2).all(|w| w[0] <= w[1]) {
            return;
        }
        let mut order: Vec<u32> = (0..self.len() as u32).collect();
        order.sort_by_key(|&k| keys[k as usize]);
        // In place, so that the sort needs no second copy of the bond arrays.
        permute_in_place(&mut self.ids, &order);
        permute_in_place(&mut self.states, &order);
        permute_in_place(&mut self.breakages, &order);
        self.loads.resize(order.len(), BondLoad::default());
        permute_in_place(&mut self.loads, &order);
        self.invalidate_indices();
    }

    /// The array indices of every bond's two particles, in bond order (`MISSING` where a
    /// particle is gone).
    fn end_indices(&self, particles: &Particles) -> Vec<[u32; 2]> {
        let index_of = particles.index_of_ids();
        let lookup = |id: u32| {
            index_of
                .get(id as usize)
                .copied()
                .flatten()
                .unwrap_or(MISSING)
        };
        self.ids
            .iter()
            .map(|ids| [lookup(ids[0]), lookup(ids[1])])
            .collect()
    }

    /// Maps ids to indices and rebuilds the incidence lists.
    fn reindex(&mut self, particles: &Particles) {
        self.ends = self.end_indices(particles);
        self.fast_listed_for = None;
        let n = particles.len();
        self.offsets = vec![0; n + 1];
        let present = |e: &[u32; 2]| e[0] != MISSING && e[1] != MISSING;
        for e in self.ends.iter().filter(|e| present(e)) {
            self.offsets[e[0] as usize + 1] += 1;
            self.offsets[e[1] as usize + 1] += 1;
        }
        for k in 0..n {
            self.offsets[k + 1] += self.offsets[k];
        }
        let mut fill = self.offsets.clone();
        self.incidence = vec![0; self.offsets[n] as usize];
        for (b, e) in self.ends.iter().enumerate() {
            if !present(e) {
                continue;
            }
            for (side, &particle) in e.iter().enumerate() {
                let slot = &mut fill[particle as usize];
                self.incidence[*slot as usize] = ((b as u32) << 1) | side as u32;
                *slot += 1;
            }
        }
    }

    /// Updates every intact bond for one step of length `dt` (0: only evaluate the loads of the
    /// current state) and fills the load slots the gather can read (those of bonds with an
    /// awake end; a broken bond's slot stays zero from the step it broke). `list_builds` is the
    /// neighbour list's build count (indices are looked up again whenever it changes); `step`
    /// and `time` label breakages and are those at the end of the step. A bond between two
    /// slow particles (multiple time stepping) is left as it is between slow passes; one that
    /// was slow over the slow step a slow pass ends is advanced by `slow.dt` in it, seeing the
    /// mean velocities and spins over that step (`slow_motion`, by particle index).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn compute_loads(
        &mut self,
        particles: &Particles,
        list_builds: u64,
        dt: f64,
        step: u64,
        time: f64,
        slow: SlowPass<'_>,
        slow_motion: (&[Vec3], &[Vec3]),
    ) {
        if self.states.is_empty() {
            return;
        }
        self.ensure_indexed(particles, list_builds);
        self.loads.resize(self.len(), BondLoad::default());
        let p = particles;
        if slow.on && !slow.evaluated {
            self.compute_fast_loads(p, dt, step, time, slow);
            return;
        }
        let kinds = &self.kinds;
        let ids = &self.ids;
        self.states
            .par_iter_mut()
            .zip(self.breakages.par_iter_mut())
            .zip(self.ends.par_iter())
            .zip(self.loads.par_iter_mut())
            .enumerate()
            .with_min_len(512)
            .for_each(|(k, (((state, breakage), &[a, b]), load))| {
                // Slots that nothing reads are not touched, so the sleeping bed costs little
                // memory traffic: a bond whose particles are gone is in no incidence list; a
                // broken bond's slot was zeroed when it broke; and the gather skips sleepers,
                // so the slot of a bond between two of them is not read (its state stays as it
                // is: two sleeping ends do not move).
                if a == MISSING || b == MISSING {
                    return;
                }
                let (a, b) = (a as usize, b as usize);
                if p.asleep[a] && p.asleep[b] {
                    return;
                }
                if !state.intact {
                    return;
                }
                let (bond_dt, motion) = if slow.was_slow(a, b) {
                    (slow.dt, slow_motion)
                } else {
                    (dt, (&p.velocity[..], &p.omega[..]))
                };
                debug_assert!(p.id[a] == ids[k][0] && p.id[b] == ids[k][1]);
                let kind = &kinds[state.kind as usize];
                *load = update_bond(state, kind, breakage, p, motion, a, b, bond_dt, step, time);
            });
    }

    /// Between slow passes: only the bonds with a fast particle (the list kept since the
    /// indices were last looked up and the classes last changed), the slow ones left as they
    /// are.
    fn compute_fast_loads(
        &mut self,
        p: &Particles,
        dt: f64,
        step: u64,
        time: f64,
        slow: SlowPass<'_>,
    ) {
        if self.fast_listed_for != Some(slow.generation) {
            self.fast = self
                .ends
                .iter()
                .enumerate()
                .filter(|(_, &[a, b])| {
                    a != MISSING && b != MISSING && !slow.is_slow(a as usize, b as usize)
                })
                .map(|(k, _)| k as u32)
                .collect();
            self.fast_listed_for = Some(slow.generation);
            self.fast_generation += 1;
        }
        let (states, breakages, ends, kinds) =
            (&self.states, &self.breakages, &self.ends, &self.kinds);
        let motion = (&p.velocity[..], &p.omega[..]);
        let updated: Vec<Option<(BondState, Option<Breakage>, BondLoad)>> = self
            .fast
            .par_iter()
            .with_min_len(512)
            .map(|&k| {
                let k = k as usize;
                let [a, b] = ends[k];
                let (a, b) = (a as usize, b as usize);
                let mut state = states[k];
                if (p.asleep[a] && p.asleep[b]) || !state.intact {
                    return None;
                }
                let mut breakage = breakages[k];
                let kind = &kinds[state.kind as usize];
                let load = update_bond(
                    &mut state,
                    kind,
                    &mut breakage,
                    p,
                    motion,
                    a,
                    b,
                    dt,
                    step,
                    time,
                );
                Some((state, breakage, load))
            })
            .collect();
        for (&k, u) in self.fast.iter().zip(updated) {
            if let Some((state, breakage, load)) = u {
                let k = k as usize;
                self.states[k] = state;
                self.breakages[k] = breakage;
                self.loads[k] = load;
            }
        }
    }

    /// The particle indices of the bonds with a fast end (as of [`BondSet::fast_generation`]).
    pub(crate) fn fast_ends(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.fast.iter().map(|&k| self.ends[k as usize])
    }

    /// Changes whenever the list of bonds with a fast end is made again.
    pub(crate) fn fast_generation(&self) -> u64 {
        self.fast_generation
    }

    /// Looks the particle indices up again if the list was rebuilt (particles may have been
    /// reordered) since they were last looked up.
    pub(crate) fn ensure_indexed(&mut self, particles: &Particles, list_builds: u64) {
        if self.indexed_at_build != Some(list_builds) || self.offsets.len() != particles.len() + 1 {
            self.reindex(particles);
            self.indexed_at_build = Some(list_builds);
        }
    }

    /// Array indices of both ends of every intact bond whose particles exist, in bond order
    /// (valid after [`BondSet::ensure_indexed`]).
    pub(crate) fn intact_ends(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.states
            .iter()
            .zip(&self.ends)
            .filter(|(s, e)| s.intact && e[0] != MISSING && e[1] != MISSING)
            .map(|(_, &e)| e)
    }

    /// Adds the bond loads on particle `k` of the last evaluation, in ascending bond order;
    /// with multiple time stepping, those of slow bonds summed apart and added with their
    /// weight in a slow pass, left out between.
    #[inline]
    pub(crate) fn add_loads(
        &self,
        k: usize,
        force: &mut Vec3,
        torque: &mut Vec3,
        slow: SlowPass<'_>,
    ) {
        if k + 1 >= self.offsets.len() {
            return;
        }
        let incident = &self.incidence[self.offsets[k] as usize..self.offsets[k + 1] as usize];
        let add = |e: u32, force: &mut Vec3, torque: &mut Vec3| {
            let load = &self.loads[(e >> 1) as usize];
            if e & 1 == 0 {
                *force += load.force_on_first;
                *torque += load.torque_on_first;
            } else {
                *force -= load.force_on_first;
                *torque += load.torque_on_second;
            }
        };
        if !slow.may_be_slow(k) {
            for &e in incident {
                add(e, force, torque);
            }
            return;
        }
        let (mut slow_force, mut slow_torque) = (Vec3::ZERO, Vec3::ZERO);
        for &e in incident {
            let other = self.ends[(e >> 1) as usize][(1 - (e & 1)) as usize];
            if slow.may_be_slow(other as usize) {
                if slow.evaluated {
                    add(e, &mut slow_force, &mut slow_torque);
                }
            } else {
                add(e, force, torque);
            }
        }
        if slow.evaluated {
            *force += slow_force * slow.weight;
            *torque += slow_torque * slow.weight;
        }
    }
}

/// Reorders `v` so that element k is the one that was at `order[k]` (a permutation of the
/// indices), following each cycle of the permutation with one element held aside.
fn permute_in_place<T: Copy>(v: &mut [T], order: &[u32]) {
    debug_assert_eq!(v.len(), order.len());
    let mut placed = vec![false; v.len()];
    for start in 0..v.len() {
        if placed[start] {
            continue;
        }
        let held = v[start];
        let mut k = start;
        loop {
            placed[k] = true;
            let from = order[k] as usize;
            if from == start {
                v[k] = held;
                break;
            }
            v[k] = v[from];
            k = from;
        }
    }
}

/// The rotation by the smallest angle taking unit vector `from` onto unit vector `to`
/// (Rodrigues' formula with axis from × to; identity when they are opposite), set up once and
/// applied to several vectors.
struct Tilt {
    axis: Vec3,
    cos: f64,
    /// 1 / (1 + cos); 0 marks the identity.
    inv_one_plus_cos: f64,
}

impl Tilt {
    #[inline]
    fn between(from: Vec3, to: Vec3) -> Self {
        let cos = from.dot(to);
        if cos <= -1.0 + 1e-12 {
            return Self {
                axis: Vec3::ZERO,
                cos: 1.0,
                inv_one_plus_cos: 0.0,
            };
        }
        Self {
            axis: from.cross(to),
            cos,
            inv_one_plus_cos: 1.0 / (1.0 + cos),
        }
    }

    #[inline]
    fn apply(&self, v: Vec3) -> Vec3 {
        let axis = self.axis;
        v * self.cos + axis.cross(v) + axis * (axis.dot(v) * self.inv_one_plus_cos)
    }
}

/// sin and cos of an angle that is almost always tiny (a pair's spin in one step): by their
/// Taylor series to the term below double precision when |x| < 1e-3, else by `sin_cos`.
#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < 1e-3 {
        let x2 = x * x;
        // Next terms: x⁷/5040 and x⁸/40320, below 2e-25 of the value here. The factors are
        // multiplied rather than divided by: a division costs several multiplications.
        const SIXTH: f64 = 1.0 / 6.0;
        const TWENTIETH: f64 = 1.0 / 20.0;
        const TWELFTH: f64 = 1.0 / 12.0;
        const THIRTIETH: f64 = 1.0 / 30.0;
        let sin = x * (1.0 - x2 * SIXTH * (1.0 - x2 * TWENTIETH));
        let cos = 1.0 - x2 * 0.5 * (1.0 - x2 * TWELFTH * (1.0 - x2 * THIRTIETH));
        (sin, cos)
    } else {
        x.sin_cos()
    }
}

/// `v` carried along with the pair: tilted with the normal, turned by the spin (sine and
/// cosine) about the new normal `n`, and put back in the tangent plane.
#[inline(always)]
fn follow(v: Vec3, tilt: &Tilt, n: Vec3, sin: f64, cos: f64) -> Vec3 {
    let r = rotate_by(tilt.apply(v), n, sin, cos);
    r - n * r.dot(n)
}

/// Rotation of `v` about unit vector `axis` by the angle whose sine and cosine are given.
#[inline]
fn rotate_by(v: Vec3, axis: Vec3, sin: f64, cos: f64) -> Vec3 {
    v * cos + axis.cross(v) * sin + axis * (axis.dot(v) * (1.0 - cos))
}

/// The normal force after the elastic increment `step` (positive: compressing) of a bond whose
/// normal spring is hysteretic in compression (Walton and Braun's bilinear spring): it loads
/// at the bond stiffness up to the largest compression reached so far, `max_compression`, and
/// unloads and reloads below it 1/e_b² times stiffer; in tension it is elastic.
#[inline]
fn hysteretic_normal_force(force: f64, step: f64, max_compression: &mut f64, e_b: f64) -> f64 {
    let stiffer = 1.0 / (e_b * e_b);
    let next = if step >= 0.0 {
        if force < 0.0 {
            // From tension: elastic up to zero, then on the reloading branch.
            let to_zero = -force;
            if step <= to_zero {
                force + step
            } else {
                reload(0.0, step - to_zero, *max_compression, stiffer)
            }
        } else {
            reload(force, step, *max_compression, stiffer)
        }
    } else if force > 0.0 {
        // Unloading on the stiff branch; past zero the rest of the increment is tension.
        let unloaded = force + step * stiffer;
        if unloaded >= 0.0 {
            unloaded
        } else {
            unloaded / stiffer
        }
    } else {
        force + step
    };
    *max_compression = max_compression.max(next);
    next
}

/// Compression from `force` ≥ 0 by the elastic increment `step` ≥ 0: on the stiff branch up
/// to `max_compression`, at the bond stiffness beyond it.
#[inline]
fn reload(force: f64, step: f64, max_compression: f64, stiffer: f64) -> f64 {
    if force >= max_compression {
        return force + step;
    }
    let reloaded = force + step * stiffer;
    if reloaded <= max_compression {
        reloaded
    } else {
        max_compression + (reloaded - max_compression) / stiffer
    }
}

/// Plastic flow of a yielding bond (see "Yield" in the module documentation): scales back the
/// loads that raise the tensile stress above σ_y and those that raise the shear stress above
/// τ_y, adds what was taken away to `plastic_displacement`, and returns the criterion that
/// flowed most if that has passed the plastic limit (the bond tears).
#[inline]
fn flow(
    kind: &BondKind,
    normal_force: &mut f64,
    shear_force: &mut Vec3,
    twist: &mut f64,
    bending_moment: &mut Vec3,
    plastic_displacement: &mut f64,
) -> Option<BreakMode> {
    let props = &kind.properties;
    let mut tensile_flow = 0.0;
    let sigma = kind.tensile_stress(*normal_force, *bending_moment);
    if sigma > props.tensile_yield {
        let moment = bending_moment.length();
        let keep = if *normal_force < 0.0 {
            // Tension and bending both stretch the rim: scale both.
            let keep = props.tensile_yield / sigma;
            tensile_flow = -*normal_force * (1.0 - keep) / kind.normal_spring;
            *normal_force *= keep;
            keep
        } else {
            // Under compression only the bending stretches it.
            (props.tensile_yield + *normal_force * kind.inv_area) / (moment * kind.bending_stress)
        };
        tensile_flow += moment * (1.0 - keep) / kind.bending_spring * props.radius;
        *bending_moment *= keep;
    }
    let mut shear_flow = 0.0;
    let tau = kind.shear_stress(*shear_force, twist.abs());
    if tau > props.shear_yield {
        let keep = props.shear_yield / tau;
        shear_flow = shear_force.length() * (1.0 - keep) / kind.shear_spring
            + twist.abs() * (1.0 - keep) / kind.twist_spring * props.radius;
        *shear_force *= keep;
        *twist *= keep;
    }
    *plastic_displacement += tensile_flow + shear_flow;
    (*plastic_displacement > props.plastic_limit).then_some(if tensile_flow >= shear_flow {
        BreakMode::Tension
    } else {
        BreakMode::Shear
    })
}

/// One bond's step: rotate its loads with the pair, add the increments, test for breakage
/// (recording it in `breakage`) and return what it exerts on its particles `a` (first) and
/// `b` (second).
#[allow(clippy::too_many_arguments)]
fn update_bond(
    bond: &mut BondState,
    kind: &BondKind,
    breakage: &mut Option<Breakage>,
    p: &Particles,
    (velocity, omega): (&[Vec3], &[Vec3]),
    a: usize,
    b: usize,
    dt: f64,
    step: u64,
    time: f64,
) -> BondLoad {
    let d = p.position[b] - p.position[a];
    let dist = d.length();
    if dist == 0.0 {
        return BondLoad::default();
    }
    let n = d * (1.0 / dist);
    let (wa, wb) = (omega[a], omega[b]);
    // Follow the pair: tilt of the normal, then the mean spin about it. One tilt factor and
    // one sine and cosine serve both vectors.
    let tilt = Tilt::between(bond.normal, n);
    let spin = 0.5 * (wa + wb).dot(n) * dt;
    let (sin, cos) = small_sin_cos(spin);
    let mut shear_force = follow(bond.shear_force, &tilt, n, sin, cos);
    let mut bending_moment = follow(bond.bending_moment, &tilt, n, sin, cos);
    let mut twist = bond.twist_moment.dot(bond.normal);
    let mut normal_force = bond.normal_force;
    // Relative motion of b with respect to a at the bond point.
    let overlap = p.radius[a] + p.radius[b] - dist;
    let lever_a = p.radius[a] - 0.5 * overlap;
    let lever_b = p.radius[b] - 0.5 * overlap;
    let v = velocity[b] - velocity[a] - (wa * lever_a + wb * lever_b).cross(n);
    let v_n = v.dot(n);
    let v_t = v - n * v_n;
    let w = wb - wa;
    let w_n = w.dot(n);
    let w_t = w - n * w_n;
    let props = kind.properties;
    let normal_step = -v_n * kind.normal_spring * dt;
    if props.compression_restitution < 1.0 {
        normal_force = hysteretic_normal_force(
            normal_force,
            normal_step,
            &mut bond.max_compression,
            props.compression_restitution,
        );
    } else {
        normal_force += normal_step;
    }
    shear_force -= v_t * (kind.shear_spring * dt);
    twist -= w_n * kind.twist_spring * dt;
    bending_moment -= w_t * (kind.bending_spring * dt);
    let mut torn = None;
    if kind.yields {
        torn = flow(
            kind,
            &mut normal_force,
            &mut shear_force,
            &mut twist,
            &mut bending_moment,
            &mut bond.plastic_displacement,
        );
    }
    bond.normal = n;
    bond.normal_force = normal_force;
    bond.shear_force = shear_force;
    bond.twist_moment = n * twist;
    bond.bending_moment = bending_moment;
    let sigma = kind.tensile_stress(normal_force, bending_moment);
    let tau = kind.shear_stress(shear_force, twist.abs());
    let tension_ratio = sigma * kind.inv_tensile_strength;
    let shear_ratio = tau * kind.inv_shear_strength;
    if let Some(mode) = torn {
        bond.intact = false;
        *breakage = Some(Breakage {
            step,
            time,
            mode,
            tensile_stress: sigma,
            shear_stress: tau,
        });
        return BondLoad::default();
    }
    if tension_ratio > 1.0 || shear_ratio > 1.0 {
        bond.intact = false;
        *breakage = Some(Breakage {
            step,
            time,
            mode: if tension_ratio >= shear_ratio {
                BreakMode::Tension
            } else {
                BreakMode::Shear
            },
            tensile_stress: sigma,
            shear_stress: tau,
        });
        return BondLoad::default();
    }
    let mut force_on_b = n * normal_force + shear_force;
    let mut moment_on_b = bond.twist_moment + bending_moment;
    if props.damping_ratio > 0.0 {
        let inv_mass = p.inv_mass[a] + p.inv_mass[b];
        let inv_inertia = p.inv_inertia[a] + p.inv_inertia[b];
        if inv_mass > 0.0 && inv_inertia > 0.0 {
            let (m, i) = (1.0 / inv_mass, 1.0 / inv_inertia);
            let c = 2.0 * props.damping_ratio;
            force_on_b -= n * (c * (kind.normal_spring * m).sqrt() * v_n)
                + v_t * (c * (kind.shear_spring * m).sqrt());
            moment_on_b -= n * (c * (kind.twist_spring * i).sqrt() * w_n)
                + w_t * (c * (kind.bending_spring * i).sqrt());
        }
    }
    let shear_arm = n.cross(shear_force);
    BondLoad {
        force_on_first: -force_on_b,
        torque_on_first: -shear_arm * lever_a - moment_on_b,
        torque_on_second: -shear_arm * lever_b + moment_on_b,
    }
}

#[cfg(test)]
mod tests {
    use super::{permute_in_place, small_sin_cos, Bond, BondParams, BondSet};
    use crate::dem::Vec3;

    #[test]
    fn a_bond_state_is_128_bytes_as_the_storage_section_says() {
        assert_eq!(std::mem::size_of::<super::BondState>(), 128);
    }

    #[test]
    fn component_roots_name_each_piece_by_its_smallest_id() {
        let props = BondParams::new(1e7, 1e7, 1e5, 1e5, 1e-3).resolve(1e-3, 1e-3);
        let mut set = BondSet::new();
        // Pieces {0, 2, 5} and {1, 4}; 3 and 6 alone.
        set.add([[2, 5], [0, 2], [4, 1]].map(|ids| Bond::new(ids, props, Vec3::X)));
        assert_eq!(set.component_roots(7), vec![0, 1, 0, 3, 1, 0, 6]);
        // Ids past the range are left out, not followed.
        set.add([Bond::new([3, 9], props, Vec3::X)]);
        assert_eq!(set.component_roots(7)[3], 3);
    }

    #[test]
    fn permuting_in_place_takes_each_element_from_its_place_in_the_order() {
        let order = [3u32, 0, 4, 1, 2, 5];
        let mut v = [10, 11, 12, 13, 14, 15];
        let expected: Vec<i32> = order.iter().map(|&k| v[k as usize]).collect();
        permute_in_place(&mut v, &order);
        assert_eq!(v.to_vec(), expected);
    }

    #[test]
    fn small_angle_series_matches_sin_cos() {
        for x in [0.0, 1e-12, -3e-7, 2.5e-5, -4e-4, 9.99e-4, 1e-3, 0.3, -2.0] {
            let (s, c) = small_sin_cos(x);
            let (s0, c0) = f64::sin_cos(x);
            assert!((s - s0).abs() <= 2.0 * f64::EPSILON * s0.abs(), "sin {x}");
            assert!((c - c0).abs() <= 2.0 * f64::EPSILON, "cos {x}");
        }
    }
}
