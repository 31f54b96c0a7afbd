//! Contact laws behind two traits, and the registry through which input files name them.
//!
//! A [`ContactLaw`] gives the normal and tangential force of one contact from its geometry and
//! its history; a [`RollingLaw`] gives the rolling-resistance torques. Each law lives in its own
//! file and registers a [`ContactLawFactory`] or [`RollingLawFactory`] with `inventory`, so a
//! new law is one new file: the model loader finds it by name, and the law reads its own
//! parameters from the model file through a [`ParamReader`], which rejects keys nobody read.
//!
//! Sign conventions: the unit normal `n` points from particle i to particle j (or from the
//! particle to the wall); forces and torques are those acting on i. The relative velocity at
//! the contact point is that of i minus that of j, so a positive normal component means the
//! pair is approaching.

pub mod constant_torque;
pub mod elasto_plastic;
pub mod epsd;
pub mod epsd2;
pub mod hertz_mindlin;
pub mod hysteretic;
pub mod jkr;
pub mod params;
pub mod restitution;

use super::material::{Material, PairElastic};
use super::Vec3;
pub use params::ParamReader;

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
    /// Law-specific flags (bit 0: the surfaces have touched since the contact began).
    pub flags: u32,
    /// Largest overlap the contact has reached, m (elasto-plastic laws; 0 otherwise).
    pub max_overlap: f64,
}

impl ContactHistory {
    /// Flag: the pair has touched (δ ≥ 0) since the contact began.
    pub const TOUCHED: u32 = 1;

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
    /// guard allows for it (see [`super::guards`]).
    fn adhesion_energy_bound(&self, _max_radius: f64) -> f64 {
        0.0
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

/// Everything a law's constructor may use.
pub struct LawContext<'a> {
    /// The first material of the pair.
    pub material_a: &'a Material,
    /// The second material of the pair.
    pub material_b: &'a Material,
    /// Their effective elastic constants.
    pub elastic: PairElastic,
}

/// Builds a contact law from its context and parameters.
pub type ContactLawBuilder =
    fn(&LawContext, &mut ParamReader) -> Result<Box<dyn ContactLaw>, String>;
/// Builds a rolling law from its context and parameters.
pub type RollingLawBuilder =
    fn(&LawContext, &mut ParamReader) -> Result<Box<dyn RollingLaw>, String>;

/// Registers a contact law under a name.
pub struct ContactLawFactory {
    /// Name used in model files (`law = "..."`).
    pub name: &'static str,
    /// One line that says what the law is.
    pub summary: &'static str,
    /// Builds the law, reading its own parameters.
    pub build: ContactLawBuilder,
}

/// Registers a rolling-resistance law under a name.
pub struct RollingLawFactory {
    /// Name used in model files (`rolling = "..."`).
    pub name: &'static str,
    /// One line that says what the law is.
    pub summary: &'static str,
    /// Builds the law, reading its own parameters.
    pub build: RollingLawBuilder,
}

inventory::collect!(ContactLawFactory);
inventory::collect!(RollingLawFactory);

/// The registered contact law called `name`.
pub fn contact_law_factory(name: &str) -> Option<&'static ContactLawFactory> {
    inventory::iter::<ContactLawFactory>().find(|f| f.name == name)
}

/// The registered rolling law called `name`.
pub fn rolling_law_factory(name: &str) -> Option<&'static RollingLawFactory> {
    inventory::iter::<RollingLawFactory>().find(|f| f.name == name)
}

/// Names of all registered contact laws, sorted.
pub fn contact_law_names() -> Vec<&'static str> {
    let mut v: Vec<_> = inventory::iter::<ContactLawFactory>()
        .map(|f| f.name)
        .collect();
    v.sort_unstable();
    v
}

/// Names of all registered rolling laws, sorted.
pub fn rolling_law_names() -> Vec<&'static str> {
    let mut v: Vec<_> = inventory::iter::<RollingLawFactory>()
        .map(|f| f.name)
        .collect();
    v.sort_unstable();
    v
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
