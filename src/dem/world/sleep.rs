//! Sleeping particles: a bed at rest that a moving body disturbs only near itself (a drop, a
//! planter pass) need not be stepped where nothing reaches it.
//!
//! A sleeper is neither moved nor loaded; pairs and bonds between two sleepers are not
//! evaluated (their history and loads are kept for when they wake); a pair or bond between a
//! sleeper and an awake particle loads the awake one only, so the sleepers act as a fixed,
//! rough boundary. Sleepers wake, for good, in three ways: a neighbour within the list reach
//! or a bonded neighbour moves faster than [`WorldConfig::wake_speed`]; a moving wall may
//! touch them; or the caller wakes them, by a predicate ([`World::wake_where`]) or by
//! distance to a set of particles ([`World::wake_near`]). Which particles wake depends only
//! on the state, so sleeping keeps runs identical on any number of threads.

use super::World;
#[cfg(doc)]
use super::WorldConfig;
use crate::dem::particles::Particles;
use crate::dem::Vec3;
use rayon::prelude::*;
use rustc_hash::FxHashSet;

impl World {
    /// Puts the particles for which `keep_awake` is false to sleep, with their velocities
    /// zeroed, and returns how many sleep now. Meant for a bed at rest that a moving body
    /// will disturb only near itself (a drop, a planter pass): sleepers are neither moved nor
    /// loaded, pairs and bonds between two sleepers are not evaluated (their history is kept),
    /// and a sleeper wakes, for good, once a neighbour within the list reach or a bonded
    /// neighbour moves faster than [`WorldConfig::wake_speed`], or a moving wall may touch it.
    /// Wall loads on sleepers are still computed, so wall reports stay whole.
    pub fn put_to_sleep(&mut self, keep_awake: impl Fn(&Particles, usize) -> bool) -> usize {
        let p = &mut self.particles;
        for k in 0..p.len() {
            if !keep_awake(p, k) {
                p.asleep[k] = true;
                p.velocity[k] = Vec3::ZERO;
                p.omega[k] = Vec3::ZERO;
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
        let p = &mut self.particles;
        for k in woken {
            if p.asleep[k as usize] {
                p.asleep[k as usize] = false;
                self.sleeping -= 1;
            }
        }
    }

    /// Wakes every sleeper whose centre lies within `distance` of the centre of a particle
    /// for which `source` is true (the bed near a falling pot), and returns how many sleep
    /// now.
    ///
    /// The sources are binned into cubes of side `distance / 4`, and a sleeper wakes when its
    /// centre is within `distance` of an occupied cube: it may wake up to a cube's diagonal
    /// (0.43 × `distance`) early, never late.
    ///
    /// ```
    /// use dibble::dem::{material::*, particles::Particles, world::*, Vec3};
    /// use dibble::dem::contact::hertz_mindlin::HertzMindlin;
    /// use std::sync::Arc;
    /// let mut table = MaterialTable::new();
    /// let m = table.add_material(Material::from_shear("soil", 1452.0, 1e6, 0.42)).unwrap();
    /// let pe = PairElastic::of(table.material(m), table.material(m));
    /// table.set_interaction(m, m, Interaction {
    ///     contact: Arc::new(HertzMindlin::new(pe.effective_youngs, pe.effective_shear, 0.5, 0.4)),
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
        source: impl Fn(&Particles, usize) -> bool + Sync,
        distance: f64,
    ) -> usize {
        if self.sleeping == 0 || distance.is_nan() || distance <= 0.0 {
            return self.sleeping;
        }
        let p = &self.particles;
        let side = 0.25 * distance;
        let cubes: FxHashSet<[i64; 3]> = (0..p.len())
            .filter(|&k| source(p, k))
            .map(|k| {
                let c = p.position[k] / side;
                [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
            })
            .collect();
        if cubes.is_empty() {
            return self.sleeping;
        }
        let boxes: Vec<(Vec3, Vec3)> = cubes
            .iter()
            .map(|c| {
                let lo = Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * side;
                (lo, lo + Vec3::splat(side))
            })
            .collect();
        // Sleepers outside the cubes' bounding box grown by the distance are rejected at once.
        let (mut all_lo, mut all_hi) = boxes[0];
        for &(lo, hi) in &boxes {
            all_lo = all_lo.min(lo);
            all_hi = all_hi.max(hi);
        }
        let grow = Vec3::splat(distance);
        let (all_lo, all_hi) = (all_lo - grow, all_hi + grow);
        let d2 = distance * distance;
        let woken: Vec<usize> = (0..p.len())
            .into_par_iter()
            .with_min_len(2048)
            .filter(|&k| {
                let x = p.position[k];
                p.asleep[k]
                    && x.cmpge(all_lo).all()
                    && x.cmple(all_hi).all()
                    && boxes.iter().any(|&(lo, hi)| {
                        let outside = (lo - x).max(x - hi).max(Vec3::ZERO);
                        outside.length_squared() <= d2
                    })
            })
            .collect();
        let p = &mut self.particles;
        for k in woken {
            p.asleep[k] = false;
            self.sleeping -= 1;
        }
        self.sleeping
    }
}
