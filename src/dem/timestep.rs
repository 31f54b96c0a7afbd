//! Choosing and checking the time step: the Rayleigh time of the smallest, stiffest particle
//! and the Hertz contact time at the fastest expected impact (the contact-time check is
//! stated in `crate::scenario::timestep`, which chooses a scenario's step).

/// Rayleigh time T_R = π R √(ρ/G) / (0.1631 ν + 0.8766).
pub fn rayleigh_time(radius: f64, density: f64, shear_modulus: f64, poisson_ratio: f64) -> f64 {
    std::f64::consts::PI * radius * (density / shear_modulus).sqrt()
        / (0.1631 * poisson_ratio + 0.8766)
}

/// The factor of the Hertz contact time: t_c = this × (m*² / (R* E*² v))^{1/5}.
pub const HERTZ_CONTACT_TIME_FACTOR: f64 = 2.868;

/// Duration of a head-on elastic Hertz contact, t_c = 2.868 (m*² / (R* E*² v))^{1/5}.
pub fn hertz_contact_time(
    effective_mass: f64,
    effective_radius: f64,
    effective_youngs: f64,
    speed: f64,
) -> f64 {
    HERTZ_CONTACT_TIME_FACTOR
        * (effective_mass * effective_mass
            / (effective_radius * effective_youngs * effective_youngs * speed))
            .powf(0.2)
}

/// Peak force of a head-on elastic Hertz contact: 4/3 E* √R* δ_max^{3/2} with
/// δ_max = (15 m* v² / (16 E* √R*))^{2/5}.
pub fn hertz_peak_force(
    effective_mass: f64,
    effective_radius: f64,
    effective_youngs: f64,
    speed: f64,
) -> f64 {
    let sr = effective_radius.sqrt();
    let dmax = (15.0 * effective_mass * speed * speed / (16.0 * effective_youngs * sr)).powf(0.4);
    4.0 / 3.0 * effective_youngs * sr * dmax.powf(1.5)
}

/// The step fraction above which a run is refused unless the scenario allows it.
pub const MAX_RAYLEIGH_FRACTION: f64 = 0.4;

/// Steps per contact below which the report warns that impacts are under-resolved.
pub const MIN_STEPS_PER_CONTACT: f64 = 30.0;

/// Largest ω Δt of a bond spring a run accepts: velocity Verlet is stable up to 2, but
/// beyond 1 (fewer than 2π steps a period) it no longer follows the spring's motion.
pub const MAX_BOND_OMEGA_DT: f64 = 1.0;

/// ω Δt a bed's own relaxation step keeps its bonds' springs at (12.6 steps a period): that
/// step is chosen, not given, so it is chosen with a margin.
pub const RELAX_BOND_OMEGA_DT: f64 = 0.5;

/// Facts about the chosen time step, reported in summaries.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TimeStepReport {
    /// The step, s.
    pub dt: f64,
    /// Rayleigh time of the smallest, stiffest particle, s.
    pub rayleigh_time: f64,
    /// dt / Rayleigh time.
    pub rayleigh_fraction: f64,
    /// Impact speed used for the contact-time check, m/s.
    pub impact_speed: f64,
    /// Hertz contact time at that speed for the smallest particle pair, s.
    pub contact_time: f64,
    /// Steps per contact.
    pub steps_per_contact: f64,
    /// Warnings (under-resolved contacts).
    pub warnings: Vec<String>,
    /// The slow forces of multiple time stepping, if on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slow: Option<SlowStepReport>,
    /// The adaptive sub-stepping, if on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<crate::dem::world::AdaptiveStep>,
}

/// The slow forces of a multiple-time-stepping run (see [`crate::dem::slow`]).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SlowStepReport {
    /// Names of the slow materials.
    pub materials: Vec<String>,
    /// Their indices in the material table.
    #[serde(skip)]
    pub material_indices: Vec<u16>,
    /// Steps per slow evaluation (1: no material is slow enough, every force every step).
    pub ratio: u32,
    /// The slow step, s.
    pub dt: f64,
    /// Shortest time of the slow materials' own contacts, s: their particles' Rayleigh time,
    /// over the square root of the stiffening of a hysteretic curve.
    pub rayleigh_time: f64,
    /// The slow step over that time.
    pub rayleigh_fraction: f64,
    /// Neighbour-list hops around fast particles (and those a moving wall touches) whose
    /// slow-material particles are stepped every step.
    #[serde(default)]
    pub fast_layers: u32,
}

/// Neighbour-list hops of the fast region around fast particles, unless a scenario says: one
/// hop makes the bed's spheres beside a fast one fast, so that the contacts and bonds under
/// an impact are stepped as in a single-step run (the 350 mm drop's true peak moved by 2.3 %
/// with none, by 0.02 % with one or two).
pub const DEFAULT_FAST_LAYERS: u32 = 1;

impl SlowStepReport {
    /// The world's slow forces (`None` when nothing is slow).
    pub fn forces(&self) -> Option<crate::dem::slow::SlowForces> {
        if self.ratio < 2 || self.material_indices.is_empty() {
            return None;
        }
        crate::dem::slow::SlowForces::new(&self.material_indices, self.ratio)
            .ok()
            .map(|s| s.with_layers(self.fast_layers))
    }
}
