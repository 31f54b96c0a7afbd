//! Guards that stop a run going wrong before it turns into NaNs, beside the non-finite and
//! overlap checks of [`World::step`]: particles leaving the domain, and mechanical energy
//! rising without work done on the system.
//!
//! # Energy balance
//! With gravity the only body force, the kinetic energy K plus the gravitational energy U of
//! the free particles can grow only through work W done on them by moving walls (driven
//! mechanism parts), or by releasing energy stored in contacts and bonds. Contact damping,
//! friction and breakage only dissipate; a bond formed without load gives back at most what
//! was put into it, so E = K + U ≤ E₀ + W holds for a sound run up to integration error.
//! An explicit integrator run with too large a time step, or a contact too stiff for it,
//! breaks this by orders of magnitude, which the guard reports as
//! `E − (E₀ + W) > tolerance × throughput + allowance`, where
//! - the throughput is E₀'s kinetic part, plus the most gravitational energy released so
//!   far, plus the work of the walls in absolute value, plus the weight of the assembly
//!   times its largest radius (so a run that starts at rest has a non-zero scale);
//! - the allowance adds the elastic energy stored in the overlaps at the start (Hertz's
//!   (8/15) E* √R* δ^{5/2} per contact: a packing built compressed springs apart), and what
//!   adhesion may legitimately release: each contact of a cohesive
//!   (JKR) law can gain at most its pull-off force over the overlap range of its attractive
//!   branch ([`crate::dem::contact::ContactLaw::adhesion_energy_bound`]), for at most seven
//!   contacts per particle of the smaller of the two materials involved; plus any energy the
//!   user declares as stored at the start (a pre-stressed packing).
//!
//! U is measured from the start, U = −g · Σ m (x − x₀), with Σ m x₀ kept once, so it needs
//! no per-particle reference and survives reordering. W is integrated every step by the
//! trapezoidal rule from the walls' loads: a wall moving at v and turning at ω about its
//! frame origin, loaded by force F and torque T from the particles, does work at the rate
//! −(F·v + T·ω) on them.

use super::{Instability, World};
use crate::dem::material::PairElastic;
use crate::dem::walls::{Wall, WallGeometry};
use crate::dem::Vec3;
use parry3d_f64::query::Ray;
use rayon::prelude::*;

/// An axis-aligned box the particle centres must stay in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DomainBox {
    /// Lower corner, m.
    pub min: Vec3,
    /// Upper corner, m.
    pub max: Vec3,
}

impl DomainBox {
    /// True when `p` lies inside (boundary included); false for a non-finite point.
    pub fn contains(&self, p: Vec3) -> bool {
        p.x >= self.min.x
            && p.y >= self.min.y
            && p.z >= self.min.z
            && p.x <= self.max.x
            && p.y <= self.max.y
            && p.z <= self.max.z
    }
}

/// Settings of the energy-balance guard.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyGuard {
    /// Excess energy tolerated, as a fraction of the energy throughput (see the module notes).
    pub tolerance: f64,
    /// Extra energy tolerated, J: adhesion release and energy stored at the start.
    pub allowance_j: f64,
}

/// The guards beyond the non-finite and overlap checks; all off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GuardConfig {
    /// Particle centres must stay inside this box.
    pub domain: Option<DomainBox>,
    /// The energy balance check.
    pub energy: Option<EnergyGuard>,
}

/// The energy account of a world at one instant, J.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyBalance {
    /// Kinetic energy (translation and rotation) of the free particles.
    pub kinetic: f64,
    /// Gravitational energy of the free particles, measured from the start.
    pub potential: f64,
    /// What kinetic plus gravitational energy may reach: the start plus the work of walls.
    pub budget: f64,
    /// How far beyond the budget it may go before the guard stops the run.
    pub tolerance: f64,
}

/// The running energy account of a world (part of its checkpointed state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    /// Whether the starting values below have been taken.
    pub started: bool,
    /// Kinetic energy at the start, J.
    pub initial_kinetic: f64,
    /// Σ m x of the free particles at the start, kg m.
    pub initial_moment: Vec3,
    /// Work done on the particles by moving walls since the start, J.
    pub wall_work: f64,
    /// The same with every step's contribution counted positive, J.
    pub wall_work_abs: f64,
    /// Power of the walls at the last step, W (for the trapezoidal rule).
    pub last_wall_power: f64,
    /// Most gravitational energy released at any check so far, J.
    pub released_gravity: f64,
    /// Elastic energy stored in the overlaps at the start (Hertz estimate), J.
    pub initial_elastic: f64,
}

crate::persist_fields!(EnergyLedger {
    started,
    initial_kinetic,
    initial_moment,
    wall_work,
    wall_work_abs,
    last_wall_power,
    released_gravity,
    initial_elastic,
});

impl World {
    /// Σ m x of the free particles (those not held fixed), summed in index order.
    fn mass_moment(&self) -> Vec3 {
        let p = &self.particles;
        let mut moment = Vec3::ZERO;
        for k in 0..p.len() {
            if p.inv_mass[k] != 0.0 {
                moment += p.position[k] * p.mass[k];
            }
        }
        moment
    }

    /// Power the walls deliver to the particles now, W.
    fn wall_power(&self) -> f64 {
        self.walls
            .iter()
            .map(|w| -(w.force.dot(w.linear_velocity) + w.torque.dot(w.angular_velocity)))
            .sum()
    }

    /// Hertz elastic energy (8/15) E* √R* δ^{5/2} summed over the overlapping pairs of the
    /// neighbour list and the wall candidates, J: what a packing that starts compressed can
    /// give back as motion.
    fn elastic_energy_estimate(&self) -> f64 {
        let p = &self.particles;
        let m = &self.materials;
        let hertz = |a: u16, b: u16, r_eff: f64, overlap: f64| {
            if overlap <= 0.0 {
                return 0.0;
            }
            let e = PairElastic::of(m.material(a), m.material(b)).effective_youngs;
            8.0 / 15.0 * e * r_eff.sqrt() * overlap.powf(2.5)
        };
        let pairs: f64 = self
            .neighbours
            .pairs
            .iter()
            .map(|&[i, j]| {
                let (i, j) = (i as usize, j as usize);
                let (ri, rj) = (p.radius[i], p.radius[j]);
                let overlap = ri + rj - (p.position[j] - p.position[i]).length();
                hertz(p.material[i], p.material[j], ri * rj / (ri + rj), overlap)
            })
            .sum();
        let walls: f64 = self
            .wall_contacts
            .entries
            .iter()
            .filter_map(|&(k, w)| {
                let k = k as usize;
                let wall = &self.walls[w as usize];
                let hit = wall.hit(p.position[k], p.radius[k], 0.0)?;
                Some(hertz(
                    p.material[k],
                    wall.material,
                    p.radius[k],
                    hit.overlap,
                ))
            })
            .sum();
        pairs + walls
    }

    /// Takes the starting values of the energy ledger (after the first force evaluation,
    /// with the lists built). Does nothing while the energy guard is off.
    pub(crate) fn start_energy_ledger(&mut self) {
        if self.config.guards.energy.is_none() {
            return;
        }
        let (kt, kr) = self.particles.kinetic_energy();
        self.energy = EnergyLedger {
            started: true,
            initial_kinetic: kt + kr,
            initial_moment: self.mass_moment(),
            last_wall_power: self.wall_power(),
            initial_elastic: self.elastic_energy_estimate(),
            ..EnergyLedger::default()
        };
    }

    /// Restarts the energy account from the present state at the next step: for a run that
    /// changes its particles' state by hand (releases a held body at a set speed).
    pub fn restart_energy_account(&mut self) {
        self.energy.started = false;
    }

    /// Books this step's wall work in the energy ledger. Does nothing while the energy guard
    /// is off.
    pub(crate) fn track_energy(&mut self, dt: f64) {
        if self.config.guards.energy.is_none() {
            return;
        }
        if !self.energy.started {
            // The guard was switched on mid-run: count from here.
            self.start_energy_ledger();
            return;
        }
        let power = self.wall_power();
        let work = 0.5 * (self.energy.last_wall_power + power) * dt;
        self.energy.wall_work += work;
        self.energy.wall_work_abs += work.abs();
        self.energy.last_wall_power = power;
    }

    /// Stops on the first particle outside `config.guards.domain`, saying where it left the
    /// box and how to widen it, and naming a wall only when its path since the last check
    /// crossed one.
    pub fn check_domain(&self) -> Result<(), Instability> {
        let Some(domain) = self.config.guards.domain else {
            return Ok(());
        };
        let p = &self.particles;
        let bad = (0..p.len())
            .into_par_iter()
            .with_min_len(4096)
            .find_first(|&k| !domain.contains(p.position[k]));
        let Some(k) = bad else {
            return Ok(());
        };
        let (x, v, r) = (p.position[k], p.velocity[k], p.radius[k]);
        // Where it was at the previous check, on a straight line back at its present speed.
        let since_check = self.config.dt * self.config.guard_every.max(1) as f64;
        let from = x - v * since_check;
        let crossed = self.walls.iter().find(|w| path_meets_wall(w, from, x, r));
        let cause = match crossed {
            Some(wall) => format!(
                "; on its way out it crossed wall \"{}\": it likely passed through the wall because the time step ({:.3e} s) is too large or the contact stiffness too high for it",
                wall.name, self.config.dt
            ),
            None => String::new(),
        };
        Err(Instability {
            step: self.step_count,
            particle: p.id[k],
            reason: format!(
                "left the guarded domain [{:.4}, {:.4}, {:.4}]–[{:.4}, {:.4}, {:.4}] m: position ({:.4e}, {:.4e}, {:.4e}) m, {}, speed {:.3e} m/s{cause}; if it may go there, widen the domain in [guards]: domain_margin (the default box, around the particles and walls at the start, grows by this fraction of its largest side on every side), domain_min and domain_max (a box of your own), or domain = false (no domain guard)",
                domain.min.x, domain.min.y, domain.min.z, domain.max.x, domain.max.y,
                domain.max.z, x.x, x.y, x.z, beyond(&domain, x), v.length()
            ),
        })
    }

    /// The energy account now, with the energy guard's settings (see the module notes);
    /// `None` while the guard is off or before its first step.
    pub fn energy_balance(&self) -> Option<EnergyBalance> {
        let guard = self.config.guards.energy?;
        let ledger = &self.energy;
        if !ledger.started {
            return None;
        }
        let (kt, kr) = self.particles.kinetic_energy();
        let potential = -self
            .config
            .gravity
            .dot(self.mass_moment() - ledger.initial_moment);
        let released = ledger.released_gravity.max(-potential);
        let free_mass: f64 = (0..self.particles.len())
            .filter(|&k| self.particles.inv_mass[k] != 0.0)
            .map(|k| self.particles.mass[k])
            .sum();
        let throughput = ledger.initial_kinetic
            + released
            + ledger.wall_work_abs
            + free_mass * self.config.gravity.length() * self.particles.max_radius();
        Some(EnergyBalance {
            kinetic: kt + kr,
            potential,
            budget: ledger.initial_kinetic + ledger.wall_work,
            tolerance: guard.tolerance * throughput + guard.allowance_j + ledger.initial_elastic,
        })
    }

    /// Stops when the mechanical energy exceeds its budget by more than the tolerance, naming
    /// the fastest particle. Also books the gravitational energy released so far.
    pub fn check_energy(&mut self) -> Result<(), Instability> {
        let Some(balance) = self.energy_balance() else {
            return Ok(());
        };
        self.energy.released_gravity = self.energy.released_gravity.max(-balance.potential);
        let EnergyBalance {
            budget, tolerance, ..
        } = balance;
        let energy = balance.kinetic + balance.potential;
        let excess = energy - budget;
        // A NaN excess is left to the non-finite check, which names the particle.
        if excess.is_nan() || excess <= tolerance {
            return Ok(());
        }
        let p = &self.particles;
        let fastest = (0..p.len())
            .filter(|&k| p.inv_mass[k] != 0.0)
            .max_by(|&a, &b| {
                p.velocity[a]
                    .length_squared()
                    .total_cmp(&p.velocity[b].length_squared())
            })
            .unwrap_or(0);
        let id = p.id.get(fastest).copied().unwrap_or(0);
        let bonds = self.bonds.intact_count_at(id);
        let bonded = if bonds > 0 {
            format!(" (held by {bonds} intact bonds)")
        } else {
            String::new()
        };
        Err(Instability {
            step: self.step_count,
            particle: id,
            reason: format!(
                "energy rose without work: kinetic + gravitational energy {energy:.4e} J exceeds the start plus the work of moving walls ({budget:.4e} J) by {excess:.3e} J, more than the tolerance {tolerance:.3e} J; fastest particle {id}{bonded} at {:.3e} m/s; the time step ({:.3e} s) is likely too large or the contact or bond stiffness too high (tolerance in [guards] energy_tolerance, energy_allowance_j; energy = false disables it)",
                p.velocity.get(fastest).map_or(0.0, |v| v.length()),
                self.config.dt
            ),
        })
    }
}

/// Which side of `domain` the point `x` is past, and by how much: the farthest one.
fn beyond(domain: &DomainBox, x: Vec3) -> String {
    let (lo, hi) = (domain.min - x, x - domain.max);
    let sides = [
        (lo.x, "x min"),
        (hi.x, "x max"),
        (lo.y, "y min"),
        (hi.y, "y max"),
        (lo.z, "z min"),
        (hi.z, "z max"),
    ];
    match sides.into_iter().max_by(|a, b| a.0.total_cmp(&b.0)) {
        Some((past, side)) if past.is_finite() => format!("{past:.4e} m past its {side}"),
        _ => "not a finite point".into(),
    }
}

/// Whether a sphere of radius `r` whose centre went straight from `from` to `to` crossed the
/// surface of `wall` or came within half its radius of it. A resolved contact keeps the
/// centre about a radius off the surface, so either is the mark of a sphere that tunnelled
/// through, unlike one rolling on a floor past the edge of the domain.
fn path_meets_wall(wall: &Wall, from: Vec3, to: Vec3, r: f64) -> bool {
    let close = 0.5 * r;
    // The centre's distance to the surface (negative behind a plane or inside a solid).
    let clearance = |c: Vec3| wall.hit(c, r, f64::INFINITY).map(|h| r - h.overlap);
    let near = |c: Vec3| clearance(c).is_some_and(|d| d < close);
    if !(from.is_finite() && to.is_finite()) {
        return false;
    }
    match &wall.geometry {
        // The distance to a plane is linear along the path: least at an end.
        WallGeometry::Plane { .. } => near(from) || near(to),
        WallGeometry::Shape { shape, .. } => {
            let ray = Ray::new(from, to - from);
            near(from) || near(to) || shape.cast_ray(&wall.pose, &ray, 1.0, false).is_some()
        }
    }
}
