//! Materials (elastic constants and density) and the per-material-pair interaction table.
//!
//! A material is what a particle or a wall is made of. An interaction is what happens when two
//! materials touch: the contact law (composed by role, see [`super::contact`]) with its
//! coefficients (restitution, friction, …) and an optional rolling-resistance law, chosen per
//! unordered pair of materials. A pair may have none, as long as its particles never touch:
//! the world stops with an error when they do.

use super::contact::{ContactLaw, RollingLaw};
use std::sync::Arc;

/// Elastic constants and density of one material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name used by input files to refer to this material.
    pub name: String,
    /// Density of the solid, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson ratio.
    pub poisson_ratio: f64,
}

impl Material {
    /// A material from its Young's modulus.
    pub fn from_youngs(name: &str, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> Self {
        Self {
            name: name.to_string(),
            density,
            youngs_modulus,
            poisson_ratio,
        }
    }

    /// A material from its shear modulus, E = 2 G (1 + ν).
    pub fn from_shear(name: &str, density: f64, shear_modulus: f64, poisson_ratio: f64) -> Self {
        Self::from_youngs(
            name,
            density,
            2.0 * shear_modulus * (1.0 + poisson_ratio),
            poisson_ratio,
        )
    }

    /// Shear modulus G = E / (2 (1 + ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
}

/// Effective elastic constants of a pair of materials (Hertz theory).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairElastic {
    /// 1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j.
    pub effective_youngs: f64,
    /// 1/G* = (2−ν_i)/G_i + (2−ν_j)/G_j.
    pub effective_shear: f64,
}

impl PairElastic {
    /// Effective constants of materials `a` and `b`.
    pub fn of(a: &Material, b: &Material) -> Self {
        let inv_e = (1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus
            + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus;
        let inv_g = (2.0 - a.poisson_ratio) / a.shear_modulus()
            + (2.0 - b.poisson_ratio) / b.shear_modulus();
        Self {
            effective_youngs: 1.0 / inv_e,
            effective_shear: 1.0 / inv_g,
        }
    }
}

/// The laws acting between one pair of materials.
#[derive(Clone)]
pub struct Interaction {
    /// Normal and tangential contact law.
    pub contact: Arc<dyn ContactLaw>,
    /// Rolling resistance, if any.
    pub rolling: Option<Arc<dyn RollingLaw>>,
}

/// Materials and the symmetric table of interactions between them.
#[derive(Clone, Default)]
pub struct MaterialTable {
    materials: Vec<Material>,
    interactions: Vec<Option<Interaction>>,
}

impl MaterialTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a material and returns its index. Names must be unique.
    pub fn add_material(&mut self, material: Material) -> Result<u16, String> {
        if self.index_of(&material.name).is_some() {
            return Err(format!("material '{}' is defined twice", material.name));
        }
        let n = self.materials.len();
        let mut table = vec![None; (n + 1) * (n + 1)];
        for a in 0..n {
            for b in 0..n {
                table[a * (n + 1) + b] = self.interactions[a * n + b].clone();
            }
        }
        self.materials.push(material);
        self.interactions = table;
        Ok(n as u16)
    }

    /// Index of the material called `name`.
    pub fn index_of(&self, name: &str) -> Option<u16> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .map(|i| i as u16)
    }

    /// The material at `index`.
    pub fn material(&self, index: u16) -> &Material {
        &self.materials[index as usize]
    }

    /// All materials in index order.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// Sets the interaction between materials `a` and `b` (both orders).
    pub fn set_interaction(&mut self, a: u16, b: u16, interaction: Interaction) {
        let n = self.materials.len();
        self.interactions[a as usize * n + b as usize] = Some(interaction.clone());
        self.interactions[b as usize * n + a as usize] = Some(interaction);
    }

    /// The interaction between materials `a` and `b`, if one was defined (none: the pair must
    /// never touch).
    #[inline]
    pub fn interaction(&self, a: u16, b: u16) -> Option<&Interaction> {
        self.interactions[a as usize * self.materials.len() + b as usize].as_ref()
    }

    /// Largest separation (gap between surfaces) at which any pair still interacts, for
    /// particles no larger than `max_radius`: the neighbour search must reach this far.
    pub fn max_interaction_gap(&self, max_radius: f64) -> f64 {
        self.interactions
            .iter()
            .flatten()
            .map(|i| i.contact.max_gap(max_radius))
            .fold(0.0, f64::max)
    }
}
