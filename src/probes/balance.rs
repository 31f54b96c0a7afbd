//! The balance of the study's drop test: what still holds to the seedling's root ball. The
//! anchor (stem and root ball) is a set of particles; everything of the body still joined to
//! it through intact bonds is weighed, and the rest of the body's mass is the matrix loss.

use crate::dem::world::World;
use crate::dem::Vec3;

/// What the balance read.
#[derive(Clone, Copy, Debug)]
pub struct Weighing {
    /// Mass of the body still bonded to the anchor, kg (not counting what the anchor carries
    /// that is not the body's).
    pub held_mass: f64,
    /// Centre of mass of what is held, m (the origin when nothing is).
    pub held_centre: Vec3,
    /// Mass no longer held, as a percentage of the body's mass.
    pub loss_pct: f64,
}

/// Weighs the body made of the particles with id ≥ `first_id` by what stays bonded to
/// `anchor` (stable ids).
#[derive(Clone, Debug)]
pub struct Balance {
    anchor: Vec<u32>,
    first_id: u32,
    body_mass: f64,
    /// Mass the anchor carries that is not the body's (a seedling's shoot), kg.
    carried_mass: f64,
}

impl Balance {
    /// A balance for the body of mass `body_mass` (kg) whose particles have ids ≥
    /// `first_id`, held by the particles `anchor`.
    pub fn new(anchor: Vec<u32>, first_id: u32, body_mass: f64) -> Self {
        Self {
            anchor,
            first_id,
            body_mass,
            carried_mass: 0.0,
        }
    }

    /// The same balance for an anchor that also carries `mass` kg that is not the body's
    /// (the shoot of a whole seedling, added to the anchor's particles): it is taken off
    /// what is held, as the study's balance weighed the substrate alone.
    pub fn carrying(mut self, mass: f64) -> Self {
        self.carried_mass = mass;
        self
    }

    /// Stable ids of the anchor.
    pub fn anchor(&self) -> &[u32] {
        &self.anchor
    }

    /// Weighs what is still bonded to the anchor in `world`.
    pub fn weigh(&self, world: &World) -> Weighing {
        let held = world.bonded_components(&self.anchor);
        let index = world.particles.index_of_ids();
        let (mut held_mass, mut held_moment) = (0.0, Vec3::ZERO);
        for k in held
            .iter()
            .filter(|&&id| id >= self.first_id)
            .filter_map(|&id| index.get(id as usize).copied().flatten())
        {
            let m = world.particles.mass[k as usize];
            held_mass += m;
            held_moment += world.particles.position[k as usize] * m;
        }
        let held_centre = held_moment / held_mass.max(f64::MIN_POSITIVE);
        let held_mass = (held_mass - self.carried_mass).max(0.0);
        Weighing {
            held_mass,
            held_centre,
            loss_pct: 100.0 * (self.body_mass - held_mass) / self.body_mass,
        }
    }
}
