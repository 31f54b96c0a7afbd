//! The Mindlin (no slip) tangential spring with a Coulomb cap, `tangential = "mindlin"` (the
//! default), in the form of the commercial code of the study (Mindlin 1949): stiffness
//! S_t = 8G*a at the normal curve's contact radius a, the spring force updated incrementally
//! (ΔF_t = −S_t v_t Δt, rotated onto the current tangent plane), the damping role's
//! tangential damper, and friction `static_friction` = μ_s.
//!
//! Two choices are explicit parameters because they change results:
//! - `tangential_spring = "incremental" | "displacement"`: what the history stores, the
//!   spring force (default) or LIGGGHTS' tangential displacement ξ with F_t = −S_t(δ) ξ.
//! - `friction_cap = "strict" | "compressive" | "commercial" | "spring"`: what bounds
//!   spring + damping. "strict" (default) is μ_s |F_n|: the damper's pull late in an impact
//!   (F_n < 0) counts as load, so an oblique impact's tangential impulse can exceed μ_s times
//!   its normal impulse (0.416 of the compressive impulse at μ_s 0.4, 80°).
//!   "compressive" is μ_s times the compressive normal load,
//!   max(F_n, 0): late in an impact the normal damper can outweigh the elastic force and pull
//!   (F_n < 0), and a contact that pulls carries no friction, so an oblique impact's
//!   tangential impulse stays within μ_s of its compressive normal impulse. "commercial" is
//!   the same where no adhesion attracts; with one it counts the load from the adhesion's
//!   pull-off, as the commercial code of the study does with JKR: μ_s max(F_n − F_att + F_po,
//!   0), F_att the attraction and F_po = 3πγR* (the code's 2 F_pullout), so an adhesive
//!   contact holds friction until it is pulled to its pull-off. Neither is the default yet:
//!   every shipped result would move with it, and under either the calibration suite's
//!   diagnosis of synthetic data with a hidden plastic soil surface (a yield of the pot–soil
//!   contact) ranks another effect first: hysteretic contact (the other plastic pot–soil
//!   contact) under "compressive", moisture under "commercial" (an adhesion change then also
//!   changes friction).
//!   "spring" is LIGGGHTS' rule: the spring alone is compared with μ_s |F_n|; when it slides
//!   the force is the capped spring, when it sticks the damping is added on top, so a
//!   sticking contact can carry more than μ_s times the normal force.
//!
//! F_n is the repulsive normal force of the contact (elastic + damping, after any clamp),
//! without an adhesion's attraction.
//!
//! ```
//! use dibble::dem::contact::{Composed, ContactGeometry, ContactHistory, ContactLaw};
//! use dibble::dem::Vec3;
//! let law = Composed::hertz_mindlin(1.0e6, 4.0e5, 0.5, 0.4);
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
//! // Sliding along x: the Mindlin spring resists, within μ_s of the normal force.
//! let mut sliding = g;
//! sliding.relative_velocity = Vec3::new(1.0, 0.0, 0.0);
//! let f = law.force(&sliding, &mut ContactHistory::default());
//! assert!(f.force.x < 0.0 && -f.force.x <= 0.4 * f.normal_force * (1.0 + 1e-12));
//! ```

use super::{Tangential, TangentialModel};
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{
    rotate_onto_plane, ContactGeometry, ContactHistory, LawContext, ParamReader, Vec3,
};

/// How the Coulomb cap bounds the tangential force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrictionCap {
    /// |spring + damping| ≤ μ_s max(F_n, 0).
    Compressive,
    /// |spring + damping| ≤ μ_s max(F_n + adhesive support, 0): counted from the pull-off.
    FromPullOff,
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

/// Mindlin's tangential spring with a Coulomb cap, for one pair of materials.
#[derive(Clone, Debug, PartialEq)]
pub struct Mindlin {
    effective_shear: f64,
    static_friction: f64,
    cap: FrictionCap,
    spring: TangentialSpring,
}

impl Mindlin {
    /// The spring for effective shear modulus G* (Pa) and static friction μ_s, incremental
    /// with the strict cap.
    pub fn new(effective_shear: f64, static_friction: f64) -> Self {
        Self {
            effective_shear,
            static_friction,
            cap: FrictionCap::Strict,
            spring: TangentialSpring::Incremental,
        }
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

    /// The static friction μ_s.
    pub fn static_friction(&self) -> f64 {
        self.static_friction
    }
}

impl Tangential for Mindlin {
    fn name(&self) -> &'static str {
        "mindlin"
    }

    #[inline(always)]
    fn force(
        &self,
        g: &ContactGeometry,
        contact_radius: f64,
        damping_factor: f64,
        normal_force: f64,
        adhesive_support: f64,
        history: &mut ContactHistory,
    ) -> (Vec3, f64) {
        let n = g.normal;
        let vt = g.relative_velocity - n * g.relative_velocity.dot(n);
        let st = 8.0 * self.effective_shear * contact_radius;
        let damping = vt * damping_factor;
        let load = match self.cap {
            FrictionCap::Compressive => normal_force.max(0.0),
            FrictionCap::FromPullOff => (normal_force + adhesive_support).max(0.0),
            FrictionCap::Strict | FrictionCap::SpringOnly => normal_force.abs(),
        };
        let cap = self.static_friction * load;
        let cap2 = cap * cap;
        // `spring` is the spring force on i; `displacement`, in the displacement form, the
        // stored ξ (F = −S_t ξ) that a cap rescales with it.
        let (mut spring, displacement) = match self.spring {
            TangentialSpring::Incremental => (
                rotate_onto_plane(history.tangential, n) - vt * (st * g.dt),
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
            FrictionCap::Compressive | FrictionCap::FromPullOff | FrictionCap::Strict => {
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
            Some(_) => Vec3::ZERO,
        };
        (ft, st)
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<TangentialModel, String> {
    let mu = p.number_in("static_friction", 0.0, false, f64::INFINITY)?;
    let cap = p.choice_or(
        "friction_cap",
        "strict",
        &["strict", "compressive", "commercial", "spring"],
    )?;
    let spring = p.choice_or(
        "tangential_spring",
        "incremental",
        &["incremental", "displacement"],
    )?;
    let mut tangential = Mindlin::new(ctx.elastic.effective_shear, mu);
    match cap {
        "spring" => tangential = tangential.with_friction_cap(FrictionCap::SpringOnly),
        "compressive" => tangential = tangential.with_friction_cap(FrictionCap::Compressive),
        "commercial" => tangential = tangential.with_friction_cap(FrictionCap::FromPullOff),
        _ => {}
    }
    if spring == "displacement" {
        tangential = tangential.with_tangential_spring(TangentialSpring::Displacement);
    }
    Ok(tangential.into())
}

inventory::submit! {
    SubModel {
        name: "mindlin",
        summary: "Mindlin no-slip spring S_t = 8 G* a, incremental or displacement history, Coulomb cap (on the compressive load, that load counted from the pull-off, on |F_n|, or on the spring alone)",
        build: Builder::Tangential(build),
    }
}
