//! JKR adhesion (Johnson, Kendall & Roberts 1971), `adhesion = "jkr"` with `surface_energy`
//! (J/m²), in the form of the commercial code of the study. The preset
//! `law = "hertz_mindlin_jkr"` is JKR on the Hertz curve with the default damping and
//! tangential spring.
//!
//! On the Hertz curve the normal elastic force follows the Johnson–Kendall–Roberts curve,
//! parametrised by the contact radius a (γ: surface energy, J/m²):
//!
//! δ = a²/R* − √(4πγa/E*),   F = 4E*a³/(3R*) − 4√(πγE*) a^{3/2}  (repulsive positive).
//!
//! For a given overlap δ the adhesion solves for a on the stable branch of the curve (the branch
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
//! [`Adhesion::max_gap`] reports |δ_c| for the largest effective radius so that the
//! neighbour search keeps such pairs.
//!
//! What the curve gives, for checking: F is most attractive at a³ = 9πγR*²/(4E*), where
//! F = −3πγR* (= −(3/2)π w R* with w = 2γ the work of adhesion of two like surfaces); this is
//! the pull-off force under load control and the largest attraction met along a separation.
//! The radius a_c lies below a_m, on the unstable branch, where F(a_c) = −(3/2)πγR*; on the
//! stable branch the force at δ = δ_c is ≈ −1.83πγR*, and drops to zero past it.
//!
//! The normal curve, the damping, the tangential force and the friction of the other roles
//! are evaluated at the Hertz-equivalent overlap δ_H = a²/R* (computed as δ + √(4πγa/E*)):
//! on the Hertz curve the normal stiffness is S_n = 2E*a (the JKR contact stiffness; for
//! γ = 0 it is Hertz's 2E*√(R*δ)), the tangential stiffness S_t = 8G*a, and the damper scales
//! with √(S_n m*). The adhesive term −4√(πγE*) a^{3/2} is then added to the normal force.
//! Consequences, chosen deliberately:
//! - the Coulomb cap bounds the tangential force by μ_s times the repulsive part
//!   4E*a³/(3R*) (with its damping), not by the net force, which vanishes or turns tensile
//!   while the contact still holds;
//! - `normal_force = "clamped"` clamps that repulsive part (elastic + damping) at zero; the
//!   adhesion is added after the clamp.
//!
//! On a plastic curve (`normal = "plastic"` or `"hysteretic"`) the same holds with that
//! curve at δ_H: below yield the contact is JKR's, and its pull-off −3πγR*. After a yield the
//! repulsion unloads along the curve's stiffer branch and parts at its permanent
//! indentation, while the attraction goes on as a function of δ alone down to δ_c: the
//! adhesion then takes back on the way out the work it gave on the way in, plus JKR's own
//! loss over the gap. This keeps the two losses additive; it is not the adhesive–plastic
//! unloading of Thornton and Ning (1998), whose pull-off grows with the flattened radius.
//!
//! With γ = 0 the adhesion changes nothing: δ_H = δ, no adhesive term, δ_c = 0, and the
//! results are bitwise those of the normal curve without adhesion.
//!
//! ```
//! use dibble::dem::contact::{Composed, ContactGeometry, ContactHistory, ContactLaw};
//! use dibble::dem::contact::adhesion::jkr::Jkr;
//! use dibble::dem::Vec3;
//! let (e_star, g_star, gamma) = (1.0e6, 4.0e5, 0.05);
//! let jkr = Jkr::new(e_star, gamma);
//! let law = Composed::hertz_mindlin(e_star, g_star, 0.5, 0.4).with_adhesion(jkr.clone());
//! assert_eq!(law.name(), "hertz_mindlin_jkr");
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
//! let critical = jkr.critical_overlap(1e-3);
//! g.overlap = 0.5 * critical;
//! assert!(law.force(&g, &mut history).normal_force < 0.0);
//! g.overlap = 1.01 * critical;
//! assert!(!law.force(&g, &mut history).active);
//! assert_eq!(history, ContactHistory::default());
//! ```

use super::{Adhesion, AdhesionModel, Engaged};
use crate::dem::contact::normal::NormalModel;
use crate::dem::contact::registry::{Builder, SubModel};
use crate::dem::contact::{ContactHistory, LawContext, ParamReader};
use std::f64::consts::PI;

/// JKR adhesion between one pair of materials.
#[derive(Clone, Debug, PartialEq)]
pub struct Jkr {
    effective_youngs: f64,
    surface_energy: f64,
    /// √(4πγ/E*): δ = a²/R* − this · √a.
    gap_coefficient: f64,
    /// 4√(πγE*): the adhesive force is this · a^{3/2}.
    adhesion_coefficient: f64,
}

impl Jkr {
    /// JKR adhesion of surface energy γ (J/m², ≥ 0) between materials of effective Young's
    /// modulus E* (Pa).
    pub fn new(effective_youngs: f64, surface_energy: f64) -> Self {
        Self {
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

impl Jkr {
    /// The bound of [`Adhesion::energy_bound`] on the Hertz curve: the most attractive force
    /// 3πγR* acting over the whole attractive range, from the critical overlap δ_c up to the
    /// zero-force overlap δ₀ = a₀²/(3R*), with R* the largest radius (a wall contact): more
    /// than any contact can take from adhesion.
    pub fn hertz_energy_bound(&self, max_radius: f64) -> f64 {
        let r = max_radius;
        let a0 = (1.5 * r * self.gap_coefficient).powf(2.0 / 3.0);
        let zero_force_overlap = a0 * a0 / (3.0 * r);
        3.0 * PI * self.surface_energy * r * (zero_force_overlap - self.critical_overlap(r))
    }

    /// The net force on first loading at overlap δ ≥ 0 on `normal`'s loading curve.
    fn loading_force(&self, normal: &NormalModel, overlap: f64, r: f64) -> f64 {
        let a = self.contact_radius(overlap, r);
        normal.loading_force(overlap + self.gap_coefficient * a.sqrt(), r)
            - self.adhesion_coefficient * a * a.sqrt()
    }

    /// A bound on the energy adhesion can give on `normal`'s loading curve, scanned from
    /// touch (δ = 0) to where the net force turns repulsive: 1.05 × the most attractive
    /// force met × (that overlap − δ_c). The energy a contact can take is at most the area
    /// of the attractive part of its loading curve (unloading and reloading return less);
    /// the loading curves built in are single-crossing, so the scan stops at the first
    /// repulsive point.
    fn scanned_energy_bound(&self, normal: &NormalModel, r: f64) -> f64 {
        let a0 = (1.5 * r * self.gap_coefficient).powf(2.0 / 3.0);
        let step = a0 * a0 / (3.0 * r) / 200.0;
        let (mut overlap, mut most) = (0.0f64, 0.0f64);
        for _ in 0..100_000 {
            let f = self.loading_force(normal, overlap, r);
            if f >= 0.0 {
                break;
            }
            most = most.max(-f);
            overlap += step.max(0.01 * overlap);
        }
        1.05 * most * (overlap - self.critical_overlap(r))
    }
}

impl Adhesion for Jkr {
    fn name(&self) -> &'static str {
        "jkr"
    }

    #[inline(always)]
    fn engage(
        &self,
        overlap: f64,
        effective_radius: f64,
        history: &mut ContactHistory,
    ) -> Option<Engaged> {
        let touched = overlap >= 0.0 || history.flags & ContactHistory::TOUCHED != 0;
        if !touched || overlap < self.critical_overlap(effective_radius) {
            return None;
        }
        history.flags |= ContactHistory::TOUCHED;
        let a = self.contact_radius(overlap, effective_radius);
        // δ_H = a²/R*, written so that γ = 0 gives δ_H = δ exactly.
        Some(Engaged {
            overlap: overlap + self.gap_coefficient * a.sqrt(),
            contact_radius: a,
        })
    }

    #[inline(always)]
    fn attracts(&self) -> bool {
        self.adhesion_coefficient > 0.0
    }

    /// 3πγR*, JKR's pull-off under load control (what the commercial code writes
    /// 2 F_pullout, with its F_pullout = 3/2 πγR*).
    #[inline(always)]
    fn pull_off(&self, effective_radius: f64) -> f64 {
        3.0 * std::f64::consts::PI * self.surface_energy * effective_radius
    }

    #[inline(always)]
    fn attraction(&self, engaged: &Engaged) -> f64 {
        let a = engaged.contact_radius;
        self.adhesion_coefficient * a * a.sqrt()
    }

    fn max_gap(&self, max_radius: f64) -> f64 {
        -self.critical_overlap(max_radius)
    }

    /// On the Hertz curve, [`Jkr::hertz_energy_bound`]; on a curve that loads more softly
    /// (a plastic one past yield), the larger of that and a scan of its loading curve.
    fn energy_bound(&self, normal: &NormalModel, max_radius: f64) -> f64 {
        let hertz = self.hertz_energy_bound(max_radius);
        if !self.attracts() || matches!(normal, NormalModel::Hertz(_)) {
            return hertz;
        }
        hertz.max(self.scanned_energy_bound(normal, max_radius))
    }
}

fn build(ctx: &LawContext, p: &mut ParamReader) -> Result<AdhesionModel, String> {
    let gamma = p.number_in("surface_energy", 0.0, false, f64::INFINITY)?;
    Ok(Jkr::new(ctx.elastic.effective_youngs, gamma).into())
}

inventory::submit! {
    SubModel {
        name: "jkr",
        summary: "JKR adhesion (surface_energy, J/m²): attraction after touching, down to the critical gap",
        build: Builder::Adhesion(build),
    }
}
