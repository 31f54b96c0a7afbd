//! Sleeping particles: a bed at rest that a moving body disturbs only near itself (a drop, a
//! planter pass) need not be stepped where nothing reaches it.
//!
//! A sleeper is neither moved nor loaded; pairs and bonds between two sleepers are not
//! evaluated (their history is kept for when they wake, and their loads are computed again
//! before anything reads them); a pair or bond between a sleeper and an awake particle
//! loads the awake one only, so the sleepers act as a fixed, rough boundary. Sleepers wake
//! in three ways: a neighbour within the list reach or a bonded neighbour moves faster than
//! [`WorldConfig::wake_speed`]; a moving wall may touch them; or the caller wakes them, by
//! a predicate ([`World::wake_where`]) or by distance to a set of particles
//! ([`World::wake_near`]); the caller may put still particles outside such a set back to
//! sleep ([`World::sleep_still_outside`]). Which particles sleep and wake depends only on
//! the state, so sleeping keeps runs identical on any number of threads.

use super::World;
#[cfg(doc)]
use super::WorldConfig;
use crate::dem::particles::Particles;
use crate::dem::Vec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};

/// Puts particle `k` to sleep, its motion zeroed (the caller keeps the count).
#[inline]
fn lay_down(p: &mut Particles, k: usize) {
    p.asleep[k] = true;
    p.velocity[k] = Vec3::ZERO;
    p.omega[k] = Vec3::ZERO;
}

impl World {
    /// Puts the particles for which `keep_awake` is false to sleep, with their velocities
    /// zeroed, and returns how many sleep now. Meant for a bed at rest that a moving body
    /// will disturb only near itself (a drop, a planter pass): sleepers are neither moved nor
    /// loaded, pairs and bonds between two sleepers are not evaluated (their history is kept),
    /// and a sleeper wakes once a neighbour within the list reach or a bonded
    /// neighbour moves faster than [`WorldConfig::wake_speed`], or a moving wall may touch it.
    /// Wall loads on sleepers are still computed, so wall reports stay whole.
    pub fn put_to_sleep(&mut self, keep_awake: impl Fn(&Particles, usize) -> bool) -> usize {
        let p = &mut self.particles;
        for k in 0..p.len() {
            if !keep_awake(p, k) {
                lay_down(p, k);
            }
        }
        self.sleeping = p.asleep.iter().filter(|&&a| a).count();
        self.sleeping
    }

    /// Wakes the sleeping particles for which `wake` is true; returns how many sleep now.
    pub fn wake_where(&mut self, wake: impl Fn(&Particles, usize) -> bool) -> usize {
        let p = &mut self.particles;
        for k in 0..p.len() {
            if p.asleep[k] && wake(p, k) {
                p.asleep[k] = false;
                self.sleeping -= 1;
            }
        }
        self.sleeping
    }

    /// Largest speed of an awake particle, m/s.
    pub fn max_awake_speed(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .filter(|&k| !p.asleep[k])
            .map(|k| p.velocity[k].length_squared())
            .fold(0.0, f64::max)
            .sqrt()
    }

    /// Wakes the sleepers a moving neighbour or wall disturbs (see [`World::put_to_sleep`]).
    /// The set woken depends only on the state, not on how the work is split.
    pub(super) fn wake_where_disturbed(&mut self) {
        // No neighbour can be fast enough: only moving walls can wake anyone, so the pass
        // over every pair and bond is skipped (a held pot, a bed frozen for the incline).
        let speed_wakes = self.config.wake_speed.is_finite();
        if speed_wakes && !self.bonds.is_empty() {
            self.bonds
                .ensure_indexed(&self.particles, self.neighbours.builds);
        }
        let p = &self.particles;
        let limit2 = self.config.wake_speed * self.config.wake_speed;
        let moving = |k: usize| !p.asleep[k] && p.velocity[k].length_squared() > limit2;
        let disturbed = |i: usize, j: usize| match (p.asleep[i], p.asleep[j]) {
            (true, false) if moving(j) => Some(i as u32),
            (false, true) if moving(i) => Some(j as u32),
            _ => None,
        };
        let mut woken: Vec<u32> = Vec::new();
        if speed_wakes {
            woken = self
                .neighbours
                .pairs
                .par_iter()
                .with_min_len(4096)
                .filter_map(|&[i, j]| disturbed(i as usize, j as usize))
                .collect();
            woken.extend(
                self.bonds
                    .intact_ends()
                    .filter_map(|[a, b]| disturbed(a as usize, b as usize)),
            );
        }
        for &(k, w) in &self.wall_contacts.entries {
            let wall = &self.walls[w as usize];
            if p.asleep[k as usize]
                && (wall.linear_velocity != Vec3::ZERO || wall.angular_velocity != Vec3::ZERO)
            {
                woken.push(k);
            }
        }
        self.wake_all(woken.into_iter().map(|k| k as usize));
    }

    /// Puts to sleep, with their motion zeroed, the awake particles that `may_sleep` allows,
    /// that lie outside `near` and move slower than `speed` at their centre and at their
    /// surface (|v| and |ω| R), and returns how many sleep now: the bed a moving body has
    /// left goes back to sleep once it is still. With `near` reaching farther than what
    /// [`World::wake_in`] is given, a particle put back to sleep wakes again only once the
    /// body has come back by the difference, so the two do not take turns on it.
    ///
    /// ```
    /// use dibble::dem::{material::*, particles::Particles, world::*, Vec3};
    /// use dibble::dem::contact::Composed;
    /// use std::sync::Arc;
    /// let mut table = MaterialTable::new();
    /// let m = table.add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42)).unwrap();
    /// let pe = PairElastic::of(table.material(m), table.material(m));
    /// table.set_interaction(m, m, Interaction {
    ///     contact: Arc::new(Composed::hertz_mindlin(pe.effective_youngs, pe.effective_shear, 0.5, 0.4)),
    ///     rolling: None,
    /// });
    /// let mut particles = Particles::new();
    /// for k in 0..10 {
    ///     particles.push(Vec3::new(0.01 * k as f64, 0.0, 0.0), 0.003, m, 1452.0);
    /// }
    /// particles.velocity[9] = Vec3::new(0.0, 0.0, 0.1);
    /// let mut world = World::new(particles, table, vec![], WorldConfig::default()).unwrap();
    /// // Still and outside 35 mm of the first (binned: 40 mm counts as near): ids 5 to 8
    /// // (9 moves).
    /// let near = Proximity::to(&world.particles, |p, k| p.id[k] == 0, 0.035);
    /// assert_eq!(world.sleep_still_outside(&near, 0.01, |_, _| true), 4);
    /// assert!(world.particles.asleep[5] && !world.particles.asleep[4]);
    /// assert!(!world.particles.asleep[9]);
    /// ```
    pub fn sleep_still_outside(
        &mut self,
        near: &Proximity,
        speed: f64,
        may_sleep: impl Fn(&Particles, usize) -> bool + Sync,
    ) -> usize {
        let p = &self.particles;
        let limit2 = speed * speed;
        let still = |k: usize| {
            p.velocity[k].length_squared() < limit2
                && (p.omega[k] * p.radius[k]).length_squared() < limit2
        };
        let sleepers: Vec<usize> = (0..p.len())
            .into_par_iter()
            .with_min_len(2048)
            .filter(|&k| {
                !p.asleep[k] && still(k) && may_sleep(p, k) && !near.contains(p.position[k])
            })
            .collect();
        let p = &mut self.particles;
        for k in sleepers {
            lay_down(p, k);
            self.sleeping += 1;
        }
        self.sleeping
    }

    /// Wakes the listed particles that sleep (a particle may be listed more than once).
    fn wake_all(&mut self, woken: impl IntoIterator<Item = usize>) {
        let p = &mut self.particles;
        for k in woken {
            if p.asleep[k] {
                p.asleep[k] = false;
                self.sleeping -= 1;
            }
        }
    }

    /// Wakes every sleeper whose centre lies within `distance` of the centre of a particle
    /// for which `source` is true (the bed near a falling pot), and returns how many sleep
    /// now. Which sleepers count as near is said by [`Proximity`].
    ///
    /// ```
    /// use dibble::dem::{material::*, particles::Particles, world::*, Vec3};
    /// use dibble::dem::contact::Composed;
    /// use std::sync::Arc;
    /// let mut table = MaterialTable::new();
    /// let m = table.add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42)).unwrap();
    /// let pe = PairElastic::of(table.material(m), table.material(m));
    /// table.set_interaction(m, m, Interaction {
    ///     contact: Arc::new(Composed::hertz_mindlin(pe.effective_youngs, pe.effective_shear, 0.5, 0.4)),
    ///     rolling: None,
    /// });
    /// let mut particles = Particles::new();
    /// for k in 0..10 {
    ///     particles.push(Vec3::new(0.01 * k as f64, 0.0, 0.0), 0.003, m, 1452.0);
    /// }
    /// let mut world = World::new(particles, table, vec![], WorldConfig::default()).unwrap();
    /// // All but the first sleep; wake those within 20 mm of it.
    /// world.put_to_sleep(|p, k| p.id[k] == 0);
    /// assert_eq!(world.wake_near(|p, k| p.id[k] == 0, 0.02), 7);
    /// assert!(!world.particles.asleep[2] && world.particles.asleep[3]);
    /// ```
    pub fn wake_near(
        &mut self,
        source: impl Fn(&Particles, usize) -> bool,
        distance: f64,
    ) -> usize {
        if self.sleeping == 0 {
            return self.sleeping;
        }
        let near = Proximity::to(&self.particles, source, distance);
        self.wake_in(&near)
    }

    /// Wakes every sleeper whose centre `near` contains, and returns how many sleep now.
    pub fn wake_in(&mut self, near: &Proximity) -> usize {
        if self.sleeping == 0 {
            return self.sleeping;
        }
        let p = &self.particles;
        let woken: Vec<usize> = (0..p.len())
            .into_par_iter()
            .with_min_len(2048)
            .filter(|&k| p.asleep[k] && near.contains(p.position[k]))
            .collect();
        self.wake_all(woken);
        self.sleeping
    }
}

/// The points within a distance of a set of particles' centres (the bed near a pot), as
/// [`World::wake_near`] wakes them and a caller may put the rest to sleep. Each source may
/// have its own distance (a pot's pieces disturb less of the bed than the pot).
///
/// A source with distance d is binned into a cube of side d/4, and a point is near when it
/// is within d of an occupied cube: it may count as near up to a cube's diagonal (0.43 d)
/// farther away, never nearer.
pub struct Proximity {
    /// Occupied cubes: lower and upper corner, and the squared distance they reach.
    boxes: Vec<(Vec3, Vec3, f64)>,
    /// For each cell of side `cell`, the boxes whose reach overlaps it.
    cells: FxHashMap<[i64; 3], Vec<u32>>,
    cell: f64,
}

impl Proximity {
    /// The points within `distance` (m) of the particles for which `source` is true; none
    /// when no particle is a source or the distance is not positive.
    pub fn to(p: &Particles, source: impl Fn(&Particles, usize) -> bool, distance: f64) -> Self {
        Self::within(p, |p, k| source(p, k).then_some(distance))
    }

    /// The points within `reach(p, k)` (m) of particle k, for every particle with a reach
    /// (a reach that is not positive counts as none).
    ///
    /// ```
    /// use dibble::dem::{particles::Particles, world::Proximity, Vec3};
    /// let mut p = Particles::new();
    /// p.push(Vec3::ZERO, 0.001, 0, 1000.0);
    /// p.push(Vec3::new(1.0, 0.0, 0.0), 0.001, 0, 1000.0);
    /// let near = Proximity::within(&p, |_, k| Some(if k == 0 { 0.1 } else { 0.01 }));
    /// assert!(near.contains(Vec3::new(0.0, 0.09, 0.0)));
    /// assert!(!near.contains(Vec3::new(1.0, 0.09, 0.0)));
    /// assert!(near.contains(Vec3::new(1.0, 0.009, 0.0)));
    /// ```
    pub fn within(p: &Particles, reach: impl Fn(&Particles, usize) -> Option<f64>) -> Self {
        Self::within_and_around(p, reach, std::iter::empty())
    }

    /// As [`Proximity::within`], and also the points within `reach` of each box given as
    /// `(lower corner, upper corner, reach)` (a moving wall's bounding box): a box with no
    /// positive, finite reach counts as none.
    ///
    /// ```
    /// use dibble::dem::{particles::Particles, world::Proximity, Vec3};
    /// let p = Particles::new();
    /// let jaw = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.1, 0.02, 0.05), 0.01);
    /// let near = Proximity::within_and_around(&p, |_, _| None, [jaw]);
    /// assert!(near.contains(Vec3::new(0.05, 0.029, 0.0)));
    /// assert!(!near.contains(Vec3::new(0.05, 0.031, 0.0)));
    /// ```
    pub fn within_and_around(
        p: &Particles,
        reach: impl Fn(&Particles, usize) -> Option<f64>,
        boxes_around: impl IntoIterator<Item = (Vec3, Vec3, f64)>,
    ) -> Self {
        let mut cubes: FxHashSet<([i64; 3], u64)> = FxHashSet::default();
        for k in 0..p.len() {
            let Some(d) = reach(p, k).filter(|&d| d > 0.0 && d.is_finite()) else {
                continue;
            };
            let c = p.position[k] / (0.25 * d);
            cubes.insert((
                [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64],
                d.to_bits(),
            ));
        }
        // Sorted, so that the boxes (and so the cells' lists) do not depend on hashing.
        let mut cubes: Vec<([i64; 3], u64)> = cubes.into_iter().collect();
        cubes.sort_unstable();
        let boxes: Vec<(Vec3, Vec3, f64)> = cubes
            .iter()
            .map(|&(c, bits)| {
                let d = f64::from_bits(bits);
                let side = 0.25 * d;
                let lo = Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * side;
                (lo, lo + Vec3::splat(side), d * d)
            })
            .chain(
                boxes_around
                    .into_iter()
                    .filter(|b| b.2 > 0.0 && b.2.is_finite())
                    .map(|(lo, hi, d)| (lo, hi, d * d)),
            )
            .collect();
        let cell = boxes
            .iter()
            .map(|b| b.2.sqrt())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let mut cells: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
        let cell_of = |x: f64| (x / cell).floor() as i64;
        for (k, &(lo, hi, d2)) in boxes.iter().enumerate() {
            let d = d2.sqrt();
            let (a, b) = (lo - Vec3::splat(d), hi + Vec3::splat(d));
            for i in cell_of(a.x)..=cell_of(b.x) {
                for j in cell_of(a.y)..=cell_of(b.y) {
                    for l in cell_of(a.z)..=cell_of(b.z) {
                        cells.entry([i, j, l]).or_default().push(k as u32);
                    }
                }
            }
        }
        Self { boxes, cells, cell }
    }

    /// Whether `x` is near the sources.
    pub fn contains(&self, x: Vec3) -> bool {
        if self.boxes.is_empty() {
            return false;
        }
        let c = x / self.cell;
        let key = [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64];
        self.cells.get(&key).is_some_and(|list| {
            list.iter().any(|&k| {
                let (a, b, d2) = self.boxes[k as usize];
                let outside = (a - x).max(x - b).max(Vec3::ZERO);
                outside.length_squared() <= d2
            })
        })
    }
}
