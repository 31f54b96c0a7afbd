//! The contact law composed of one sub-model per role: a normal curve, an adhesion, a damping
//! and a tangential spring (see the [module notes](super) for the roles).
//!
//! One evaluation, for a contact at geometric overlap δ:
//! 1. the adhesion engages or not ([`Adhesion::engage`]); not engaged, the contact has ended:
//!    no force, and its history is forgotten;
//! 2. the normal curve gives its state at the overlap the adhesion handed over
//!    ([`NormalCurve::state`]): apart (the contact ends as in 1), parted (no repulsion and no
//!    tangential spring, the indentation kept; the adhesion's attraction alone, if any), or
//!    pressed, with an elastic force and a contact radius a;
//! 3. pressed, the damping gives the normal force from the elastic one with q = √(a m*)
//!    ([`Damping::normal_force`]; a damping that depends on the impact speed reads the
//!    approach speed of the contact's first pressed step, recorded then), the tangential
//!    spring its force with the tangential damper, capped by that normal force; the contact
//!    is marked touched;
//! 4. the adhesion's attraction is subtracted from the normal force.
//!
//! The roles are enums over the built-in sub-models, and [`Composed`] itself evaluates
//! through the roles' trait objects. [`Composed::into_law`], which the model loader calls,
//! compiles every combination of built-in sub-models into a law of its own (their concrete
//! types in one straight-line evaluation, as a law written in one piece): a contact then costs
//! the world's one indirect call and nothing per role. Both run the same code, so they agree
//! bit for bit.
//!
//! ```
//! use dibble::dem::contact::normal::plastic::Plastic;
//! use dibble::dem::contact::adhesion::jkr::Jkr;
//! use dibble::dem::contact::{Composed, ContactLaw};
//! let (e_star, g_star) = (1.0e6, 4.0e5);
//! let hertz = Composed::hertz_mindlin(e_star, g_star, 0.5, 0.4);
//! assert_eq!(hertz.name(), "hertz_mindlin");
//! let plastic = hertz.clone().with_normal(Plastic::new(e_star, 2.0e5));
//! assert_eq!(plastic.name(), "hertz_mindlin_plastic");
//! let both = plastic.with_adhesion(Jkr::new(e_star, 0.1));
//! assert_eq!(both.name(), "composed");
//! assert_eq!(
//!     both.roles(),
//!     [("normal", "plastic"), ("adhesion", "jkr"), ("damping", "viscoelastic"), ("tangential", "mindlin")]
//! );
//! ```

use super::adhesion::none::NoAdhesion;
use super::adhesion::{Adhesion, AdhesionModel};
use super::damping::viscoelastic::Viscoelastic;
use super::damping::{Damping, DampingModel};
use super::normal::hertz::Hertz;
use super::normal::{NormalCurve, NormalModel, NormalState};
use super::registry::preset_of;
use super::tangential::mindlin::Mindlin;
use super::tangential::{Tangential, TangentialModel};
use super::{ContactForce, ContactGeometry, ContactHistory, ContactLaw, Vec3};
use std::sync::Arc;

/// A contact law made of one sub-model per role.
#[derive(Clone, Debug)]
pub struct Composed {
    name: &'static str,
    normal: NormalModel,
    adhesion: AdhesionModel,
    damping: DampingModel,
    tangential: TangentialModel,
}

impl Composed {
    /// The law of these four sub-models. Its name is the preset's that makes the same choice
    /// (`hertz_mindlin_jkr`, …), or "composed".
    pub fn new(
        normal: impl Into<NormalModel>,
        adhesion: impl Into<AdhesionModel>,
        damping: impl Into<DampingModel>,
        tangential: impl Into<TangentialModel>,
    ) -> Self {
        let mut law = Self {
            name: "composed",
            normal: normal.into(),
            adhesion: adhesion.into(),
            damping: damping.into(),
            tangential: tangential.into(),
        };
        law.rename();
        law
    }

    /// Hertz–Mindlin (the `hertz_mindlin` preset): the Hertz curve, no adhesion, the
    /// viscoelastic dampers for restitution e with the normal force free, and Mindlin's
    /// incremental spring under the strict Coulomb cap μ_s, for effective moduli E* and G*.
    pub fn hertz_mindlin(
        effective_youngs: f64,
        effective_shear: f64,
        restitution: f64,
        static_friction: f64,
    ) -> Self {
        Self::new(
            Hertz::new(effective_youngs),
            NoAdhesion,
            Viscoelastic::new(effective_youngs, effective_shear, restitution),
            Mindlin::new(effective_shear, static_friction),
        )
    }

    /// The same law with another normal curve.
    pub fn with_normal(mut self, normal: impl Into<NormalModel>) -> Self {
        self.normal = normal.into();
        self.rename();
        self
    }

    /// The same law with another adhesion.
    pub fn with_adhesion(mut self, adhesion: impl Into<AdhesionModel>) -> Self {
        self.adhesion = adhesion.into();
        self.rename();
        self
    }

    /// The same law with another damping.
    pub fn with_damping(mut self, damping: impl Into<DampingModel>) -> Self {
        self.damping = damping.into();
        self.rename();
        self
    }

    /// The same law with another tangential spring.
    pub fn with_tangential(mut self, tangential: impl Into<TangentialModel>) -> Self {
        self.tangential = tangential.into();
        self.rename();
        self
    }

    fn rename(&mut self) {
        self.name = preset_of(
            self.normal.name(),
            self.adhesion.name(),
            self.damping.name(),
            self.tangential.name(),
        )
        .unwrap_or("composed");
    }

    /// The normal curve.
    pub fn normal(&self) -> &NormalModel {
        &self.normal
    }

    /// The adhesion.
    pub fn adhesion(&self) -> &AdhesionModel {
        &self.adhesion
    }

    /// The damping.
    pub fn damping(&self) -> &DampingModel {
        &self.damping
    }

    /// The tangential spring.
    pub fn tangential(&self) -> &TangentialModel {
        &self.tangential
    }

    /// The model-file key and sub-model name of each role.
    pub fn roles(&self) -> [(&'static str, &'static str); 4] {
        [
            ("normal", self.normal.name()),
            ("adhesion", self.adhesion.name()),
            ("damping", self.damping.name()),
            ("tangential", self.tangential.name()),
        ]
    }
}

/// One evaluation with the four sub-models as given: concrete types for the combinations of
/// built-in sub-models (each its own straight-line copy), trait objects otherwise.
#[inline(always)]
fn evaluate<A, N, D, T>(
    adhesion: &A,
    normal: &N,
    damping: &D,
    tangential: &T,
    g: &ContactGeometry,
    history: &mut ContactHistory,
) -> ContactForce
where
    A: Adhesion + ?Sized,
    N: NormalCurve + ?Sized,
    D: Damping + ?Sized,
    T: Tangential + ?Sized,
{
    let Some(engaged) = adhesion.engage(g.overlap, g.effective_radius, history) else {
        *history = ContactHistory::default();
        return ContactForce::default();
    };
    match normal.state(engaged.overlap, g.effective_radius, history) {
        NormalState::Apart => {
            *history = ContactHistory::default();
            ContactForce::default()
        }
        NormalState::Parted => {
            history.tangential = Vec3::ZERO;
            history.rolling = Vec3::ZERO;
            history.flags |= ContactHistory::TOUCHED;
            if !adhesion.attracts() {
                return ContactForce::default();
            }
            let attraction = adhesion.attraction(&engaged);
            ContactForce {
                force: g.normal * attraction,
                normal_force: -attraction,
                tangential_stiffness: 0.0,
                active: true,
            }
        }
        NormalState::Pressed {
            elastic,
            contact_radius,
        } => {
            // The damping and the tangential spring of a pressed contact.
            let n = g.normal;
            let q = (contact_radius * g.effective_mass).sqrt();
            let approach = g.relative_velocity.dot(n);
            let impact_speed = if damping.uses_impact_speed() {
                if history.flags & ContactHistory::IMPACT_RECORDED == 0 {
                    history.impact_speed = approach.max(0.0) as f32;
                    history.flags |= ContactHistory::IMPACT_RECORDED;
                }
                f64::from(history.impact_speed)
            } else {
                0.0
            };
            let fnorm = damping.normal_force(elastic, q, approach, impact_speed);
            let factor = damping.tangential_factor(q, impact_speed);
            let attraction = if adhesion.attracts() {
                adhesion.attraction(&engaged)
            } else {
                0.0
            };
            let support = if adhesion.attracts() {
                adhesion.pull_off(g.effective_radius) - attraction
            } else {
                0.0
            };
            let (ft, st) = tangential.force(g, contact_radius, factor, fnorm, support, history);
            history.flags |= ContactHistory::TOUCHED;
            let mut contact = ContactForce {
                force: ft - n * fnorm,
                normal_force: fnorm,
                tangential_stiffness: st,
                active: true,
            };
            if adhesion.attracts() {
                contact.normal_force -= attraction;
                // The force on i is −n F_n: attraction pulls i along n.
                contact.force += n * attraction;
            }
            contact
        }
    }
}

impl ContactLaw for Composed {
    fn name(&self) -> &'static str {
        self.name
    }

    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        evaluate(
            self.adhesion.get(),
            self.normal.get(),
            self.damping.get(),
            self.tangential.get(),
            g,
            history,
        )
    }

    fn max_gap(&self, max_radius: f64) -> f64 {
        self.adhesion.max_gap(max_radius)
    }

    fn restitution(&self) -> Option<f64> {
        self.damping.restitution()
    }

    fn adhesion_energy_bound(&self, max_radius: f64) -> f64 {
        self.adhesion.energy_bound(&self.normal, max_radius)
    }

    fn stiffening(&self) -> f64 {
        self.normal.get().unloading_stiffening()
    }
}

impl Composed {
    /// The law for the world's interaction table: a combination of built-in sub-models with
    /// their concrete types compiled into its evaluation (no dispatch per role), any other
    /// combination as it is (through the roles' trait objects). Both evaluate the same code.
    pub fn into_law(self) -> Arc<dyn ContactLaw> {
        use AdhesionModel as A;
        use DampingModel as D;
        use NormalModel as N;
        use TangentialModel as T;
        fn compiled<A, N, D, T>(parts: (&A, &N, &D, &T), law: &Composed) -> Arc<dyn ContactLaw>
        where
            A: Adhesion + Clone + 'static,
            N: NormalCurve + Clone + 'static,
            D: Damping + Clone + 'static,
            T: Tangential + Clone + 'static,
        {
            let (a, n, d, t) = parts;
            Arc::new(Compiled {
                parts: (a.clone(), n.clone(), d.clone(), t.clone()),
                law: law.clone(),
            })
        }
        match (
            &self.adhesion,
            &self.normal,
            &self.damping,
            &self.tangential,
        ) {
            (A::None(a), N::Hertz(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            (A::None(a), N::Plastic(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            (A::None(a), N::Hysteretic(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            (A::Jkr(a), N::Hertz(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            (A::Jkr(a), N::Plastic(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            (A::Jkr(a), N::Hysteretic(n), D::Viscoelastic(d), T::Mindlin(t)) => {
                compiled((a, n, d, t), &self)
            }
            _ => Arc::new(self),
        }
    }
}

/// A [`Composed`] law whose sub-models' concrete types are compiled into its evaluation.
#[derive(Debug)]
struct Compiled<A, N, D, T> {
    parts: (A, N, D, T),
    /// The same law by role: its name, range, restitution and energy bound.
    law: Composed,
}

impl<A, N, D, T> ContactLaw for Compiled<A, N, D, T>
where
    A: Adhesion,
    N: NormalCurve,
    D: Damping,
    T: Tangential,
{
    fn name(&self) -> &'static str {
        self.law.name()
    }

    #[inline]
    fn force(&self, g: &ContactGeometry, history: &mut ContactHistory) -> ContactForce {
        let (a, n, d, t) = &self.parts;
        evaluate(a, n, d, t, g, history)
    }

    fn max_gap(&self, max_radius: f64) -> f64 {
        self.law.max_gap(max_radius)
    }

    fn restitution(&self) -> Option<f64> {
        self.law.restitution()
    }

    fn adhesion_energy_bound(&self, max_radius: f64) -> f64 {
        self.law.adhesion_energy_bound(max_radius)
    }

    fn stiffening(&self) -> f64 {
        self.law.stiffening()
    }
}
