//! One simulation world and its step: particles, materials, walls, the neighbour list and
//! velocity-Verlet integration of translation and rotation.
//!
//! Forces are computed pair by pair into a pair buffer (in parallel), then gathered per
//! particle over its incident pairs in ascending pair order, so the floating-point sums do not
//! depend on how rayon splits the work: the same world gives bitwise-identical results on any
//! number of threads.
//!
//! ```
//! use dibble::dem::{material::*, particles::Particles, walls::Wall, world::*, Vec3};
//! use dibble::dem::contact::Composed;
//! use std::sync::Arc;
//! let mut table = MaterialTable::new();
//! let soil = table.add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42)).unwrap();
//! let pe = PairElastic::of(table.material(soil), table.material(soil));
//! table.set_interaction(soil, soil, Interaction {
//!     contact: Arc::new(Composed::hertz_mindlin(pe.effective_youngs, pe.effective_shear, 0.5, 0.4)),
//!     rolling: None,
//! });
//! let mut particles = Particles::new();
//! particles.push(Vec3::new(0.0, 0.0, 0.01), 0.003, soil, 1452.0);
//! let floor = Wall::plane("floor", soil, Vec3::ZERO, Vec3::Z);
//! let config = WorldConfig { dt: 1e-5, ..WorldConfig::default() };
//! let mut world = World::new(particles, table, vec![floor], config).unwrap();
//! for _ in 0..20_000 { world.step().unwrap(); }
//! // After 0.2 s the sphere rests on the floor, which carries its weight.
//! let weight = world.particles.mass[0] * 9.81;
//! assert!((world.walls[0].force.z + weight).abs() < 1e-3 * weight);
//! ```

use super::bonds::BondSet;
#[cfg(doc)]
use super::contact::RollingTorques;
use super::contact::{ContactForce, ContactGeometry, ContactHistory};
use super::material::MaterialTable;
use super::neighbours::{bounding_box, HistoryCarry, NeighbourList};
use super::particles::Particles;
pub use super::slow::SlowForces;
use super::slow::{SlowPass, SLOW_NOW};
use super::walls::{update_plane_extents, Wall, WallContactLoad, WallContacts};
use super::Vec3;
use guards::{EnergyLedger, GuardConfig};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

mod bonding;
pub mod guards;
mod sleep;
pub use sleep::Proximity;
mod state;
mod substeps;
pub use substeps::{AdaptiveStep, ContactPace, PaceElastic, SubstepStats};

/// Settings of a world that are not particles, materials or walls.
#[derive(Clone, Debug)]
pub struct WorldConfig {
    /// Time step, s.
    pub dt: f64,
    /// Gravitational acceleration, m/s².
    pub gravity: Vec3,
    /// Verlet skin, m (0: 0.2 × the largest diameter).
    pub skin: f64,
    /// Reorder particles along the space-filling curve every this many list builds (0: never).
    pub reorder_every: u32,
    /// Steps between checks for non-finite state and excessive overlaps (0: never).
    pub guard_every: u64,
    /// Largest overlap allowed, as a fraction of the smaller radius of the pair.
    pub max_overlap_ratio: f64,
    /// A sleeping particle wakes when a neighbour within the list reach (or a bonded one)
    /// moves faster than this, m/s; a moving wall wakes every particle it may touch.
    pub wake_speed: f64,
    /// Domain and energy-balance guards, checked with the others (see [`guards`]).
    pub guards: GuardConfig,
    /// Multiple time stepping: the forces between particles of slow materials evaluated
    /// every few steps only (see [`SlowForces`]; `None`: every force every step).
    pub slow_forces: Option<SlowForces>,
    /// Adaptive sub-stepping: a step split while a quick contact is under way (see
    /// [`AdaptiveStep`]; `None`: every step whole).
    pub adaptive: Option<AdaptiveStep>,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            dt: 1e-5,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            skin: 0.0,
            reorder_every: 20,
            guard_every: 50,
            max_overlap_ratio: 0.5,
            wake_speed: 0.05,
            guards: GuardConfig::default(),
            slow_forces: None,
            adaptive: None,
        }
    }
}

/// Why a run was stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct Instability {
    /// Step at which it was detected.
    pub step: u64,
    /// Stable id of the offending particle.
    pub particle: u32,
    /// What went wrong and the likely cause.
    pub reason: String,
}

impl std::fmt::Display for Instability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "unstable at step {}, particle {}: {}",
            self.step, self.particle, self.reason
        )
    }
}

impl std::error::Error for Instability {}

/// Wall-clock seconds spent in each part of the step since the world was made, to see where
/// the time goes.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepTimings {
    /// Half kicks and drift.
    pub integrate_s: f64,
    /// Neighbour-list and wall-list rebuilds (with reordering).
    pub lists_s: f64,
    /// Particle–particle contact forces.
    pub pairs_s: f64,
    /// Bond loads.
    pub bonds_s: f64,
    /// Sphere–wall contact forces.
    pub walls_s: f64,
    /// Gathering forces per particle.
    pub gather_s: f64,
}

/// One loaded particle–particle contact, as instruments see it.
#[derive(Clone, Copy, Debug)]
pub struct ContactLoad {
    /// Index of particle i.
    pub i: u32,
    /// Index of particle j.
    pub j: u32,
    /// Force on i (j feels the opposite).
    pub force_on_i: Vec3,
    /// Unit normal from i to j.
    pub normal: Vec3,
    /// Contact point.
    pub point: Vec3,
    /// Overlap (negative inside an attractive range).
    pub overlap: f64,
}

/// Loads of one pair in the last force evaluation.
#[derive(Clone, Copy, Debug, Default)]
struct PairLoad {
    force_on_i: Vec3,
    torque_on_i: Vec3,
    torque_on_j: Vec3,
    /// Sizes of torques opposing i's and j's own spin (see [`RollingTorques::resisting_i`]).
    resisting_i: f64,
    resisting_j: f64,
}

/// The torque of size `magnitude` opposing `omega`, limited to what stops that spin within
/// one step of `dt` (a particle of moment of inertia 1 / `inv_inertia`).
#[inline]
fn opposing_spin(omega: Vec3, magnitude: f64, inv_inertia: f64, dt: f64) -> Vec3 {
    let w = omega.length();
    if w == 0.0 || magnitude == 0.0 {
        return Vec3::ZERO;
    }
    let limited = magnitude.min(w / (inv_inertia * dt));
    omega * (-limited / w)
}

/// What one pair's evaluation leaves in its load slot and activity flag.
enum PairOutcome {
    /// Nothing: a slow pair between slow passes.
    Keep,
    /// Inactive, the load slot left as it is: two sleepers, which the gather never reads.
    Asleep,
    /// This load, active or not.
    Load(PairLoad, bool),
}

impl PairOutcome {
    #[inline]
    fn store(self, load: &mut PairLoad, active: &mut bool) {
        match self {
            PairOutcome::Keep => {}
            PairOutcome::Asleep => *active = false,
            PairOutcome::Load(l, a) => {
                *load = l;
                *active = a;
            }
        }
    }
}

/// What a pair's evaluation reads.
struct PairContext<'a> {
    p: &'a Particles,
    table: &'a MaterialTable,
    gaps: &'a [f64],
    nmat: usize,
    dt: f64,
    slow: SlowPass<'a>,
    slow_velocity: &'a [Vec3],
    slow_omega: &'a [Vec3],
    /// E* and stiffening per material pair for the contacts' paces (empty: not noted).
    paces: &'a [PaceElastic],
    /// How far ahead, s, a pair about to touch counts as an impact.
    lookahead: f64,
}

impl PairContext<'_> {
    /// The impact pace of the pair (i, j), `d` and `dist2` apart centre to centre, if it
    /// closes its gap within one step (nothing otherwise).
    #[inline]
    fn approach_pace(&self, i: usize, j: usize, d: Vec3, dist2: f64) -> ContactPace {
        let p = self.p;
        let dist = dist2.sqrt();
        let approach = (p.velocity[i] - p.velocity[j]).dot(d * (1.0 / dist));
        let (ri, rj) = (p.radius[i], p.radius[j]);
        let (mi, mj) = (p.mass[i], p.mass[j]);
        ContactPace::of_approach(
            ri * rj / (ri + rj),
            mi * mj / (mi + mj),
            self.paces[p.material[i] as usize * self.nmat + p.material[j] as usize],
            approach,
            dist - ri - rj,
            self.lookahead,
        )
    }

    /// The load of pair (i, j) with its `history`; a touching pair whose materials have no
    /// interaction is noted in `missing` (the lowest, whatever the threads), and a contact's
    /// pace raises `pace` when paces are noted.
    #[inline]
    fn pair_load(
        &self,
        i: usize,
        j: usize,
        history: &mut ContactHistory,
        missing: &AtomicU64,
        pace: &mut ContactPace,
    ) -> PairOutcome {
        let p = self.p;
        let slow = self.slow;
        let (mi, mj) = (p.material[i], p.material[j]);
        // A slow pair between its evaluations keeps its load, flag and history.
        if !slow.evaluated && slow.is_slow(i, j) {
            return PairOutcome::Keep;
        }
        // A pair slow over the slow step just ended catches up with it.
        let caught_up = slow.evaluated && slow.was_slow(i, j);
        // Two sleepers stay as they are, history kept for when they wake. Their load slot is
        // not even written: the gather skips sleepers, so nothing reads it, and leaving the
        // slots of the sleeping bed untouched saves most of the memory traffic of a step.
        if p.asleep[i] && p.asleep[j] {
            return PairOutcome::Asleep;
        }
        let d = p.position[j] - p.position[i];
        let dist2 = d.length_squared();
        let (ri, rj) = (p.radius[i], p.radius[j]);
        let reach = ri + rj + self.gaps[mi as usize * self.nmat + mj as usize];
        if dist2 >= reach * reach {
            if !history.is_empty() {
                *history = Default::default();
            }
            if !self.paces.is_empty() {
                // A pair that will touch within the step is as quick as its impact already:
                // the step that carries it into contact is split too.
                *pace = pace.max(self.approach_pace(i, j, d, dist2));
            }
            return PairOutcome::Load(PairLoad::default(), false);
        }
        let Some(ix) = self.table.interaction(mi, mj) else {
            // In reach means touching here (a pair without interaction has no gap): the step
            // stops on the lowest such pair, whatever the threads.
            missing.fetch_min((i as u64) << 32 | j as u64, Ordering::Relaxed);
            return PairOutcome::Load(PairLoad::default(), false);
        };
        let dist = dist2.sqrt();
        let n = d * (1.0 / dist);
        let overlap = ri + rj - dist;
        let lever_i = ri - 0.5 * overlap;
        let lever_j = rj - 0.5 * overlap;
        // ... seeing the mean motion over it.
        let (velocity, omega) = if caught_up {
            (self.slow_velocity, self.slow_omega)
        } else {
            (&p.velocity[..], &p.omega[..])
        };
        let (wi, wj) = (omega[i], omega[j]);
        let (mass_i, mass_j) = (p.mass[i], p.mass[j]);
        // R* and m* with one division.
        let (rs, ms) = (ri + rj, mass_i + mass_j);
        let inv = 1.0 / (rs * ms);
        let g = ContactGeometry {
            normal: n,
            overlap,
            effective_radius: ri * rj * ms * inv,
            effective_mass: mass_i * mass_j * rs * inv,
            lever_i,
            lever_j,
            relative_velocity: velocity[i] - velocity[j] + (wi * lever_i + wj * lever_j).cross(n),
            omega_i: wi,
            omega_j: wj,
            mass_i,
            mass_j,
            inertia_i: p.inertia[i],
            inertia_j: p.inertia[j],
            dt: if caught_up { slow.dt } else { self.dt },
        };
        let cf: ContactForce = ix.contact.force(&g, history);
        if !cf.active {
            return PairOutcome::Load(PairLoad::default(), false);
        }
        if !self.paces.is_empty() {
            let elastic = self.paces[mi as usize * self.nmat + mj as usize];
            *pace = pace.max(ContactPace::of_contact(&g, elastic));
        }
        let arm = n.cross(cf.force);
        let mut ti = arm * lever_i;
        let mut tj = arm * lever_j;
        let (mut resisting_i, mut resisting_j) = (0.0, 0.0);
        if let Some(rolling) = &ix.rolling {
            let t = rolling.torques(&g, &cf, history);
            ti += t.on_i;
            tj += t.on_j;
            (resisting_i, resisting_j) = (t.resisting_i, t.resisting_j);
        }
        PairOutcome::Load(
            PairLoad {
                force_on_i: cf.force,
                torque_on_i: ti,
                torque_on_j: tj,
                resisting_i,
                resisting_j,
            },
            true,
        )
    }
}

/// Indices of the pairs with a fast particle, ascending.
fn fast_pairs(pairs: &[[u32; 2]], slow: SlowPass) -> Vec<u32> {
    pairs
        .iter()
        .enumerate()
        .filter(|(_, &[i, j])| !slow.is_slow(i as usize, j as usize))
        .map(|(k, _)| k as u32)
        .collect()
}

/// How the slow forces (`None`: off) enter the evaluation of the state after `steps` steps of
/// `dt`, with the particles' classes `class`.
fn slow_pass<'a>(
    slow: Option<&SlowForces>,
    dt: f64,
    steps: u64,
    class: &'a [u8],
    generation: u64,
) -> SlowPass<'a> {
    match slow {
        None => SlowPass::off(dt),
        Some(slow) => {
            let evaluated = steps.is_multiple_of(slow.ratio as u64);
            SlowPass {
                on: true,
                evaluated,
                weight: if evaluated { slow.ratio as f64 } else { 0.0 },
                dt: slow.ratio as f64 * dt,
                class,
                generation,
            }
        }
    }
}

/// A DEM world.
pub struct World {
    /// The particles.
    pub particles: Particles,
    /// Materials and interactions.
    pub materials: MaterialTable,
    /// The walls.
    pub walls: Vec<Wall>,
    /// The pair list.
    pub neighbours: NeighbourList,
    /// Sphere–wall candidates.
    pub wall_contacts: WallContacts,
    /// Settings.
    pub config: WorldConfig,
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub step_count: u64,
    /// Where the time went.
    pub timings: StepTimings,
    /// Bonds between particles (see [`super::bonds`]).
    pub bonds: BondSet,
    /// Particles asleep now (see [`World::put_to_sleep`]).
    pub sleeping: usize,
    pair_loads: Vec<PairLoad>,
    /// Whether each pair carried a load in the last evaluation (its slot is valid).
    pair_active: Vec<bool>,
    /// Interaction gap per material pair (row-major), for the early distance test.
    gap_table: Vec<f64>,
    /// The first touching pair (i << 32 | j) and particle–wall contact (k << 32 | wall)
    /// whose materials have no interaction, found by the last force evaluation (u64::MAX:
    /// none).
    missing_pair: u64,
    missing_wall: u64,
    reach: f64,
    ready: bool,
    builds_at_last_reorder: u64,
    /// The energy account of the energy-balance guard.
    pub(crate) energy: EnergyLedger,
    /// Multiple time stepping: the step count of the last slow evaluation, whose positions
    /// are the particles' `slow_anchor` (`None`: not anchored yet).
    slow_anchored_at: Option<u64>,
    /// The mean velocity and spin of every particle over the slow step just ended, which the
    /// slow pairs and bonds see (filled in each slow evaluation).
    slow_velocity: Vec<Vec3>,
    slow_omega: Vec<Vec3>,
    /// Counts the changes of the particles' slow classes.
    slow_generation: u64,
    /// The pairs evaluated between slow passes, as of (neighbour-list build, slow classes)
    /// `fast_pairs_key`.
    fast_pairs: Vec<u32>,
    fast_pairs_key: Option<(u64, u64)>,
    /// Whether each particle has a pair or bond with a fast particle (else its gather between
    /// slow passes has nothing to read but walls), for the lists of `touches_fast_key`.
    touches_fast: Vec<bool>,
    touches_fast_key: Option<(u64, u64, u64)>,
    /// E* and stiffening per material pair (row-major), for the contacts' paces; empty
    /// without an adaptive step (made at the first evaluation with one).
    pace_table: Vec<PaceElastic>,
    /// The quickest contacts of the last force evaluation (adaptive step only).
    pace: ContactPace,
    /// The whole step, s, over which the contacts' paces look ahead for pairs about to touch
    /// (the settings' step, also while a sub-step runs).
    whole_step: f64,
    /// How the steps were split so far.
    pub substep_stats: SubstepStats,
}

impl World {
    /// A world. Pairs of materials without an interaction are allowed as long as their
    /// particles (or a particle and a wall) never touch: the step that finds them touching
    /// stops with an error naming the pair.
    pub fn new(
        particles: Particles,
        materials: MaterialTable,
        walls: Vec<Wall>,
        mut config: WorldConfig,
    ) -> Result<Self, String> {
        if !(config.dt > 0.0 && config.dt.is_finite()) {
            return Err(format!("time step must be > 0, found {}", config.dt));
        }
        let nmat = materials.materials().len();
        let rmax = particles.max_radius();
        if config.skin <= 0.0 {
            config.skin = 0.4 * rmax;
        }
        let mut gap_table = vec![0.0; nmat * nmat];
        for a in 0..nmat {
            for b in 0..nmat {
                if let Some(ix) = materials.interaction(a as u16, b as u16) {
                    gap_table[a * nmat + b] = ix.contact.max_gap(rmax);
                }
            }
        }
        let reach = config.skin + materials.max_interaction_gap(rmax);
        let dt = config.dt;
        if let Some(adaptive) = &config.adaptive {
            adaptive
                .validate()
                .map_err(|(field, expected)| format!("adaptive step: {field}: {expected}"))?;
            if config.slow_forces.is_some() {
                return Err(
                    "adaptive sub-stepping and multiple time stepping cannot be combined: choose one"
                        .into(),
                );
            }
        }
        Ok(Self {
            particles,
            materials,
            walls,
            neighbours: NeighbourList::default(),
            wall_contacts: WallContacts::default(),
            config,
            time: 0.0,
            step_count: 0,
            timings: StepTimings::default(),
            bonds: BondSet::default(),
            sleeping: 0,
            pair_loads: Vec::new(),
            pair_active: Vec::new(),
            gap_table,
            missing_pair: u64::MAX,
            missing_wall: u64::MAX,
            reach,
            ready: false,
            builds_at_last_reorder: 0,
            energy: EnergyLedger::default(),
            slow_anchored_at: None,
            slow_velocity: Vec::new(),
            slow_omega: Vec::new(),
            slow_generation: 0,
            fast_pairs: Vec::new(),
            fast_pairs_key: None,
            touches_fast: Vec::new(),
            touches_fast_key: None,
            pace_table: Vec::new(),
            pace: ContactPace::default(),
            whole_step: dt,
            substep_stats: SubstepStats::default(),
        })
    }

    /// Time step, s.
    pub fn dt(&self) -> f64 {
        self.config.dt
    }

    /// Rebuilds the pair and wall lists now (reordering particles when it is due).
    pub fn refresh_lists(&mut self) {
        let started = Instant::now();
        let wall_history = self.wall_contacts.take_history(&self.particles.id);
        let due = self.config.reorder_every > 0
            && (self.neighbours.builds == 0
                || self.neighbours.builds - self.builds_at_last_reorder
                    >= self.config.reorder_every as u64);
        let carry = if due && !self.particles.is_empty() {
            let carry = HistoryCarry::ByIds(self.neighbours.take_history(&self.particles.id));
            let cell = 2.0 * self.particles.max_radius() + self.reach;
            let order = NeighbourList::spatial_order(&self.particles, cell);
            self.particles.permute(&order);
            self.builds_at_last_reorder = self.neighbours.builds + 1;
            carry
        } else {
            HistoryCarry::SameIndices
        };
        let reordered = matches!(carry, HistoryCarry::ByIds(_));
        self.neighbours.build(&self.particles, self.reach, &carry);
        drop(carry);
        if reordered {
            // After the build, whose carried histories are gone by now (a lower peak).
            self.bonds.sort_along(&self.particles);
        }
        if !self.particles.is_empty() {
            let (lo, hi) = bounding_box(&self.particles.position);
            update_plane_extents(&mut self.walls, lo, hi);
        }
        self.wall_contacts
            .rebuild(&self.particles, &mut self.walls, self.reach, &wall_history);
        self.timings.lists_s += started.elapsed().as_secs_f64();
    }

    /// Advances the world by one time step (in equal sub-steps while a quick contact is
    /// under way, with an adaptive step).
    pub fn step(&mut self) -> Result<(), Instability> {
        if !self.ready {
            self.refresh_lists();
            self.compute_forces();
            self.check_interactions(self.step_count)?;
            self.ready = true;
            self.start_energy_ledger();
        }
        self.whole_step = self.config.dt;
        let substeps = self.substeps_due();
        let outcome = if substeps == 1 {
            self.advance(self.config.dt)
        } else {
            let (whole, started_at) = (self.config.dt, self.time);
            let sub = whole / substeps as f64;
            // Whatever a step reads its length from sees the sub-step's while it runs.
            self.config.dt = sub;
            let mut outcome = Ok(());
            for _ in 0..substeps {
                outcome = self.advance(sub);
                if outcome.is_err() {
                    break;
                }
            }
            self.config.dt = whole;
            if outcome.is_ok() {
                // The clock as an unsplit step leaves it, free of the sub-steps' round-off.
                self.time = started_at + whole;
            }
            outcome
        };
        self.note_substeps(substeps);
        // A step that stopped has still moved the world: it counts, as its error says.
        self.step_count += 1;
        outcome?;
        if self.config.guard_every > 0 && self.step_count.is_multiple_of(self.config.guard_every) {
            self.check_finite()?;
            self.check_overlaps()?;
            self.check_domain()?;
            self.check_energy()?;
        }
        Ok(())
    }

    /// One velocity-Verlet step of `dt` (the step count is the caller's to advance).
    fn advance(&mut self, dt: f64) -> Result<(), Instability> {
        let half = 0.5 * dt;
        let started = Instant::now();
        // Half kick and drift, measuring how far particles moved since the last list build in
        // the same pass (a maximum: exact and order-independent).
        let turning = self.config.slow_forces.is_some();
        let max_moved2 = {
            let p = &mut self.particles;
            let reference = self.neighbours.reference();
            let have_reference = reference.len() == p.position.len();
            let asleep = &p.asleep;
            p.position
                .par_iter_mut()
                .zip(p.velocity.par_iter_mut())
                .zip(p.omega.par_iter_mut())
                .zip(p.slow_turn.par_iter_mut())
                .enumerate()
                .with_min_len(2048)
                .map(|(k, (((x, v), w), turn))| {
                    if asleep[k] {
                        return 0.0;
                    }
                    *v += p.force[k] * (half * p.inv_mass[k]);
                    *w += p.torque[k] * (half * p.inv_inertia[k]);
                    *x += *v * dt;
                    if turning {
                        *turn += *w * dt;
                    }
                    if have_reference {
                        (*x - reference[k]).length_squared()
                    } else {
                        f64::INFINITY
                    }
                })
                .reduce(|| 0.0, f64::max)
        };
        self.timings.integrate_s += started.elapsed().as_secs_f64();
        let mut wall_moved: f64 = 0.0;
        for wall in &mut self.walls {
            wall.advance(dt);
            wall_moved = wall_moved.max(wall.moved);
        }
        let max_moved = max_moved2.sqrt();
        let skin = self.config.skin;
        if 2.0 * max_moved > skin || max_moved + wall_moved > skin {
            if !max_moved.is_finite() {
                // Something flew off to infinity: stop here rather than bin it into cells.
                self.check_finite()?;
            }
            self.refresh_lists();
        }
        // Forces, then the second half kick fused into the gather.
        self.evaluate(half, self.step_count + 1);
        self.time += dt;
        self.check_interactions(self.step_count + 1)?;
        self.track_energy(dt);
        Ok(())
    }

    /// Stops if the last force evaluation found two particles, or a particle and a wall,
    /// touching whose materials have no interaction: the model does not say what happens.
    fn check_interactions(&self, step: u64) -> Result<(), Instability> {
        if self.missing_pair == u64::MAX && self.missing_wall == u64::MAX {
            return Ok(());
        }
        let p = &self.particles;
        let name = |m: u16| self.materials.material(m).name.as_str();
        let advice = |a: &str, b: &str| {
            format!(
                "the model has no [[interaction]] between materials '{a}' and '{b}': add an [[interaction]] with materials = [\"{a}\", \"{b}\"], or add the pair to the materials of one"
            )
        };
        if self.missing_pair != u64::MAX {
            let (i, j) = (
                (self.missing_pair >> 32) as usize,
                (self.missing_pair & 0xffff_ffff) as usize,
            );
            let (a, b) = (name(p.material[i]), name(p.material[j]));
            return Err(Instability {
                step,
                particle: p.id[i],
                reason: format!(
                    "particle {} ({a}) touches particle {} ({b}), but {}",
                    p.id[i],
                    p.id[j],
                    advice(a, b)
                ),
            });
        }
        let (k, w) = (
            (self.missing_wall >> 32) as usize,
            (self.missing_wall & 0xffff_ffff) as usize,
        );
        let wall = &self.walls[w];
        let (a, b) = (name(p.material[k]), name(wall.material));
        Err(Instability {
            step,
            particle: p.id[k],
            reason: format!(
                "particle {} ({a}) touches wall '{}' ({b}), but {}",
                p.id[k],
                wall.name,
                advice(a, b)
            ),
        })
    }

    /// Stops on the first pair overlapping by more than `config.max_overlap_ratio` of the
    /// smaller radius: far beyond what a resolved elastic contact reaches.
    pub fn check_overlaps(&self) -> Result<(), Instability> {
        let limit = self.config.max_overlap_ratio;
        if limit.is_nan() || limit <= 0.0 {
            return Ok(());
        }
        let p = &self.particles;
        let bad = self
            .neighbours
            .pairs
            .par_iter()
            .with_min_len(4096)
            .find_first(|&&[i, j]| {
                let (i, j) = (i as usize, j as usize);
                let overlap = p.radius[i] + p.radius[j] - (p.position[j] - p.position[i]).length();
                overlap > limit * p.radius[i].min(p.radius[j])
            });
        if let Some(&[i, j]) = bad {
            let (i, j) = (i as usize, j as usize);
            let overlap = p.radius[i] + p.radius[j] - (p.position[j] - p.position[i]).length();
            return Err(Instability {
                step: self.step_count,
                particle: p.id[i],
                reason: format!(
                    "particles {} and {} overlap by {:.3e} m, {:.0} % of the smaller radius (limit {:.0} %); the time step ({:.3e} s) is likely too large or the contact too soft for the impact speed",
                    p.id[i],
                    p.id[j],
                    overlap,
                    100.0 * overlap / p.radius[i].min(p.radius[j]),
                    100.0 * limit,
                    self.config.dt
                ),
            });
        }
        Ok(())
    }

    /// Stops on the first particle with a non-finite position, velocity or spin.
    pub fn check_finite(&self) -> Result<(), Instability> {
        let p = &self.particles;
        let bad = (0..p.len())
            .into_par_iter()
            .with_min_len(4096)
            .find_first(|&k| {
                !(p.position[k].is_finite() && p.velocity[k].is_finite() && p.omega[k].is_finite())
            });
        if let Some(k) = bad {
            return Err(Instability {
                step: self.step_count,
                particle: p.id[k],
                reason: format!(
                    "non-finite state (position {:?}, velocity {:?}); the time step ({:.3e} s) is likely too large for the contact stiffness",
                    p.position[k], p.velocity[k], self.config.dt
                ),
            });
        }
        Ok(())
    }

    /// Evaluates all forces and torques for the current positions and velocities.
    pub fn compute_forces(&mut self) {
        self.evaluate(0.0, self.step_count);
    }

    /// How the slow forces enter the evaluation of the state after `steps` steps.
    pub fn slow_pass(&self, steps: u64) -> SlowPass<'_> {
        slow_pass(
            self.config.slow_forces.as_ref(),
            self.config.dt,
            steps,
            &self.particles.slow_class,
            self.slow_generation,
        )
    }

    /// The mean velocity and spin of every particle over the slow step that ends with the
    /// evaluation after `steps` steps: its displacement and rotation since the last slow
    /// evaluation over the slow step, so that the slow pairs' and bonds' springs follow the
    /// motion exactly, as they do at a single step (the velocity of a drift). Without a
    /// whole slow step behind (the first evaluation, slow forces just switched on, a forced
    /// re-evaluation) the present velocities.
    fn measure_slow_motion(&mut self, steps: u64) {
        let ratio = self.config.slow_forces.as_ref().map_or(1, |s| s.ratio) as u64;
        let p = &self.particles;
        let n = p.len();
        let whole = self.whole_slow_step_behind(steps) && p.slow_anchor.len() == n;
        let inv = 1.0 / (ratio as f64 * self.config.dt);
        self.slow_velocity.resize(n, Vec3::ZERO);
        self.slow_omega.resize(n, Vec3::ZERO);
        self.slow_velocity
            .par_iter_mut()
            .zip(self.slow_omega.par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .for_each(|(k, (v, w))| {
                if whole {
                    *v = (p.position[k] - p.slow_anchor[k]) * inv;
                    *w = p.slow_turn[k] * inv;
                } else {
                    *v = p.velocity[k];
                    *w = p.omega[k];
                }
            });
    }

    /// Whether the last slow evaluation was a whole slow step before the one after `steps`
    /// steps (not so at the first, or after slow forces were off).
    fn whole_slow_step_behind(&self, steps: u64) -> bool {
        let ratio = self.config.slow_forces.as_ref().map_or(1, |s| s.ratio) as u64;
        self.slow_anchored_at == Some(steps.wrapping_sub(ratio))
    }

    /// Draws the particles' slow classes for the slow step that starts with the evaluation
    /// after `steps` steps: slow are those of a slow material farther than the region's
    /// layers of neighbour-list hops from every fast particle and every particle listed
    /// against a moving wall. What each was over the step just ended is kept beside it for
    /// the histories to catch up; without a whole slow step behind (the first evaluation,
    /// slow forces just switched on) its present class, so that a slow pair's history then
    /// takes the slow step, as in a world stepped at the slow step.
    fn draw_slow_classes(&mut self, steps: u64) {
        let Some(slow) = &self.config.slow_forces else {
            return;
        };
        let p = &self.particles;
        let n = p.len();
        let whole = self.whole_slow_step_behind(steps) && p.slow_class.len() == n;
        // Seeds of the fast region: fast materials, and particles a moving wall may touch.
        let mut fast: Vec<bool> = p
            .material
            .par_iter()
            .with_min_len(4096)
            .map(|&m| !slow.is_slow_material(m))
            .collect();
        if slow.layers > 0 {
            let moving: Vec<bool> = self
                .walls
                .iter()
                .map(|w| w.linear_velocity != Vec3::ZERO || w.angular_velocity != Vec3::ZERO)
                .collect();
            for &(k, w) in &self.wall_contacts.entries {
                if moving[w as usize] {
                    fast[k as usize] = true;
                }
            }
            let nl = &self.neighbours;
            if nl.offsets.len() == n + 1 {
                for _ in 0..slow.layers {
                    let grown: Vec<bool> = (0..n)
                        .into_par_iter()
                        .with_min_len(2048)
                        .map(|k| {
                            fast[k]
                                || nl.incidence[nl.offsets[k] as usize..nl.offsets[k + 1] as usize]
                                    .iter()
                                    .any(|&e| {
                                        let [i, j] = nl.pairs[(e >> 1) as usize];
                                        fast[if e & 1 == 0 { j } else { i } as usize]
                                    })
                        })
                        .collect();
                    fast = grown;
                }
            }
        }
        let p = &mut self.particles;
        let mut changed = p.slow_class.len() != n;
        p.slow_class.resize(n, 0);
        for (class, &f) in p.slow_class.iter_mut().zip(&fast) {
            let now = if f { 0 } else { SLOW_NOW };
            let before = if whole { *class & SLOW_NOW } else { now } << 1;
            let next = now | before;
            changed |= (*class & SLOW_NOW) != now;
            *class = next;
        }
        if changed {
            self.slow_generation += 1;
        }
    }

    /// Marks the particles with a pair or bond to a fast particle, when the lists changed.
    fn mark_touching_fast(&mut self) {
        let key = (
            self.neighbours.builds,
            self.bonds.fast_generation(),
            self.slow_generation,
        );
        let n = self.particles.len();
        if self.touches_fast_key == Some(key) && self.touches_fast.len() == n {
            return;
        }
        let mut marks = vec![false; n];
        for &k in &self.fast_pairs {
            let [i, j] = self.neighbours.pairs[k as usize];
            marks[i as usize] = true;
            marks[j as usize] = true;
        }
        for [a, b] in self.bonds.fast_ends() {
            marks[a as usize] = true;
            marks[b as usize] = true;
        }
        self.touches_fast = marks;
        self.touches_fast_key = Some(key);
    }

    /// Starts the next slow step from the present positions.
    fn anchor_slow_step(&mut self, steps: u64) {
        let p = &mut self.particles;
        p.slow_anchor
            .par_iter_mut()
            .zip(p.slow_turn.par_iter_mut())
            .zip(p.position.par_iter())
            .with_min_len(4096)
            .for_each(|((anchor, turn), x)| {
                *anchor = *x;
                *turn = Vec3::ZERO;
            });
        self.slow_anchored_at = Some(steps);
    }

    /// Forces and torques of the state after `steps` steps, then a kick of `half_dt` with
    /// them (0: none).
    fn evaluate(&mut self, half_dt: f64, steps: u64) {
        let t0 = Instant::now();
        // The settings may have been changed since the world was made.
        if self.config.adaptive.is_some() == self.pace_table.is_empty() {
            self.pace_table = if self.config.adaptive.is_some() {
                substeps::pace_table(&self.materials)
            } else {
                Vec::new()
            };
            self.pace = ContactPace::default();
        }
        if self.sleeping > 0 {
            self.wake_where_disturbed();
        }
        let (on, evaluated) = {
            let slow = self.slow_pass(steps);
            (slow.on, slow.evaluated)
        };
        if on && evaluated {
            self.measure_slow_motion(steps);
            self.draw_slow_classes(steps);
        }
        self.compute_pair_loads(steps);
        let tb = Instant::now();
        self.compute_bond_loads(half_dt > 0.0, steps);
        if on && evaluated {
            self.anchor_slow_step(steps);
        } else if on {
            self.mark_touching_fast();
        }
        let t1 = Instant::now();
        self.compute_wall_loads();
        let t2 = Instant::now();
        self.gather(half_dt, steps);
        let t3 = Instant::now();
        self.timings.pairs_s += (tb - t0).as_secs_f64();
        self.timings.bonds_s += (t1 - tb).as_secs_f64();
        self.timings.walls_s += (t2 - t1).as_secs_f64();
        self.timings.gather_s += (t3 - t2).as_secs_f64();
    }

    fn compute_pair_loads(&mut self, steps: u64) {
        let slow = slow_pass(
            self.config.slow_forces.as_ref(),
            self.config.dt,
            steps,
            &self.particles.slow_class,
            self.slow_generation,
        );
        let ctx = PairContext {
            p: &self.particles,
            table: &self.materials,
            gaps: &self.gap_table,
            nmat: self.materials.materials().len(),
            dt: self.config.dt,
            slow,
            slow_velocity: &self.slow_velocity,
            slow_omega: &self.slow_omega,
            paces: &self.pace_table,
            lookahead: self.whole_step,
        };
        let n_pairs = self.neighbours.pairs.len();
        self.pair_loads.resize(n_pairs, PairLoad::default());
        self.pair_active.resize(n_pairs, false);
        let missing = AtomicU64::new(u64::MAX);
        if slow.on && !slow.evaluated {
            // Between slow passes only the pairs with a fast particle are evaluated: those
            // of the list kept since the last build or change of classes, the slots of the
            // rest left as they are.
            let key = (self.neighbours.builds, slow.generation);
            if self.fast_pairs_key != Some(key) {
                self.fast_pairs = fast_pairs(&self.neighbours.pairs, slow);
                self.fast_pairs_key = Some(key);
            }
            let pairs = &self.neighbours.pairs;
            let history = &self.neighbours.history;
            let outcomes: Vec<(PairOutcome, ContactHistory)> = self
                .fast_pairs
                .par_iter()
                .with_min_len(1024)
                .map(|&k| {
                    let [i, j] = pairs[k as usize];
                    let mut h = history[k as usize];
                    // Multiple time stepping and the adaptive step exclude each other: no
                    // pace to note here.
                    let mut pace = ContactPace::default();
                    let outcome =
                        ctx.pair_load(i as usize, j as usize, &mut h, &missing, &mut pace);
                    (outcome, h)
                })
                .collect();
            for (&k, (outcome, h)) in self.fast_pairs.iter().zip(outcomes) {
                let k = k as usize;
                self.neighbours.history[k] = h;
                outcome.store(&mut self.pair_loads[k], &mut self.pair_active[k]);
            }
        } else {
            // Every slot the gather reads is written (zero for pairs out of range), so it
            // reads loads without a test; only pairs of two sleepers, which it never reads,
            // are left as they are. The flags tell instruments which pairs were in contact.
            let slots = self
                .neighbours
                .pairs
                .par_iter()
                .zip(self.neighbours.history.par_iter_mut())
                .zip(self.pair_loads.par_iter_mut())
                .zip(self.pair_active.par_iter_mut())
                .with_min_len(4096);
            if self.pace_table.is_empty() {
                slots.for_each(|(((&[i, j], history), load), active)| {
                    let mut unnoted = ContactPace::default();
                    ctx.pair_load(i as usize, j as usize, history, &missing, &mut unnoted)
                        .store(load, active);
                });
            } else {
                // The quickest contact: a maximum, the same however the pairs were split.
                self.pace = slots
                    .map(|(((&[i, j], history), load), active)| {
                        let mut pace = ContactPace::default();
                        ctx.pair_load(i as usize, j as usize, history, &missing, &mut pace)
                            .store(load, active);
                        pace
                    })
                    .reduce(ContactPace::default, ContactPace::max);
            }
        }
        self.missing_pair = missing.into_inner();
    }

    fn compute_wall_loads(&mut self) {
        let p = &self.particles;
        let table = &self.materials;
        let walls = &self.walls;
        let dt = self.config.dt;
        let reach = self.reach;
        let wc = &mut self.wall_contacts;
        let missing = AtomicU64::new(u64::MAX);
        let paces = &self.pace_table;
        let lookahead = self.whole_step;
        let nmat = table.materials().len();
        let wall_pace = wc
            .entries
            .par_iter()
            .zip(wc.history.par_iter_mut())
            .zip(wc.loads.par_iter_mut())
            .with_min_len(1024)
            .map(|((&(k, w), history), load)| {
                let mut pace = ContactPace::default();
                let k = k as usize;
                let wall = &walls[w as usize];
                let r = p.radius[k];
                let c = p.position[k];
                let hit = wall.hit(c, r, reach);
                let ix = table.interaction(p.material[k], wall.material);
                let (Some(hit), Some(ix)) = (hit, ix) else {
                    if let Some(hit) = hit {
                        if hit.overlap > 0.0 {
                            missing.fetch_min((k as u64) << 32 | w as u64, Ordering::Relaxed);
                        }
                    }
                    *history = Default::default();
                    *load = WallContactLoad::default();
                    return pace;
                };
                let lever = r - 0.5 * hit.overlap.max(0.0);
                let n = hit.normal;
                let g = ContactGeometry {
                    normal: n,
                    overlap: hit.overlap,
                    effective_radius: r,
                    effective_mass: p.mass[k],
                    lever_i: lever,
                    lever_j: 0.0,
                    relative_velocity: p.velocity[k] + (p.omega[k] * lever).cross(n)
                        - wall.velocity_at(hit.point),
                    omega_i: p.omega[k],
                    omega_j: wall.angular_velocity,
                    mass_i: p.mass[k],
                    mass_j: f64::INFINITY,
                    inertia_i: p.inertia[k],
                    inertia_j: f64::INFINITY,
                    dt,
                };
                let cf = ix.contact.force(&g, history);
                let elastic = if paces.is_empty() {
                    None
                } else {
                    Some(paces[p.material[k] as usize * nmat + wall.material as usize])
                };
                if !cf.active {
                    *load = WallContactLoad::default();
                    // A sphere that reaches the wall within the step is as quick as its
                    // impact already.
                    if let Some(elastic) = elastic {
                        pace = ContactPace::of_approach(
                            r,
                            p.mass[k],
                            elastic,
                            g.relative_velocity.dot(n),
                            -hit.overlap,
                            lookahead,
                        );
                    }
                    return pace;
                }
                if let Some(elastic) = elastic {
                    pace = ContactPace::of_contact(&g, elastic);
                }
                let mut torque = n.cross(cf.force) * lever;
                let mut wall_rolling = Vec3::ZERO;
                if let Some(rolling) = &ix.rolling {
                    // A wall's share of the spin-opposing torque is limited on its own: a
                    // particle rarely rolls on a wall and on other particles at once.
                    let t = rolling.torques(&g, &cf, history);
                    let a = t.on_i + opposing_spin(p.omega[k], t.resisting_i, p.inv_inertia[k], dt);
                    torque += a;
                    wall_rolling = -a;
                }
                let contact_point = c + n * lever;
                *load = WallContactLoad {
                    force: cf.force,
                    torque,
                    wall_torque: (contact_point - wall.pose.translation).cross(-cf.force)
                        + wall_rolling,
                };
                pace
            })
            .reduce(ContactPace::default, ContactPace::max);
        self.pace = self.pace.max(wall_pace);
        self.missing_wall = missing.into_inner();
        for wall in &mut self.walls {
            wall.force = Vec3::ZERO;
            wall.torque = Vec3::ZERO;
        }
        for (k, &(_, w)) in wc.entries.iter().enumerate() {
            let wall = &mut self.walls[w as usize];
            wall.force -= wc.loads[k].force;
            wall.torque += wc.loads[k].wall_torque;
        }
    }

    fn gather(&mut self, half_dt: f64, steps: u64) {
        let gravity = self.config.gravity;
        let loads = &self.pair_loads;
        let nl = &self.neighbours;
        let wc = &self.wall_contacts;
        let bonds = &self.bonds;
        let p = &mut self.particles;
        let slow = slow_pass(
            self.config.slow_forces.as_ref(),
            self.config.dt,
            steps,
            &p.slow_class,
            self.slow_generation,
        );
        let (mass, inv_mass, inv_inertia) = (&p.mass, &p.inv_mass, &p.inv_inertia);
        let touches_fast = &self.touches_fast;
        let dt = 2.0 * half_dt;
        let asleep = &p.asleep;
        p.force
            .par_iter_mut()
            .zip(p.torque.par_iter_mut())
            .zip(p.velocity.par_iter_mut())
            .zip(p.omega.par_iter_mut())
            .enumerate()
            .with_min_len(2048)
            .for_each(|(k, (((f, t), v), w))| {
                if asleep[k] {
                    return;
                }
                let mut force = gravity * mass[k];
                let mut torque = Vec3::ZERO;
                let mut resisting = 0.0;
                let incident = &nl.incidence[nl.offsets[k] as usize..nl.offsets[k + 1] as usize];
                let slow_k = slow.may_be_slow(k);
                // Between slow passes a slow particle away from every fast one has only
                // gravity and walls.
                let only_walls = slow_k && !slow.evaluated && !touches_fast[k];
                // One pair's load on k, into the sums given.
                let add = |e: u32, f: &mut Vec3, t: &mut Vec3, r: &mut f64| {
                    let load = &loads[(e >> 1) as usize];
                    if e & 1 == 0 {
                        *f += load.force_on_i;
                        *t += load.torque_on_i;
                        *r += load.resisting_i;
                    } else {
                        *f -= load.force_on_i;
                        *t += load.torque_on_j;
                        *r += load.resisting_j;
                    }
                };
                if slow_k && !only_walls {
                    // The slow pairs summed apart, in pair order, and added with their weight.
                    let (mut slow_force, mut slow_torque, mut slow_resisting) =
                        (Vec3::ZERO, Vec3::ZERO, 0.0);
                    for &e in incident {
                        let [i, j] = nl.pairs[(e >> 1) as usize];
                        let other = if e & 1 == 0 { j } else { i };
                        if !slow.may_be_slow(other as usize) {
                            add(e, &mut force, &mut torque, &mut resisting);
                        } else if slow.evaluated {
                            add(e, &mut slow_force, &mut slow_torque, &mut slow_resisting);
                        }
                    }
                    if slow.evaluated {
                        force += slow_force * slow.weight;
                        torque += slow_torque * slow.weight;
                        resisting += slow_resisting * slow.weight;
                    }
                } else if !slow_k {
                    for &e in incident {
                        add(e, &mut force, &mut torque, &mut resisting);
                    }
                }
                // All contacts' spin-opposing torques together stop the spin at most, never
                // reverse it (ω here is the one the laws saw).
                if resisting > 0.0 {
                    torque += opposing_spin(*w, resisting, inv_inertia[k], dt);
                }
                if !only_walls {
                    bonds.add_loads(k, &mut force, &mut torque, slow);
                }
                for load in &wc.loads[wc.offsets[k] as usize..wc.offsets[k + 1] as usize] {
                    force += load.force;
                    torque += load.torque;
                }
                *f = force;
                *t = torque;
                *v += force * (half_dt * inv_mass[k]);
                *w += torque * (half_dt * inv_inertia[k]);
            });
    }

    /// Number of particle–particle pairs in contact (overlap > 0) now.
    pub fn contact_count(&self) -> usize {
        let p = &self.particles;
        self.neighbours
            .pairs
            .par_iter()
            .with_min_len(4096)
            .filter(|&&[i, j]| {
                let (i, j) = (i as usize, j as usize);
                let rs = p.radius[i] + p.radius[j];
                (p.position[j] - p.position[i]).length_squared() < rs * rs
            })
            .count()
    }

    /// Particle–particle contacts that carried a load in the last force evaluation, in pair
    /// order: what instruments (pressure film, balance) read.
    pub fn contact_loads(&self) -> Vec<ContactLoad> {
        self.contact_loads_where(|_, _| true)
    }

    /// As [`World::contact_loads`], for the pairs whose materials (of i, of j) pass `keep`.
    pub fn contact_loads_where(&self, keep: impl Fn(u16, u16) -> bool) -> Vec<ContactLoad> {
        let p = &self.particles;
        self.neighbours
            .pairs
            .iter()
            .zip(&self.pair_loads)
            .zip(&self.pair_active)
            .filter(|((&[i, j], _), &active)| {
                active && keep(p.material[i as usize], p.material[j as usize])
            })
            .map(|((&[i, j], load), _)| {
                let (iu, ju) = (i as usize, j as usize);
                let d = p.position[ju] - p.position[iu];
                let dist = d.length();
                let n = d / dist;
                let overlap = p.radius[iu] + p.radius[ju] - dist;
                ContactLoad {
                    i,
                    j,
                    force_on_i: load.force_on_i,
                    normal: n,
                    point: p.position[iu] + n * (p.radius[iu] - 0.5 * overlap),
                    overlap,
                }
            })
            .collect()
    }

    /// The force of the last force evaluation's particle–particle contacts on the particles
    /// for which `member(k)` holds (by index), from the particles for which it does not: what
    /// holds a body up or pulls it, with its internal contacts cancelled (bonds are left out).
    pub fn contact_force_on(&self, member: impl Fn(usize) -> bool) -> Vec3 {
        self.neighbours
            .pairs
            .iter()
            .zip(&self.pair_loads)
            .zip(&self.pair_active)
            .filter(|(_, &active)| active)
            .map(
                |((&[i, j], load), _)| match (member(i as usize), member(j as usize)) {
                    (true, false) => load.force_on_i,
                    (false, true) => -load.force_on_i,
                    _ => Vec3::ZERO,
                },
            )
            .sum()
    }

    /// The force of the last force evaluation's contacts with the walls `walls` (indices in
    /// [`World::walls`]) on the particles for which `member(k)` holds.
    pub fn wall_force_on(
        &self,
        member: impl Fn(usize) -> bool,
        walls: std::ops::Range<usize>,
    ) -> Vec3 {
        let wc = &self.wall_contacts;
        wc.entries
            .iter()
            .zip(&wc.loads)
            .filter(|(&(k, w), _)| walls.contains(&(w as usize)) && member(k as usize))
            .map(|(_, load)| load.force)
            .sum()
    }

    /// Mean number of particle–particle contacts per particle.
    pub fn mean_coordination(&self) -> f64 {
        if self.particles.is_empty() {
            return 0.0;
        }
        2.0 * self.contact_count() as f64 / self.particles.len() as f64
    }

    /// Highest particle centre (m), the bed-height measure LIGGGHTS reports as `zmax`.
    pub fn max_centre_height(&self) -> f64 {
        self.particles
            .position
            .iter()
            .map(|p| p.z)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}
