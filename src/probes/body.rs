//! The centre of mass of a body made of particles (a pot, a seedling) and its velocity,
//! looked at after every step. The body is the particles whose stable id is at least
//! `first_id` — bodies are added to a world after the bed, so their ids follow the bed's —
//! and its mass is given (the pot's pieces keep counting after they break off).

use super::{Moment, Probe};
use crate::dem::world::World;
use crate::dem::Vec3;
use crate::io::binary::{Decoder, Encoder};

/// Centre of mass and velocity of the particles with id ≥ `first_id`.
pub struct BodyTracker {
    first_id: u32,
    mass: f64,
    centre: Vec3,
    velocity: Vec3,
}

impl BodyTracker {
    /// A tracker of the particles with id ≥ `first_id`, of total mass `mass` (kg).
    pub fn new(first_id: u32, mass: f64) -> Self {
        Self {
            first_id,
            mass,
            centre: Vec3::ZERO,
            velocity: Vec3::ZERO,
        }
    }

    /// Whether the particle of stable id `id` belongs to the body.
    pub fn holds(&self, id: u32) -> bool {
        id >= self.first_id
    }

    /// The centre of mass at the last look, m.
    pub fn centre(&self) -> Vec3 {
        self.centre
    }

    /// The velocity of the centre of mass at the last look, m/s.
    pub fn velocity(&self) -> Vec3 {
        self.velocity
    }

    /// The body's mass, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }
}

impl Probe for BodyTracker {
    fn observe(&mut self, world: &World, _at: Moment) -> Result<(), String> {
        let p = &world.particles;
        let (mut moment, mut momentum) = (Vec3::ZERO, Vec3::ZERO);
        for k in 0..p.len() {
            if p.id[k] >= self.first_id {
                moment += p.position[k] * p.mass[k];
                momentum += p.velocity[k] * p.mass[k];
            }
        }
        self.centre = moment / self.mass;
        self.velocity = momentum / self.mass;
        Ok(())
    }

    // Looked at afresh after every step: nothing to carry across a checkpoint.
    fn save(&self, _out: &mut Encoder) {}

    fn restore(&mut self, _input: &mut Decoder) -> Result<(), String> {
        Ok(())
    }
}
