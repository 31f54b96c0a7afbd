//! Hertz–Mindlin with JKR cohesion (physics.md, "JKR cohesion"), in the form of the
//! commercial code of the study.
//!
//! The normal elastic force follows the Johnson–Kendall–Roberts curve, parametrised by the
//! contact radius a (γ: surface energy, J/m²):
//!
//! δ = a²/R* − √(4πγa/E*),   F = 4E*a³/(3R*) − 4√(πγE*) a^{3/2}  (repulsive positive).
//!
//! For a given overlap δ the law solves for a on the stable branch of the curve (the branch
//! that joins the Hertz solution as δ grows, a ≥ a_m with dδ/da = 0 at a_m³ = πγR*²/(4E*)).
//! In x = √a the equation is x⁴/R* − √(4πγ/E*) x = δ, convex and increasing on that branch,
//! so Newton's method started above the root converges monotonically; it is kept inside a
//! bracket and falls back to bisection should a step leave it. No series expansion is used,
//! so the solution holds from δ_c up to any overlap.
//!
//! Hysteresis: an untouched pair with a gap (δ < 0) feels nothing. Once the surfaces have
//! touched (δ ≥ 0, recorded as [`ContactHistory::TOUCHED`]) the pair stays attracted as it
//! separates, down to the critical overlap
//! δ_c = a_c²/R* − √(4πγa_c/E*) with a_c = [9πγR*²/(2E*) · (3/4 − 1/√2)]^{1/3};
//! beyond δ_c the contact ends: the force is zero and the history (with the flag) is reset.
//! [`ContactLaw::max_gap`] reports |δ_c| for the largest effective radius so that the
//! neighbour search keeps such pairs.
//!
//! What the curve gives, for checking: F is most attractive at a³ = 9πγR*²/(4E*), where
//! F = −3πγR* (= −(3/2)π w R* with w = 2γ the work of adhesion of two like surfaces); this is
//! the pull-off force under load control and the largest attraction met along a separation.
//! The radius a_c lies below a_m, on the unstable branch, where F(a_c) = −(3/2)πγR*; on the
//! stable branch the force at δ = δ_c is ≈ −1.83πγR*, and drops to zero past it.
//!
//! Damping, tangential force and friction are those of
//! [`HertzMindlin`](super::hertz_mindlin::HertzMindlin), evaluated at the Hertz-equivalent
//! overlap δ_H = a²/R* (computed as δ + √(4πγa/E*)): the normal stiffness is S_n = 2E*a (the
//! JKR contact stiffness; for γ = 0 it is Hertz's 2E*√(R*δ)), the tangential stiffness
//! S_t = 8G*a, and the damper scales with √(S_n m*). The adhesive term −4√(πγE*) a^{3/2} is
//! then added to the normal force. Consequences, chosen deliberately:
//! - the Coulomb cap bounds the tangential force by μ_s times the repulsive part
//!   4E*a³/(3R*) (with its damping), not by the net force, which vanishes or turns tensile
//!   while the contact still holds;
//! - `normal_force = "clamped"` clamps that repulsive part (elastic + damping) at zero; the
//!   adhesion is added after the clamp.
//!
//! With γ = 0 the law is exactly Hertz–Mindlin: δ_H = δ, no adhesive term, δ_c = 0, and the
//! results are bitwise those of `hertz_mindlin`.
//!
//! ```
//! use dibble::dem::contact::{ContactGeometry, ContactHistory, ContactLaw};
//! use dibble::dem::contact::hertz_mindlin::HertzMindlin;
//! use dibble::dem::contact::jkr::HertzMindlinJkr;
//! use dibble::dem::Vec3;
//! let (e_star, g_star, gamma) = (1.0e6, 4.0e5, 0.05);
//! let law = HertzMindlinJkr::new(HertzMindlin::new(e_star, g_star, 0.5, 0.4), e_star, gamma);
//! let mut g = ContactGeometry {
//!     normal: Vec3::Z, overlap: 0.0, effective_radius: 1e-3, effective_mass: 1e-3,
//!     lever_i: 1e-3, lever_j: 1e-3, relative_velocity: Vec3::ZERO, omega_i: Vec3::ZERO,
//!     omega_j: Vec3::ZERO, mass_i: 2e-3, mass_j: 2e-3, inertia_i: 1e-9, inertia_j: 1e-9,
//!     dt: 1e-6,
//! };
//! let mut history = ContactHistory::default();
//! // Touching surfaces attract: at δ = 0 the JKR force is −(8/3)πγR*, pulling i towards j.
//! let f = law.force(&g, &mut history);
//! let expected = -8.0 / 3.0 * std::f64::consts::PI * gamma * 1e-3;
//! assert!((f.normal_force / expected - 1.0).abs() < 1e-9);
//! assert!(f.force.z > 0.0);
//! // Having touched, the pair stays attracted across a small gap, and lets go past δ_c.
//! let critical = law.critical_overlap(1e-3);
//! g.overlap = 0.5 * critical;
//! assert!(law.force(&g, &mut history).normal_force < 0.0);
//! g.overlap = 1.01 * critical;
//! assert!(!law.force(&g, &mut history).active);
//! assert_eq!(history, ContactHistory::default());
//! ```

use super::hertz_mindlin::HertzMindlin;
use super::{
    ContactForce, ContactGeometry, ContactHistory, ContactLaw, ContactLawFactory, LawContext,
    ParamReader,
};
use std::f64::consts::PI;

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
        let mut contact = self.hertz.force(&hertz_geometry, history);
        if !contact.active {
            return contact;
        }
        if self.adhesion_coefficient > 0.0 {
            let adhesion = self.adhesion_coefficient * a * a.sqrt();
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

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<Box<dyn ContactLaw>, String> {
    let hertz = HertzMindlin::from_params(ctx, p)?;
    let gamma = p.number_in("surface_energy", 0.0, false, f64::INFINITY)?;
    let e_star = ctx.elastic.effective_youngs;
    Ok(Box::new(HertzMindlinJkr::new(hertz, e_star, gamma)))
}

inventory::submit! {
    ContactLawFactory {
        name: "hertz_mindlin_jkr",
        summary: "Hertz-Mindlin with JKR cohesion (surface_energy, J/m²): attraction after touching, down to the critical gap",
        build,
    }
}
