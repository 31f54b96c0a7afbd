//! The complete dynamic state of a [`World`], for checkpoints: everything a step reads that
//! is not rebuilt from the scenario, so that a world restored from it continues bit for bit
//! as the original would have.
//!
//! Stored: the particles in their current order (reordering changed it), with the forces and
//! torques of the last evaluation that the next half kick uses; the neighbour list with its
//! contact histories, incidence lists, reference positions and build count (the skin test and
//! the Morton reorder cadence read them); the wall candidate list with its histories; wall
//! poses, velocities, loads and motion bounds; every bond with its loads and breakage; time,
//! step counter, the lazily-done first force evaluation, the energy ledger, the config, and
//! the pace of the last evaluation's quickest contacts with the count of sub-steps (the next
//! step's split reads the pace).
//!
//! Not stored, because the next step recomputes it before reading it: the pair load buffer and
//! its activity flags, the bond index lists (looked up again from the stable ids, giving the
//! same lists), and the wall contact loads' sums on the walls. Materials, wall geometry, the
//! per-material gap and pace tables and the timings come from the scenario or the clock.
//!
//! `save_state` destructures the world field by field, so that a field added to [`World`]
//! does not compile until someone decides here whether checkpoints must carry it.

use super::{AdaptiveStep, ContactPace, SlowForces, SubstepStats, World, WorldConfig};
use crate::dem::bonds::{Bond, BondProperties, BreakMode, Breakage};
use crate::dem::contact::ContactHistory;
use crate::dem::particles::Particles;
use crate::dem::walls::{WallContactLoad, WallContacts};
use crate::dem::world::guards::{DomainBox, EnergyGuard, GuardConfig};
use crate::io::binary::{Decoder, Encoder, Persist};
use crate::persist_fields;

persist_fields!(Particles {
    id,
    material,
    radius,
    mass,
    inv_mass,
    inertia,
    inv_inertia,
    position,
    velocity,
    omega,
    force,
    torque,
    asleep,
    slow_anchor,
    slow_turn,
    slow_class,
});
persist_fields!(ContactHistory {
    tangential,
    rolling,
    flags,
    impact_speed,
    max_overlap
});
persist_fields!(WallContactLoad {
    force,
    torque,
    wall_torque
});
persist_fields!(WallContacts {
    entries,
    history,
    loads,
    offsets
});
persist_fields!(BondProperties {
    normal_stiffness,
    shear_stiffness,
    tensile_strength,
    shear_strength,
    radius,
    damping_ratio,
    compression_restitution,
    tensile_yield,
    shear_yield,
    plastic_limit,
});
persist_fields!(Breakage {
    step,
    time,
    mode,
    tensile_stress,
    shear_stress,
});
persist_fields!(Bond {
    ids,
    properties,
    normal_force,
    shear_force,
    twist_moment,
    bending_moment,
    normal,
    max_compression,
    plastic_displacement,
    broken,
});
persist_fields!(DomainBox { min, max });
persist_fields!(EnergyGuard {
    tolerance,
    allowance_j
});
persist_fields!(GuardConfig { domain, energy });
persist_fields!(WorldConfig {
    dt,
    gravity,
    skin,
    reorder_every,
    guard_every,
    max_overlap_ratio,
    wake_speed,
    guards,
    slow_forces,
    adaptive,
});
persist_fields!(AdaptiveStep {
    steps_per_contact,
    max_substeps
});
persist_fields!(ContactPace { impact, stiffness });
persist_fields!(SubstepStats {
    steps,
    substeps,
    split_steps,
    most,
    capped_steps
});
persist_fields!(SlowForces {
    materials,
    ratio,
    layers
});

impl Persist for BreakMode {
    fn save(&self, out: &mut Encoder) {
        (*self as u8).save(out);
    }
    fn load(input: &mut Decoder) -> Result<Self, String> {
        let at = input.position();
        match u8::load(input)? {
            0 => Ok(BreakMode::Tension),
            1 => Ok(BreakMode::Shear),
            m => Err(format!("corrupt bond break mode {m} at byte {at}")),
        }
    }
}

/// The moving part of one wall; its geometry and name come from the scenario.
struct WallState {
    name: String,
    pose: parry3d_f64::math::Pose,
    linear_velocity: crate::dem::Vec3,
    angular_velocity: crate::dem::Vec3,
    force: crate::dem::Vec3,
    torque: crate::dem::Vec3,
    moved: f64,
    extent: f64,
}
persist_fields!(WallState {
    name,
    pose,
    linear_velocity,
    angular_velocity,
    force,
    torque,
    moved,
    extent,
});

impl World {
    /// Writes the dynamic state (see the module notes).
    pub fn save_state(&self, out: &mut Encoder) {
        let World {
            particles,
            materials,
            walls,
            neighbours,
            wall_contacts,
            config,
            time,
            step_count,
            timings: _,
            bonds,
            sleeping,
            pair_loads: _,
            pair_active: _,
            gap_table: _,
            missing_pair: _,
            missing_wall: _,
            reach,
            ready,
            builds_at_last_reorder,
            energy,
            slow_anchored_at,
            slow_velocity: _,
            slow_omega: _,
            slow_generation: _,
            fast_pairs: _,
            fast_pairs_key: _,
            touches_fast: _,
            touches_fast_key: _,
            pace_table: _,
            pace,
            whole_step: _,
            substep_stats,
        } = self;
        let material_names: Vec<String> = materials
            .materials()
            .iter()
            .map(|m| m.name.clone())
            .collect();
        material_names.save(out);
        config.save(out);
        reach.save(out);
        time.save(out);
        step_count.save(out);
        ready.save(out);
        builds_at_last_reorder.save(out);
        energy.save(out);
        slow_anchored_at.save(out);
        sleeping.save(out);
        pace.save(out);
        substep_stats.save(out);
        particles.save(out);
        neighbours.save(out);
        wall_contacts.save(out);
        let wall_states: Vec<WallState> = walls
            .iter()
            .map(|w| WallState {
                name: w.name.clone(),
                pose: w.pose,
                linear_velocity: w.linear_velocity,
                angular_velocity: w.angular_velocity,
                force: w.force,
                torque: w.torque,
                moved: w.moved,
                extent: w.extent,
            })
            .collect();
        wall_states.save(out);
        bonds.bonds().save(out);
    }

    /// Replaces the dynamic state with one written by [`World::save_state`] of a world built
    /// from the same scenario; fails, leaving the world unusable, when materials, walls or
    /// particle counts do not match.
    pub fn restore_state(&mut self, input: &mut Decoder) -> Result<(), String> {
        let names = Vec::<String>::load(input)?;
        let ours: Vec<&str> = self
            .materials
            .materials()
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        if names != ours {
            return Err(format!(
                "the checkpoint's materials {names:?} differ from the scenario's {ours:?}"
            ));
        }
        self.config = WorldConfig::load(input)?;
        self.reach = f64::load(input)?;
        self.time = f64::load(input)?;
        self.step_count = u64::load(input)?;
        self.ready = bool::load(input)?;
        self.builds_at_last_reorder = u64::load(input)?;
        self.energy = Persist::load(input)?;
        self.slow_anchored_at = Persist::load(input)?;
        self.sleeping = Persist::load(input)?;
        self.pace = Persist::load(input)?;
        self.substep_stats = Persist::load(input)?;
        let particles = Particles::load(input)?;
        if particles.len() != self.particles.len() {
            return Err(format!(
                "the checkpoint holds {} particles, the scenario builds {}",
                particles.len(),
                self.particles.len()
            ));
        }
        self.particles = particles;
        self.neighbours = Persist::load(input)?;
        self.wall_contacts = Persist::load(input)?;
        let wall_states = Vec::<WallState>::load(input)?;
        let names: Vec<&str> = wall_states.iter().map(|w| w.name.as_str()).collect();
        let ours: Vec<&str> = self.walls.iter().map(|w| w.name.as_str()).collect();
        if names != ours {
            return Err(format!(
                "the checkpoint's walls {names:?} differ from the scenario's {ours:?}"
            ));
        }
        for (wall, state) in self.walls.iter_mut().zip(wall_states) {
            wall.set_motion(state.pose, state.linear_velocity, state.angular_velocity);
            wall.force = state.force;
            wall.torque = state.torque;
            wall.moved = state.moved;
            wall.extent = state.extent;
        }
        let bonds = Vec::<Bond>::load(input)?;
        self.bonds.clear();
        self.bonds.add(bonds);
        // Slots for the pair loads; every one is written before it is read.
        self.pair_loads.clear();
        self.pair_active.clear();
        // The lists drawn from the slow classes are drawn again from the loaded ones.
        self.slow_generation += 1;
        self.fast_pairs_key = None;
        self.touches_fast_key = None;
        Ok(())
    }
}
