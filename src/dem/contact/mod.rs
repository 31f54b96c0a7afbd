//! Contact laws composed by role, and the registry through which model files name them.
//!
//! A contact between two materials is a [`ContactLaw`]: the normal and tangential force of
//! one contact from its geometry and its history. The built-in law is [`Composed`], made of
//! one sub-model per role, each chosen by name in the model file's `[[interaction]]`:
//!
//! | role | key | sub-models | gives |
//! | --- | --- | --- | --- |
//! | normal curve | `normal` | `hertz` (default), `plastic`, `hysteretic` | elastic normal force and contact radius at an overlap, and what the curve keeps (the largest overlap) |
//! | adhesion | `adhesion` | `none` (default), `jkr` | whether the pair interacts, the overlap the normal curve sees, the attraction, the interaction range |
//! | damping | `damping` | `viscoelastic` (default), `velocity_dependent` | the normal and tangential dampers from `restitution` (at the contact's impact speed for `velocity_dependent`), the clamp of the normal force |
//! | tangential | `tangential` | `mindlin` (default) | the tangential spring and its Coulomb cap (`static_friction`, `friction_cap`) |
//! | rolling | `rolling` | `none` (default), `constant_torque`, `epsd`, `epsd2` | rolling torques, a [`RollingLaw`] of its own |
//!
//! One evaluation of [`Composed`] runs the roles in this order: the adhesion decides whether
//! the pair interacts and maps the overlap to the one the normal curve sees (itself without
//! adhesion, the Hertz-equivalent overlap a²/R* with JKR); the normal curve gives the elastic
//! force and the contact radius a there; the damping adds the normal damper scaled by
//! √(2E*a m*) (and clamps); the tangential sub-model updates its spring with the tangential
//! damper and caps it by the repulsive normal force (`friction_cap` says how); last the
//! adhesion's attraction is added.
//! The world then hands the resulting force to the rolling law, if any. Twisting has no role
//! of its own: `epsd` resists twist about the normal with its rolling spring and dashpot
//! (`rolling_torsion`, on by default); the other rolling laws and the contact leave twist free.
//!
//! The model-file laws `law = "hertz_mindlin"`, `"hertz_mindlin_jkr"`,
//! `"hertz_mindlin_plastic"` and `"hertz_mindlin_hysteretic"` are [`Preset`]s: names for one
//! choice of the four contact roles ([`presets`]), bitwise equal to the single-piece laws of
//! those names (the reference the tests keep). `law` and the four role keys exclude each
//! other; `rolling` goes with either. Without both, the roles' defaults make `hertz_mindlin`.
//!
//! Every sub-model reads its own parameters from the model file through a [`ParamReader`],
//! which rejects keys that no sub-model read.
//!
//! # Adding a sub-model
//! One new file in the role's folder ([`normal`], [`adhesion`], [`damping`], [`tangential`],
//! [`rolling`]): a type implementing the role's trait ([`normal::NormalCurve`],
//! [`adhesion::Adhesion`], [`damping::Damping`], [`tangential::Tangential`], [`RollingLaw`]),
//! a builder that reads its parameters, and an `inventory::submit!` of a [`SubModel`] whose
//! [`Builder`] variant names the role. Its builder returns the role's `Other` variant
//! (e.g. [`normal::NormalModel::Other`]), and a law with it evaluates through the roles' trait
//! objects. The built-in sub-models are variants of their role's enum: for every combination
//! of them, [`Composed::into_law`] (which the model loader calls) gives a law with their
//! concrete types compiled in, so that a contact costs one indirect call (the world's call of
//! the [`ContactLaw`]) and no dispatch per role. A new sub-model that matters for speed
//! becomes a variant, with an arm in `into_law`. A new preset is one `inventory::submit!` of
//! a [`Preset`].
//!
//! # Example: JKR adhesion on an elasto-plastic normal curve
//! ```
//! let model = r#"
//! [[material]]
//! name = "pot"
//! density = 627.0
//! youngs_modulus = 1.25e6
//! poisson_ratio = 0.43
//!
//! [[material]]
//! name = "soil"
//! density = 1452.0
//! shear_modulus = 1.0e6
//! poisson_ratio = 0.42
//!
//! [[interaction]]
//! materials = ["pot", "soil"]
//! normal = "plastic"          # Thornton: yields at a mean contact pressure
//! yield_pressure = 2.0e5      # Pa
//! adhesion = "jkr"
//! surface_energy = 1.07       # J/m²
//! restitution = 0.31          # the viscoelastic damper (damping = "viscoelastic")
//! static_friction = 0.88      # the Mindlin spring's cap (tangential = "mindlin")
//! rolling = "constant_torque"
//! rolling_friction = 0.35
//! "#;
//! let spec: dibble::model::ModelSpec = toml::from_str(model).unwrap();
//! let table = spec.build("example").unwrap();
//! let law = &table.interaction(0, 1).unwrap().contact;
//! assert_eq!(law.name(), "composed");
//! assert!(law.max_gap(0.003) > 0.0); // JKR's attraction reaches across a gap
//! ```
//!
//! Sign conventions: the unit normal `n` points from particle i to particle j (or from the
//! particle to the wall); forces and torques are those acting on i. The relative velocity at
//! the contact point is that of i minus that of j, so a positive normal component means the
//! pair is approaching.

pub mod adhesion;
pub mod composed;
pub mod damping;
pub mod normal;
pub mod params;
pub mod presets;
pub mod registry;
pub mod restitution;
pub mod rolling;
pub mod tangential;

use super::material::{Material, PairElastic};
use super::Vec3;
pub use composed::Composed;
pub use params::ParamReader;
pub use registry::{Builder, Preset, Role, RoleChoice, SubModel};

/// Geometry and kinematics of one contact, computed by the solver for the law.
#[derive(Clone, Copy, Debug)]
pub struct ContactGeometry {
    /// Unit normal from i to j.
    pub normal: Vec3,
    /// Overlap δ = R_i + R_j − distance (negative: a gap).
    pub overlap: f64,
    /// Effective radius R*.
    pub effective_radius: f64,
    /// Effective mass m*.
    pub effective_mass: f64,
    /// Distance from the centre of i to the contact point.
    pub lever_i: f64,
    /// Distance from the centre of j to the contact point (0 for a wall).
    pub lever_j: f64,
    /// Velocity of i's surface minus j's surface at the contact point.
    pub relative_velocity: Vec3,
    /// Angular velocity of i.
    pub omega_i: Vec3,
    /// Angular velocity of j (the wall's for a wall contact).
    pub omega_j: Vec3,
    /// Mass of i.
    pub mass_i: f64,
    /// Mass of j (infinite for a wall).
    pub mass_j: f64,
    /// Moment of inertia of i about its centre.
    pub inertia_i: f64,
    /// Moment of inertia of j (infinite for a wall).
    pub inertia_j: f64,
    /// Time step.
    pub dt: f64,
}

/// State a contact carries from step to step; keyed by the pair's stable particle ids, so it
/// survives neighbour-list rebuilds and particle reordering.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactHistory {
    /// Tangential spring force on i (incremental form).
    pub tangential: Vec3,
    /// Rolling spring torque on i (elastic–plastic rolling laws).
    pub rolling: Vec3,
    /// Law-specific flags (bit 0: the surfaces have touched since the contact began; bit 1:
    /// `impact_speed` holds the approach speed of the first pressed step).
    pub flags: u32,
    /// Normal approach speed (m/s) of the contact's first pressed step, kept for dampings
    /// whose restitution depends on the impact speed (0 otherwise). Single precision fills
    /// the padding after `flags`, so the history keeps its 64 bytes.
    pub impact_speed: f32,
    /// Largest overlap the contact has reached, m (elasto-plastic laws; 0 otherwise).
    pub max_overlap: f64,
}

impl ContactHistory {
    /// Flag: the pair has touched (δ ≥ 0) since the contact began.
    pub const TOUCHED: u32 = 1;
    /// Flag: `impact_speed` has been recorded.
    pub const IMPACT_RECORDED: u32 = 2;

    /// True when the history holds nothing worth keeping across a rebuild.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.flags == 0
            && self.tangential == Vec3::ZERO
            && self.rolling == Vec3::ZERO
            && self.max_overlap == 0.0
    }
}

/// What a contact law returns.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactForce {
    /// Total force on i (normal + tangential).
    pub force: Vec3,
    /// Signed normal force magnitude, repulsive positive (elastic + damping).
    pub normal_force: f64,
    /// Current tangential stiffness, for rolling laws that derive their stiffness from it.
    pub tangential_stiffness: f64,
    /// True when the pair interacts this step (in contact, or inside an attractive range).
    pub active: bool,
}

/// Normal + tangential contact law between two materials.
pub trait ContactLaw: Send + Sync {
    /// The name input files use for this law.
    fn name(&self) -> &'static str;
    /// Force of one contact. The law updates `history` (tangential spring, flags) and must
    /// leave it empty once the contact has ended.
    fn force(&self, geometry: &ContactGeometry, history: &mut ContactHistory) -> ContactForce;
    /// Largest gap (m) at which the law still acts between particles up to `max_radius`;
    /// 0 for purely repulsive laws.
    fn max_gap(&self, _max_radius: f64) -> f64 {
        0.0
    }
    /// The coefficient of restitution the law was asked for, if it has one.
    fn restitution(&self) -> Option<f64> {
        None
    }
    /// Upper bound of the kinetic energy (J) one contact between particles up to
    /// `max_radius` can gain from adhesion; 0 for purely repulsive laws. The energy-balance
    /// guard allows for it (see [`crate::dem::world::guards`]).
    fn adhesion_energy_bound(&self, _max_radius: f64) -> f64 {
        0.0
    }
    /// How many times stiffer than its loading (Hertz) curve a contact of this law can get at
    /// the same force: the unloading branch of a hysteretic curve. The contacts' own time
    /// scale is the Rayleigh time over its square root.
    fn stiffening(&self) -> f64 {
        1.0
    }
}

/// What a rolling law exerts on the two particles of one contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RollingTorques {
    /// Torque on i, applied as it is (N m).
    pub on_i: Vec3,
    /// Torque on j, applied as it is (N m).
    pub on_j: Vec3,
    /// Size of a torque opposing i's own spin (N m), as a constant rolling friction exerts.
    /// The world sums these over all of i's contacts and applies the sum against i's spin,
    /// limited to what stops that spin within one step: limited contact by contact, three
    /// contacts would together reverse the spin, each step more (a spin that grows instead
    /// of stopping).
    pub resisting_i: f64,
    /// As `resisting_i`, for j.
    pub resisting_j: f64,
}

impl RollingTorques {
    /// Torques applied as they are, and nothing that opposes spin.
    pub fn applied(on_i: Vec3, on_j: Vec3) -> Self {
        Self {
            on_i,
            on_j,
            ..Self::default()
        }
    }
}

/// Rolling resistance between two materials.
pub trait RollingLaw: Send + Sync {
    /// The name input files use for this law.
    fn name(&self) -> &'static str;
    /// Rolling torques on i and on j for a contact whose normal force is `contact`.
    fn torques(
        &self,
        geometry: &ContactGeometry,
        contact: &ContactForce,
        history: &mut ContactHistory,
    ) -> RollingTorques;
}

/// Everything a sub-model's builder may use.
pub struct LawContext<'a> {
    /// The first material of the pair.
    pub material_a: &'a Material,
    /// The second material of the pair.
    pub material_b: &'a Material,
    /// Their effective elastic constants.
    pub elastic: PairElastic,
}

/// Rotates a history vector onto the tangent plane of `normal`, keeping its magnitude, so
/// that a stored spring follows the pair as it rolls.
#[inline]
pub fn rotate_onto_plane(v: Vec3, normal: Vec3) -> Vec3 {
    let mag2 = v.length_squared();
    if mag2 == 0.0 {
        return v;
    }
    let projected = v - normal * v.dot(normal);
    let p2 = projected.length_squared();
    if p2 == 0.0 {
        return Vec3::ZERO;
    }
    projected * (mag2 / p2).sqrt()
}

#[cfg(test)]
mod tests {
    use super::ContactHistory;

    #[test]
    fn a_contact_history_fills_one_cache_line() {
        // Every pair of the neighbour list carries one: the impact speed lives in padding.
        assert_eq!(std::mem::size_of::<ContactHistory>(), 64);
    }
}
