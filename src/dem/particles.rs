//! Spherical particles in struct-of-arrays form: one vector per quantity, so the force and
//! integration loops stream through memory. Each particle has a stable `id` that survives
//! reordering; contact and bond history is keyed by it, never by the array index.

use super::Vec3;

/// All particles of a simulation.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Stable identifier (index at creation).
    pub id: Vec<u32>,
    /// Material index into the material table.
    pub material: Vec<u16>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1 / mass (0 for a particle held fixed).
    pub inv_mass: Vec<f64>,
    /// Moment of inertia 2/5 m R², kg m².
    pub inertia: Vec<f64>,
    /// 1 / inertia (0 for a particle held fixed).
    pub inv_inertia: Vec<f64>,
    /// Centre position, m.
    pub position: Vec<Vec3>,
    /// Velocity, m/s.
    pub velocity: Vec<Vec3>,
    /// Angular velocity, rad/s.
    pub omega: Vec<Vec3>,
    /// Total force of the last force evaluation, N.
    pub force: Vec<Vec3>,
    /// Total torque of the last force evaluation, N m.
    pub torque: Vec<Vec3>,
    /// Asleep: at rest and left out of the step until a moving neighbour wakes it (see
    /// [`crate::dem::world::World::put_to_sleep`]).
    pub asleep: Vec<bool>,
    /// Multiple time stepping: the position at the last slow evaluation, m, and the rotation
    /// (Σ ω dt) since it, rad; from them the slow pairs and bonds see the mean motion over
    /// their step (see [`crate::dem::slow`]).
    pub slow_anchor: Vec<Vec3>,
    /// See `slow_anchor`.
    pub slow_turn: Vec<Vec3>,
    /// Multiple time stepping: whether the particle is slow now and was over the last slow
    /// step (bits of [`crate::dem::slow`]; drawn at every slow evaluation).
    pub slow_class: Vec<u8>,
}

impl Particles {
    /// No particles.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Makes the particle at index `k` heavier by `extra` kg (it carries mass that is not its
    /// own, e.g. a seedling's shoot on its root ball), its moment of inertia that of a
    /// uniform sphere of the new mass.
    pub fn add_mass(&mut self, k: usize, extra: f64) {
        let mass = self.mass[k] + extra;
        let inertia = 0.4 * mass * self.radius[k] * self.radius[k];
        // A particle held fixed stays fixed.
        let held = self.inv_mass[k] == 0.0;
        self.mass[k] = mass;
        self.inertia[k] = inertia;
        if !held {
            self.inv_mass[k] = 1.0 / mass;
            self.inv_inertia[k] = 1.0 / inertia;
        }
    }

    /// Adds a sphere at rest and returns its stable id.
    pub fn push(&mut self, position: Vec3, radius: f64, material: u16, density: f64) -> u32 {
        let id = self.id.len() as u32;
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let inertia = 0.4 * mass * radius * radius;
        self.id.push(id);
        self.material.push(material);
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inertia.push(inertia);
        self.inv_inertia.push(1.0 / inertia);
        self.position.push(position);
        self.velocity.push(Vec3::ZERO);
        self.omega.push(Vec3::ZERO);
        self.force.push(Vec3::ZERO);
        self.torque.push(Vec3::ZERO);
        self.asleep.push(false);
        self.slow_anchor.push(position);
        self.slow_turn.push(Vec3::ZERO);
        self.slow_class.push(0);
        id
    }

    /// Holds particle `index` fixed in space (infinite mass and inertia).
    pub fn fix(&mut self, index: usize) {
        self.inv_mass[index] = 0.0;
        self.inv_inertia[index] = 0.0;
        self.velocity[index] = Vec3::ZERO;
        self.omega[index] = Vec3::ZERO;
    }

    /// Reorders every array so that new index k holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let old = std::mem::take(v);
            *v = order.iter().map(|&k| old[k as usize]).collect();
        }
        apply(&mut self.id, order);
        apply(&mut self.material, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.inertia, order);
        apply(&mut self.inv_inertia, order);
        apply(&mut self.position, order);
        apply(&mut self.velocity, order);
        apply(&mut self.omega, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        apply(&mut self.asleep, order);
        apply(&mut self.slow_anchor, order);
        apply(&mut self.slow_turn, order);
        apply(&mut self.slow_class, order);
    }

    /// Array index of every stable id (`None` where the id no longer exists).
    pub fn index_of_ids(&self) -> Vec<Option<u32>> {
        let max = self.id.iter().copied().max().map_or(0, |m| m as usize + 1);
        let mut map = vec![None; max];
        for (k, &id) in self.id.iter().enumerate() {
            map[id as usize] = Some(k as u32);
        }
        map
    }

    /// Largest radius (0 when empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Translational plus rotational kinetic energy, summed in index order.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let mut trans = 0.0;
        let mut rot = 0.0;
        for k in 0..self.len() {
            if self.inv_mass[k] == 0.0 {
                continue;
            }
            trans += 0.5 * self.mass[k] * self.velocity[k].length_squared();
            rot += 0.5 * self.inertia[k] * self.omega[k].length_squared();
        }
        (trans, rot)
    }
}
