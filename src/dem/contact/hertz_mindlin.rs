//! Hertz–Mindlin (no slip) contact, in the form of the commercial code of the study
//! (physics.md): Hertz normal spring, Mindlin tangential spring updated incrementally
//! (ΔF_t = −S_t v_t Δt, rotated onto the current tangent plane), viscous dampers scaled by
//! √(S m*), and a Coulomb cap.
//!
//! Two choices are explicit parameters because they change results:
//! - `normal_force = "free" | "clamped"`: whether the damped normal force may turn tensile as
//!   the pair separates. "free" (default) returns the requested restitution with the
//!   commercial β; "clamped" needs a re-solved β ([`super::restitution::beta_for`]), used
//!   unless `restitution_mapping = "commercial"` asks for the commercial β as it is.
//! - `friction_cap = "strict" | "spring"`: "strict" (default) bounds spring + damping by
//!   μ_s |F_n|; "spring" is LIGGGHTS' rule: the spring alone is compared with μ_s |F_n|; when
//!   it slides the force is the capped spring, when it sticks the damping is added on top, so
//!   a sticking contact can carry more than μ_s times the normal force.
//!
//! ```
//! use dibble::dem::contact::{ContactGeometry, ContactHistory, ContactLaw};
//! use dibble::dem::contact::hertz_mindlin::HertzMindlin;
//! use dibble::dem::Vec3;
//! let law = HertzMindlin::new(1.0e6, 4.0e5, 0.5, 0.4);
//! let g = ContactGeometry {
//!     normal: Vec3::Z, overlap: 1e-5, effective_radius: 1e-3, effective_mass: 1e-3,
//!     lever_i: 1e-3, lever_j: 1e-3, relative_velocity: Vec3::ZERO, omega_i: Vec3::ZERO,
//!     omega_j: Vec3::ZERO, mass_i: 2e-3, mass_j: 2e-3, inertia_i: 1e-9, inertia_j: 1e-9,
//!     dt: 1e-6,
//! };
//! let f = law.force(&g, &mut ContactHistory::default());
//! // 4/3 E* √R* δ^{3/2}, pushing i away from j (against the normal).
//! let expected = 4.0 / 3.0 * 1.0e6 * (1e-3f64).sqrt() * (1e-5f64).powf(1.5);
//! assert!((f.normal_force - expected).abs() < 1e-12 * expected.max(1.0));
//! assert!(f.force.z < 0.0);
//! ```

use super::{
    restitution, ContactForce, ContactGeometry, ContactHistory, ContactLaw, ContactLawFactory,
    LawContext, ParamReader,
};

/// How the Coulomb cap bounds the tangential force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrictionCap {
    /// |spring + damping| ≤ μ_s |F_n|.
    Strict,
    /// |spring| ≤ μ_s |F_n|; damping added only while sticking (LIGGGHTS).
    SpringOnly,
}

/// What the tangential history stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TangentialSpring {
    /// The spring force, updated by ΔF_t = −S_t v_t Δt (energy-consistent when δ changes).
    Incremental,
    /// The tangential displacement ξ, with F_t = −S_t(δ) ξ at the current stiffness
    /// (LIGGGHTS' `tangential history`): the force follows S_t as the overlap changes.
    Displacement,
}

/// Hertz–Mindlin (no slip) between one pair of materials.
#[derive(Clone, Debug)]
pub struct HertzMindlin {
    effective_youngs: f64,
    effective_shear: f64,
    restitution: f64,
    static_friction: f64,
    /// −2 √(5/6) β, positive for e < 1.
    damping_factor: f64,
    /// √(2 E*) and √(8 G*): with q = √(√(R*δ) m*), √(S_n m*) = √(2E*) q and √(S_t m*) = √(8G*) q.
    sqrt_2e: f64,
    sqrt_8g: f64,
    clamp_tensile: bool,
    cap: FrictionCap,
    spring: TangentialSpring,
}

impl HertzMindlin {
    /// A contact with effective moduli E*, G*, restitution e and static friction μ_s, the
    /// normal force left free and the strict Coulomb cap.
    pub fn new(effective_youngs: f64, effective_shear: f64, restitution: f64, mu: f64) -> Self {
        Self {
            effective_youngs,
            effective_shear,
            restitution,
            static_friction: mu,
            damping_factor: damping_factor(restitution::beta_for(restitution, false, true)),
            sqrt_2e: (2.0 * effective_youngs).sqrt(),
            sqrt_8g: (8.0 * effective_shear).sqrt(),
            clamp_tensile: false,
            cap: FrictionCap::Strict,
            spring: TangentialSpring::Incremental,
        }
    }

    /// Clamps the normal force at zero; `honour_restitution` re-solves β so that e is kept.
    pub fn with_clamped_normal(mut self, honour_restitution: bool) -> Self {
        self.clamp_tensile = true;
        self.damping_factor = damping_factor(restitution::beta_for(
            self.restitution,
            true,
            honour_restitution,
        ));
        self
    }

    /// Chooses how the Coulomb cap applies.
    pub fn with_friction_cap(mut self, cap: FrictionCap) -> Self {
        self.cap = cap;
        self
    }

    /// Chooses what the tangential history stores.
    pub fn with_tangential_spring(mut self, spring: TangentialSpring) -> Self {
        self.spring = spring;
        self
    }

    /// Elastic normal force and normal stiffness S_n at overlap δ ≥ 0.
    #[inline]
    pub fn elastic(&self, overlap: f64, effective_radius: f64) -> (f64, f64) {
        let sqrt_rd = (effective_radius * overlap).sqrt();
        let sn = 2.0 * self.effective_youngs * sqrt_rd;
        (2.0 / 3.0 * sn * overlap, sn)
    }

    /// Tangential force on i for a repulsive normal force `normal_force`, updating the spring;
    /// `sqrt_rd` is √(R*δ) (or the contact radius a), `q` is √(sqrt_rd · m*).
    #[inline]
    pub fn tangential(
        &self,
        g: &ContactGeometry,
        sqrt_rd: f64,
        q: f64,
        normal_force: f64,
        history: &mut ContactHistory,
    ) -> (super::Vec3, f64) {
        let n = g.normal;
        let vt = g.relative_velocity - n * g.relative_velocity.dot(n);
        let st = 8.0 * self.effective_shear * sqrt_rd;
        let damping = vt * (-self.damping_factor * self.sqrt_8g * q);
        let cap = self.static_friction * normal_force.abs();
        let cap2 = cap * cap;
        // `spring` is the spring force on i; `scale_history` maps a change of it back to the
        // stored quantity (the force itself, or the displacement ξ = −F/S_t).
        let (mut spring, displacement) = match self.spring {
            TangentialSpring::Incremental => (
                super::rotate_onto_plane(history.tangential, n) - vt * (st * g.dt),
                None,
            ),
            TangentialSpring::Displacement => {
                // As LIGGGHTS: project the stored displacement onto the tangent plane (no
                // rescaling), add this step's slip.
                let h = history.tangential;
                let xi = h - n * h.dot(n) + vt * g.dt;
                (xi * -st, Some(xi))
            }
        };
        let mut ratio = 1.0;
        let ft = match self.cap {
            FrictionCap::Strict => {
                let trial = spring + damping;
                let t2 = trial.length_squared();
                if t2 > cap2 {
                    let capped = trial * (cap / t2.sqrt());
                    spring = capped;
                    ratio = f64::NAN; // the stored value is recomputed from the capped force
                    capped
                } else {
                    trial
                }
            }
            FrictionCap::SpringOnly => {
                let s2 = spring.length_squared();
                if s2 > cap2 {
                    ratio = cap / s2.sqrt();
                    spring *= ratio;
                    spring
                } else {
                    spring + damping
                }
            }
        };
        history.tangential = match displacement {
            None => spring,
            Some(xi) if !ratio.is_nan() => xi * ratio,
            Some(_) if st > 0.0 => spring / -st,
            Some(_) => super::Vec3::ZERO,
        };
        (ft, st)
    }
}

impl HertzMindlin {
    /// The whole contact force for an elastic normal force `elastic` (repulsive positive) at
    /// contact radius `contact_radius` (√(R*δ) for Hertz): the normal damper scaled by
    /// √(2E*a m*), the optional clamp, and the tangential spring with its cap. Laws that
    /// change only the elastic normal curve (elasto-plastic) build on this.
    #[inline]
    pub fn damped(
        &self,
        g: &ContactGeometry,
        elastic: f64,
        contact_radius: f64,
        history: &mut ContactHistory,
    ) -> ContactForce {
        let n = g.normal;
        let q = (contact_radius * g.effective_mass).sqrt();
        let approach = g.relative_velocity.dot(n);
        let mut fnorm = elastic + self.damping_factor * self.sqrt_2e * q * approach;
        if self.clamp_tensile && fnorm < 0.0 {
            fnorm = 0.0;
        }
        let (ft, st) = self.tangential(g, contact_radius, q, fnorm, history);
        history.flags |= ContactHistory::TOUCHED;
        ContactForce {
            force: ft - n * fnorm,
            normal_force: fnorm,
            tangential_stiffness: st,
            active: true,
        }
    }
}

impl HertzMindlin {
    /// The whole contact force for a law whose elastic normal curve depends on the largest
    /// overlap the contact has reached (the plastic laws): `curve(δ, δ_max, R*)` gives the
    /// elastic force and the contact radius, a radius of 0 meaning that the surfaces have
    /// parted at the plastic overlap although the spheres still overlap. δ_max is kept in the
    /// history, and forgotten with it when the pair separates.
    #[inline]
    pub fn with_largest_overlap(
        &self,
        g: &ContactGeometry,
        history: &mut ContactHistory,
        curve: impl Fn(f64, f64, f64) -> (f64, f64),
    ) -> ContactForce {
        let overlap = g.overlap;
        if overlap <= 0.0 {
            *history = ContactHistory::default();
            return ContactForce::default();
        }
        let max_overlap = history.max_overlap.max(overlap);
        history.max_overlap = max_overlap;
        let (elastic, a) = curve(overlap, max_overlap, g.effective_radius);
        if a == 0.0 {
            // Parted at the plastic overlap: no force, the indentation is remembered.
            history.tangential = super::Vec3::ZERO;
            history.rolling = super::Vec3::ZERO;
            history.flags |= ContactHistory::TOUCHED;
            return ContactForce::default();
        }
        self.damped(g, elastic, a, history)
    }
}

fn damping_factor(beta: f64) -> f64 {
    -2.0 * (5.0f64 / 6.0).sqrt() * beta
}

impl ContactLaw for HertzMindlin {
    fn name(&self) -> &'static str {
        "hertz_mindlin"
    }

    #[inline]
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        let overlap = g.overlap;
        if overlap <= 0.0 {
            *history = ContactHistory::default();
            return ContactForce::default();
        }
        let sqrt_rd = (g.effective_radius * overlap).sqrt();
        let sn = 2.0 * self.effective_youngs * sqrt_rd;
        self.damped(g, 2.0 / 3.0 * sn * overlap, sqrt_rd, history)
    }

    fn restitution(&self) -> Option<f64> {
        Some(self.restitution)
    }
}

impl HertzMindlin {
    /// The law from a model-file table: `restitution`, `static_friction` and the optional
    /// `normal_force`, `restitution_mapping`, `friction_cap`, `tangential_spring`. Laws built
    /// on Hertz–Mindlin (JKR) read the same keys through this.
    pub fn from_params(ctx: &LawContext, p: &mut ParamReader) -> Result<Self, String> {
        let e = p.number_in("restitution", 0.0, true, 1.0)?;
        let mu = p.number_in("static_friction", 0.0, false, f64::INFINITY)?;
        let normal = p.choice_or("normal_force", "free", &["free", "clamped"])?;
        let mapping = p.choice_or("restitution_mapping", "honour", &["honour", "commercial"])?;
        let cap = p.choice_or("friction_cap", "strict", &["strict", "spring"])?;
        let spring = p.choice_or(
            "tangential_spring",
            "incremental",
            &["incremental", "displacement"],
        )?;
        let mut law = HertzMindlin::new(
            ctx.elastic.effective_youngs,
            ctx.elastic.effective_shear,
            e,
            mu,
        );
        if normal == "clamped" {
            law = law.with_clamped_normal(mapping == "honour");
        }
        if cap == "spring" {
            law = law.with_friction_cap(FrictionCap::SpringOnly);
        }
        if spring == "displacement" {
            law = law.with_tangential_spring(TangentialSpring::Displacement);
        }
        Ok(law)
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn ContactLaw>, String> {
    Ok(Box::new(HertzMindlin::from_params(ctx, p)?))
}

inventory::submit! {
    ContactLawFactory {
        name: "hertz_mindlin",
        summary: "Hertz normal + Mindlin incremental tangential spring, viscous damping from e, Coulomb cap",
        build,
    }
}
