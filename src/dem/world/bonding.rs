//! Forming bonds in a world and reading its bonded bodies: which pairs get a bond (by
//! distance and by the materials' bond parameters), the step's bond loads, and the parts
//! of a body still held together. The bond model itself is in [`crate::dem::bonds`].

use super::{SlowPass, World};
use crate::dem::bonds::{Bond, BondParams};
use crate::dem::neighbours::{HistoryCarry, NeighbourList, Pair};

impl World {
    /// Bonds every pair closer than `contact_radius_factor` × (R_i + R_j) whose materials get
    /// `Some(params)` from `params_for`; pairs already bonded are skipped. Returns the number
    /// of new bonds.
    ///
    /// # Panics
    /// If the factor is not positive or `params_for` returns invalid parameters.
    pub fn form_bonds(
        &mut self,
        params_for: impl Fn(u16, u16) -> Option<BondParams>,
        contact_radius_factor: f64,
    ) -> usize {
        self.form_bonds_where(params_for, contact_radius_factor, |_, _| true)
    }

    /// As [`World::form_bonds`], but only for pairs whose stable ids (smaller first) pass
    /// `include`: to bond one body (a pot) while a neighbouring one (the soil bed) is bonded
    /// separately with other parameters, and never across the two.
    ///
    /// # Panics
    /// If the factor is not positive or `params_for` returns invalid parameters.
    pub fn form_bonds_where(
        &mut self,
        params_for: impl Fn(u16, u16) -> Option<BondParams>,
        contact_radius_factor: f64,
        include: impl Fn(u32, u32) -> bool,
    ) -> usize {
        assert!(
            contact_radius_factor > 0.0 && contact_radius_factor.is_finite(),
            "bond contact radius factor must be > 0, found {contact_radius_factor}"
        );
        if self.particles.is_empty() {
            return 0;
        }
        self.refresh_lists();
        // The pair list reaches at least a skin beyond touching; a wider bonding radius needs
        // its own list.
        let needed = (contact_radius_factor - 1.0).max(0.0) * 2.0 * self.particles.max_radius();
        let wider;
        let pairs: &[Pair] = if needed <= self.config.skin {
            &self.neighbours.pairs
        } else {
            let mut list = NeighbourList::default();
            list.build(&self.particles, needed * 1.001, &HistoryCarry::SameIndices);
            wider = list;
            &wider.pairs
        };
        let p = &self.particles;
        let mut formed: Vec<Bond> = pairs
            .iter()
            .filter_map(|&[i, j]| {
                let (i, j) = (i as usize, j as usize);
                let (first, second) = if p.id[i] < p.id[j] { (i, j) } else { (j, i) };
                let ids = [p.id[first], p.id[second]];
                if !include(ids[0], ids[1]) {
                    return None;
                }
                let d = p.position[second] - p.position[first];
                let dist = d.length();
                let reach = contact_radius_factor * (p.radius[first] + p.radius[second]);
                if !(dist < reach && dist > 0.0) {
                    return None;
                }
                let params = params_for(p.material[first], p.material[second])?;
                if let Err(e) = params.validate() {
                    panic!("invalid bond parameters for particles {ids:?}: {e}");
                }
                let properties = params.resolve(p.radius[first], p.radius[second]);
                Some(Bond::new(ids, properties, d / dist))
            })
            .collect();
        // Bond order (and so summation order) must not depend on the particle order.
        formed.sort_unstable_by_key(|b| b.ids);
        self.bonds.add(formed)
    }

    /// Bond loads for the current state; `advance`: as part of a step (the bonds take the
    /// step's increments), otherwise only evaluated.
    pub(crate) fn compute_bond_loads(&mut self, advance: bool, steps: u64) {
        let (dt, step) = if advance {
            (self.config.dt, self.step_count + 1)
        } else {
            (0.0, self.step_count)
        };
        let time = self.time + dt;
        let builds = self.neighbours.builds;
        let slow = super::slow_pass(
            self.config.slow_forces.as_ref(),
            self.config.dt,
            steps,
            &self.particles.slow_class,
            self.slow_generation,
        );
        // Without advancing, a slow bond only has its load evaluated, as a fast one.
        let slow = SlowPass {
            dt: if advance { slow.dt } else { 0.0 },
            ..slow
        };
        let slow_motion = (&self.slow_velocity[..], &self.slow_omega[..]);
        self.bonds
            .compute_loads(&self.particles, builds, dt, step, time, slow, slow_motion);
    }

    /// Stable ids of all particles connected to `seed_ids` through intact bonds (seeds
    /// included), ascending: the part of a bonded body that is still held together with them.
    pub fn bonded_components(&self, seed_ids: &[u32]) -> Vec<u32> {
        self.bonds.bonded_components(seed_ids)
    }
}
