//! The contact laws `hertz_mindlin`, `hertz_mindlin_jkr`, `hertz_mindlin_plastic` and
//! `hertz_mindlin_hysteretic` written in one piece each, JKR and the plastic curves wrapping
//! Hertz–Mindlin: the reference that the presets of the composed law are held to, bit for
//! bit.
#![allow(dead_code)]

use dibble::dem::contact::restitution::beta_for;
use dibble::dem::contact::{
    rotate_onto_plane, ContactForce, ContactGeometry, ContactHistory, ContactLaw,
};
use dibble::dem::Vec3;
use std::f64::consts::PI;

// ---- hertz_mindlin ----
/// How the Coulomb cap bounds the tangential force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrictionCap {
    /// |spring + damping| ≤ μ_s max(F_n, 0).
    Compressive,
    /// |spring + damping| ≤ μ_s max(F_n + adhesive support, 0).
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
            damping_factor: damping_factor(beta_for(restitution, false, true)),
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
        self.damping_factor = damping_factor(beta_for(self.restitution, true, honour_restitution));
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

    /// Tangential force on i for a repulsive normal force `normal_force` and what an
    /// adhesion adds to the friction load (`support`: pull-off less attraction), updating the
    /// spring; `sqrt_rd` is √(R*δ) (or the contact radius a), `q` is √(sqrt_rd · m*).
    #[inline]
    pub fn tangential(
        &self,
        g: &ContactGeometry,
        sqrt_rd: f64,
        q: f64,
        normal_force: f64,
        support: f64,
        history: &mut ContactHistory,
    ) -> (Vec3, f64) {
        let n = g.normal;
        let vt = g.relative_velocity - n * g.relative_velocity.dot(n);
        let st = 8.0 * self.effective_shear * sqrt_rd;
        let damping = vt * (-self.damping_factor * self.sqrt_8g * q);
        let load = match self.cap {
            FrictionCap::Compressive => normal_force.max(0.0),
            FrictionCap::FromPullOff => (normal_force + support).max(0.0),
            FrictionCap::Strict | FrictionCap::SpringOnly => normal_force.abs(),
        };
        let cap = self.static_friction * load;
        let cap2 = cap * cap;
        // `spring` is the spring force on i; `scale_history` maps a change of it back to the
        // stored quantity (the force itself, or the displacement ξ = −F/S_t).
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
        self.damped_with_support(g, elastic, contact_radius, 0.0, history)
    }

    /// [`HertzMindlin::damped`] with what an adhesion adds to the friction load (`support`).
    #[inline]
    pub fn damped_with_support(
        &self,
        g: &ContactGeometry,
        elastic: f64,
        contact_radius: f64,
        support: f64,
        history: &mut ContactHistory,
    ) -> ContactForce {
        let n = g.normal;
        let q = (contact_radius * g.effective_mass).sqrt();
        let approach = g.relative_velocity.dot(n);
        let mut fnorm = elastic + self.damping_factor * self.sqrt_2e * q * approach;
        if self.clamp_tensile && fnorm < 0.0 {
            fnorm = 0.0;
        }
        let (ft, st) = self.tangential(g, contact_radius, q, fnorm, support, history);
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
            history.tangential = Vec3::ZERO;
            history.rolling = Vec3::ZERO;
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

// ---- jkr ----
/// Hertz–Mindlin with JKR cohesion between one pair of materials.
#[derive(Clone, Debug)]
pub struct HertzMindlinJkr {
    hertz: HertzMindlin,
    effective_youngs: f64,
    surface_energy: f64,
    /// √(4πγ/E*): δ = a²/R* − this · √a.
    gap_coefficient: f64,
    /// 4√(πγE*): the adhesive force is this · a^{3/2}.
    adhesion_coefficient: f64,
}

impl HertzMindlinJkr {
    /// JKR cohesion of surface energy γ (J/m², ≥ 0) on top of `hertz`, whose effective
    /// Young's modulus is `effective_youngs`.
    pub fn new(hertz: HertzMindlin, effective_youngs: f64, surface_energy: f64) -> Self {
        Self {
            hertz,
            effective_youngs,
            surface_energy,
            gap_coefficient: (4.0 * PI * surface_energy / effective_youngs).sqrt(),
            adhesion_coefficient: 4.0 * (PI * surface_energy * effective_youngs).sqrt(),
        }
    }

    /// The surface energy γ, J/m².
    pub fn surface_energy(&self) -> f64 {
        self.surface_energy
    }

    /// Contact radius a_c = [9πγR*²/(2E*) · (3/4 − 1/√2)]^{1/3} at which the contact ends.
    pub fn critical_contact_radius(&self, effective_radius: f64) -> f64 {
        (9.0 * PI * self.surface_energy * effective_radius * effective_radius
            / (2.0 * self.effective_youngs)
            * (0.75 - std::f64::consts::FRAC_1_SQRT_2))
            .cbrt()
    }

    /// Overlap δ(a) = a²/R* − √(4πγa/E*) for contact radius a.
    pub fn overlap_at(&self, contact_radius: f64, effective_radius: f64) -> f64 {
        contact_radius * contact_radius / effective_radius
            - self.gap_coefficient * contact_radius.sqrt()
    }

    /// Elastic JKR force F(a) = 4E*a³/(3R*) − 4√(πγE*) a^{3/2}, repulsive positive.
    pub fn force_at(&self, contact_radius: f64, effective_radius: f64) -> f64 {
        4.0 * self.effective_youngs * contact_radius.powi(3) / (3.0 * effective_radius)
            - self.adhesion_coefficient * contact_radius.powf(1.5)
    }

    /// Critical overlap δ_c ≤ 0: a touched pair lets go once δ < δ_c.
    pub fn critical_overlap(&self, effective_radius: f64) -> f64 {
        let a_c = self.critical_contact_radius(effective_radius);
        self.overlap_at(a_c, effective_radius).min(0.0)
    }

    /// Contact radius a on the stable branch of the JKR curve for overlap δ ≥ δ_c.
    pub fn contact_radius(&self, overlap: f64, effective_radius: f64) -> f64 {
        let r = effective_radius;
        let c = self.gap_coefficient;
        if c == 0.0 {
            // Hertz: a = √(R*δ) in closed form.
            return (r * overlap.max(0.0)).sqrt();
        }
        // Solve h(x) = x⁴/R* − c x − δ = 0 for x = √a ≥ x_m, where h'(x_m) = 0.
        let h = |x: f64| x * x * x * x / r - c * x - overlap;
        let slope = |x: f64| 4.0 * x * x * x / r - c;
        let x_min = (0.25 * r * c).cbrt();
        // Above the root: x⁴/(2R*) ≥ max(δ, 0) and x⁴/(2R*) ≥ c x together give h(x) ≥ 0.
        let mut upper = (2.0 * r * overlap.max(0.0))
            .sqrt()
            .sqrt()
            .max((2.0 * r * c).cbrt());
        let mut lower = x_min;
        let mut x = upper;
        for _ in 0..200 {
            let hx = h(x);
            if hx > 0.0 {
                upper = x;
            } else {
                lower = x;
            }
            let newton = x - hx / slope(x);
            // Converged once a Newton step no longer moves x beyond rounding.
            if (newton - x).abs() <= 2.0 * f64::EPSILON * x {
                x = newton;
                break;
            }
            x = if newton > lower && newton < upper {
                newton
            } else {
                0.5 * (lower + upper)
            };
        }
        x * x
    }
}

impl ContactLaw for HertzMindlinJkr {
    fn name(&self) -> &'static str {
        "hertz_mindlin_jkr"
    }

    #[inline]
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        let overlap = g.overlap;
        let touched = overlap >= 0.0 || history.flags & ContactHistory::TOUCHED != 0;
        if !touched || overlap < self.critical_overlap(g.effective_radius) {
            *history = ContactHistory::default();
            return ContactForce::default();
        }
        history.flags |= ContactHistory::TOUCHED;
        let a = self.contact_radius(overlap, g.effective_radius);
        // δ_H = a²/R*, written so that γ = 0 gives δ_H = δ exactly.
        let mut hertz_geometry = *g;
        hertz_geometry.overlap = overlap + self.gap_coefficient * a.sqrt();
        // The friction load counts from the pull-off 3πγR*, less the attraction.
        let adhesion = self.adhesion_coefficient * a * a.sqrt();
        let support = if self.adhesion_coefficient > 0.0 {
            3.0 * PI * self.surface_energy * g.effective_radius - adhesion
        } else {
            0.0
        };
        let mut contact = if hertz_geometry.overlap <= 0.0 {
            *history = ContactHistory::default();
            ContactForce::default()
        } else {
            let sqrt_rd = (g.effective_radius * hertz_geometry.overlap).sqrt();
            let (elastic, _) = self
                .hertz
                .elastic(hertz_geometry.overlap, g.effective_radius);
            self.hertz
                .damped_with_support(&hertz_geometry, elastic, sqrt_rd, support, history)
        };
        if !contact.active {
            return contact;
        }
        if self.adhesion_coefficient > 0.0 {
            contact.normal_force -= adhesion;
            // The force on i is −n F_n: attraction pulls i along n.
            contact.force += g.normal * adhesion;
        }
        contact
    }

    fn max_gap(&self, max_radius: f64) -> f64 {
        -self.critical_overlap(max_radius)
    }

    /// The most attractive force 3πγR* acting over the whole attractive range, from the
    /// critical overlap δ_c up to the zero-force overlap δ₀ = a₀²/(3R*), with R* the largest
    /// radius (a wall contact): more than any contact can take from adhesion.
    fn adhesion_energy_bound(&self, max_radius: f64) -> f64 {
        let r = max_radius;
        let a0 = (1.5 * r * self.gap_coefficient).powf(2.0 / 3.0);
        let zero_force_overlap = a0 * a0 / (3.0 * r);
        3.0 * PI * self.surface_energy * r * (zero_force_overlap - self.critical_overlap(r))
    }

    fn restitution(&self) -> Option<f64> {
        self.hertz.restitution()
    }
}

// ---- elasto_plastic ----
/// Hertz–Mindlin whose normal contact yields at a mean pressure p_y.
#[derive(Clone, Debug)]
pub struct ElastoPlastic {
    hertz: HertzMindlin,
    effective_youngs: f64,
    yield_pressure: f64,
}

impl ElastoPlastic {
    /// The law `hertz` (damping, tangential spring, friction) with its elastic normal curve
    /// yielding at the mean contact pressure `yield_pressure` (Pa; infinite: never).
    pub fn new(hertz: HertzMindlin, effective_youngs: f64, yield_pressure: f64) -> Self {
        Self {
            hertz,
            effective_youngs,
            yield_pressure,
        }
    }

    /// δ_y = R* (π p_y / 2E*)², the overlap at which a contact of effective radius `r` yields.
    pub fn yield_overlap(&self, r: f64) -> f64 {
        let k = PI * self.yield_pressure / (2.0 * self.effective_youngs);
        r * k * k
    }

    fn hertz_force(&self, overlap: f64, r: f64) -> f64 {
        4.0 / 3.0 * self.effective_youngs * (r * overlap).sqrt() * overlap
    }

    /// Force on the loading curve at overlap δ (Hertz up to δ_y, linear beyond).
    fn loading_force(&self, overlap: f64, r: f64) -> f64 {
        let dy = self.yield_overlap(r);
        if overlap <= dy {
            self.hertz_force(overlap, r)
        } else {
            self.hertz_force(dy, r) + PI * self.yield_pressure * r * (overlap - dy)
        }
    }

    /// The unloading curve's radius R_p and plastic overlap δ_p after loading to `max_overlap`
    /// (beyond yield).
    fn unloading_curve(&self, max_overlap: f64, r: f64) -> (f64, f64) {
        let e = self.effective_youngs;
        let f_max = self.loading_force(max_overlap, r);
        let f_y = self.hertz_force(self.yield_overlap(r), r);
        let rp = 4.0 * e / (3.0 * f_max)
            * ((2.0 * f_max + f_y) / (2.0 * PI * self.yield_pressure)).powf(1.5);
        let dp = max_overlap - (3.0 * f_max / (4.0 * e * rp.sqrt())).powf(2.0 / 3.0);
        (rp, dp)
    }

    /// δ_p: the overlap at which a contact loaded to `max_overlap` stops pushing (0 while it
    /// has not yielded).
    pub fn plastic_overlap(&self, max_overlap: f64, r: f64) -> f64 {
        if max_overlap <= self.yield_overlap(r) {
            0.0
        } else {
            self.unloading_curve(max_overlap, r).1.max(0.0)
        }
    }

    /// Elastic normal force (repulsive positive) and contact radius at overlap δ for a contact
    /// whose largest overlap so far is `max_overlap` (≥ δ).
    pub fn elastic_force(&self, overlap: f64, max_overlap: f64, r: f64) -> (f64, f64) {
        if max_overlap <= self.yield_overlap(r) {
            let sqrt_rd = (r * overlap).sqrt();
            return (
                2.0 / 3.0 * (2.0 * self.effective_youngs * sqrt_rd) * overlap,
                sqrt_rd,
            );
        }
        let (rp, dp) = self.unloading_curve(max_overlap, r);
        let h = overlap - dp;
        if h <= 0.0 {
            return (0.0, 0.0);
        }
        let a = (rp * h).sqrt();
        if overlap >= max_overlap {
            // On the loading curve itself; equal to the unloading curve there.
            (self.loading_force(overlap, r), a)
        } else {
            (4.0 / 3.0 * self.effective_youngs * a * h, a)
        }
    }
}

impl ContactLaw for ElastoPlastic {
    fn name(&self) -> &'static str {
        "hertz_mindlin_plastic"
    }

    #[inline]
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        if !self.yield_pressure.is_finite() {
            return self.hertz.force(g, history);
        }
        self.hertz
            .with_largest_overlap(g, history, |d, d_max, r| self.elastic_force(d, d_max, r))
    }

    fn restitution(&self) -> Option<f64> {
        self.hertz.restitution()
    }
}

// ---- hysteretic ----
/// Hertz–Mindlin whose normal contact unloads along a stiffer curve, keeping the plastic
/// fraction λ of the largest overlap.
#[derive(Clone, Debug)]
pub struct Hysteretic {
    hertz: HertzMindlin,
    effective_youngs: f64,
    /// λ = 1 − e_p².
    plastic_fraction: f64,
    /// 1 / (1 − λ)³, the unloading curve's radius over R*.
    unloading_radius_ratio: f64,
}

impl Hysteretic {
    /// The law `hertz` (damping, tangential spring, friction) with its normal curve unloading
    /// so that a load cycle returns the fraction `plastic_restitution`² of its work.
    ///
    /// # Panics
    /// If `plastic_restitution` is not in (0, 1].
    pub fn new(hertz: HertzMindlin, effective_youngs: f64, plastic_restitution: f64) -> Self {
        assert!(
            plastic_restitution > 0.0 && plastic_restitution <= 1.0,
            "plastic restitution must be in (0, 1], found {plastic_restitution}"
        );
        let plastic_fraction = 1.0 - plastic_restitution * plastic_restitution;
        Self {
            hertz,
            effective_youngs,
            plastic_fraction,
            unloading_radius_ratio: (1.0 - plastic_fraction).powi(-3),
        }
    }

    /// λ, the fraction of the largest overlap that stays as a permanent indentation.
    pub fn plastic_fraction(&self) -> f64 {
        self.plastic_fraction
    }

    /// Elastic normal force (repulsive positive) and contact radius at overlap δ for a contact
    /// of effective radius `r` whose largest overlap so far is `max_overlap` (≥ δ).
    pub fn elastic_force(&self, overlap: f64, max_overlap: f64, r: f64) -> (f64, f64) {
        if overlap >= max_overlap {
            let a = (r * overlap).sqrt();
            return (4.0 / 3.0 * self.effective_youngs * a * overlap, a);
        }
        let h = overlap - self.plastic_fraction * max_overlap;
        if h <= 0.0 {
            return (0.0, 0.0);
        }
        let a = (r * self.unloading_radius_ratio * h).sqrt();
        (4.0 / 3.0 * self.effective_youngs * a * h, a)
    }
}

impl ContactLaw for Hysteretic {
    fn name(&self) -> &'static str {
        "hertz_mindlin_hysteretic"
    }

    #[inline]
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        if self.plastic_fraction == 0.0 {
            return self.hertz.force(g, history);
        }
        self.hertz
            .with_largest_overlap(g, history, |d, d_max, r| self.elastic_force(d, d_max, r))
    }

    fn restitution(&self) -> Option<f64> {
        self.hertz.restitution()
    }
}
