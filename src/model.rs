//! Model files: what the world is made of. Materials (density, elastic constants) and, per
//! pair of materials, the contact law composed by role and the rolling law, each sub-model
//! named as registered with its parameters (see [`crate::dem::contact`]). A model is a TOML
//! file (models/*.toml) or a `[model]` table inside a scenario.
//!
//! ```toml
//! [[material]]
//! name = "soil"
//! density = 1452.0
//! shear_modulus = 1.0e6
//! poisson_ratio = 0.42
//!
//! [[interaction]]
//! materials = ["soil", "soil"]
//! law = "hertz_mindlin"      # a preset (the default); or the roles:
//! # normal = "hertz"         # "hertz" (default), "plastic", "hysteretic"
//! # adhesion = "none"        # "none" (default), "jkr"
//! # damping = "viscoelastic" # the default
//! # tangential = "mindlin"   # the default
//! restitution = 0.45
//! static_friction = 0.4
//! rolling = "epsd2"          # "none" (default), "constant_torque", "epsd", "epsd2"
//! rolling_friction = 0.3
//!
//! [[interaction]]            # one entry may serve several pairs
//! materials = [["pot", "soil"], ["pot", "steel"]]
//! # ...
//! ```
//!
//! Each unordered pair of materials is given by at most one `[[interaction]]`; a pair given
//! twice is an error naming both entries. A pair given by none is allowed: the world stops
//! with an error if two particles (or a particle and a wall) of that pair ever touch.

use crate::dem::contact::registry::read_rolling;
use crate::dem::contact::{LawContext, ParamReader, RoleChoice};
use crate::dem::material::{Interaction, Material, MaterialTable, PairElastic};
use serde::Deserialize;
use std::path::Path;
use std::sync::Arc;

/// One `[[material]]` entry.
#[derive(Clone, Debug, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Name the rest of the files use.
    pub name: String,
    /// Solid density, kg/m³.
    pub density: f64,
    /// Shear modulus G, Pa (give this or `youngs_modulus`).
    pub shear_modulus: Option<f64>,
    /// Young's modulus E, Pa.
    pub youngs_modulus: Option<f64>,
    /// Poisson ratio ν.
    pub poisson_ratio: f64,
}

/// The raw model: materials typed, interactions kept as tables for their laws to read.
#[derive(Clone, Debug, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Materials.
    #[serde(default)]
    pub material: Vec<MaterialSpec>,
    /// Interactions, one table per material pair.
    #[serde(default)]
    pub interaction: Vec<toml::Table>,
    /// Bonds formed between particles of a material pair when an experiment bonds a body.
    #[serde(default)]
    pub bond: Vec<BondSpec>,
}

/// One `[[bond]]` entry: parallel-bond parameters for a pair of materials.
#[derive(Clone, Debug, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct BondSpec {
    /// The two materials.
    pub materials: [String; 2],
    /// Normal stiffness per unit area S_n^b, N/m³.
    pub normal_stiffness: f64,
    /// Shear stiffness per unit area S_t^b, N/m³.
    pub shear_stiffness: f64,
    /// Tensile strength σ_c, Pa.
    pub tensile_strength: f64,
    /// Shear strength τ_c, Pa.
    pub shear_strength: f64,
    /// Bond disk radius R_B, m (give this or `radius_ratio`).
    pub radius: Option<f64>,
    /// Bond disk radius as a multiple of the smaller particle radius.
    pub radius_ratio: Option<f64>,
    /// Fraction of critical damping of each bond spring (default 0: purely elastic).
    #[serde(default)]
    pub damping_ratio: f64,
    /// Restitution of the normal spring in compression (default 1: elastic; below 1 it unloads
    /// stiffer and keeps a permanent set, like a soil that compacts).
    #[serde(default = "elastic_bond")]
    pub compression_restitution: f64,
    /// Tensile yield stress, Pa (default: none; below `tensile_strength` the bond flows
    /// plastically in tension and bending instead of storing the stretch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensile_yield: Option<f64>,
    /// Shear yield stress, Pa (default: none), as `tensile_yield` for shear and twist.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shear_yield: Option<f64>,
    /// Plastic displacement at which a yielded bond tears, m (default: the bond radius).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plastic_limit: Option<f64>,
}

fn elastic_bond() -> f64 {
    1.0
}

impl ModelSpec {
    /// Bond parameters per material pair (both orders), validated; `origin` names the file.
    pub fn bond_params(
        &self,
        table: &MaterialTable,
        origin: &str,
    ) -> Result<Vec<(u16, u16, crate::dem::bonds::BondParams)>, String> {
        use crate::dem::bonds::BondParams;
        let mut out = Vec::new();
        for (k, b) in self.bond.iter().enumerate() {
            let at = format!("{origin}: [[bond]] #{}", k + 1);
            let find = |name: &str| {
                table
                    .index_of(name)
                    .ok_or_else(|| format!("{at}: key 'materials': unknown material \"{name}\""))
            };
            let (a, c) = (find(&b.materials[0])?, find(&b.materials[1])?);
            let params = match (b.radius, b.radius_ratio) {
                (Some(r), None) => BondParams::new(
                    b.normal_stiffness,
                    b.shear_stiffness,
                    b.tensile_strength,
                    b.shear_strength,
                    r,
                ),
                (None, Some(q)) => BondParams::with_radius_ratio(
                    b.normal_stiffness,
                    b.shear_stiffness,
                    b.tensile_strength,
                    b.shear_strength,
                    q,
                ),
                _ => {
                    return Err(format!(
                        "{at}: give exactly one of 'radius' (m) and 'radius_ratio'"
                    ))
                }
            }
            .with_damping(b.damping_ratio)
            .with_compression_restitution(b.compression_restitution)
            .with_yield(
                b.tensile_yield.unwrap_or(f64::INFINITY),
                b.shear_yield.unwrap_or(f64::INFINITY),
                b.plastic_limit,
            );
            params.validate().map_err(|e| format!("{at}: {e}"))?;
            out.push((a, c, params));
            out.push((c, a, params));
        }
        Ok(out)
    }
}

impl ModelSpec {
    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read model file: {e}", path.display()))?;
        toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Validates the model and builds the material table; `origin` names the file (or
    /// scenario table) in error messages.
    pub fn build(&self, origin: &str) -> Result<MaterialTable, String> {
        let mut table = MaterialTable::new();
        for (k, m) in self.material.iter().enumerate() {
            let at = format!("{origin}: [[material]] #{} ('{}')", k + 1, m.name);
            if m.name.is_empty() {
                return Err(format!("{at}: key 'name': expected a non-empty name"));
            }
            if !(m.density > 0.0 && m.density.is_finite()) {
                return Err(format!(
                    "{at}: key 'density': found {}, expected a value > 0 (kg/m³)",
                    m.density
                ));
            }
            if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
                return Err(format!(
                    "{at}: key 'poisson_ratio': found {}, expected a value in (-1, 0.5)",
                    m.poisson_ratio
                ));
            }
            let material = match (m.shear_modulus, m.youngs_modulus) {
                (Some(g), None) if g > 0.0 && g.is_finite() => {
                    Material::from_shear(&m.name, m.density, g, m.poisson_ratio)
                }
                (None, Some(e)) if e > 0.0 && e.is_finite() => {
                    Material::from_youngs(&m.name, m.density, e, m.poisson_ratio)
                }
                (Some(_), Some(_)) => {
                    return Err(format!(
                        "{at}: give either 'shear_modulus' or 'youngs_modulus', not both"
                    ))
                }
                (None, None) => {
                    return Err(format!(
                        "{at}: key 'shear_modulus' (or 'youngs_modulus'): missing; expected a modulus in Pa"
                    ))
                }
                (g, e) => {
                    return Err(format!(
                        "{at}: modulus: found {:?}, expected a value > 0 (Pa)",
                        g.or(e)
                    ))
                }
            };
            table
                .add_material(material)
                .map_err(|e| format!("{at}: {e}"))?;
        }
        // Which entry gave each unordered pair, to refuse a pair given twice.
        let mut given: std::collections::BTreeMap<(u16, u16), usize> = Default::default();
        for (k, raw) in self.interaction.iter().enumerate() {
            let pairs = interaction_pairs(raw, &table, origin, k)?;
            for &(a, b) in &pairs {
                let at = format!(
                    "{origin}: [[interaction]] #{} ({}–{})",
                    k + 1,
                    table.material(a).name,
                    table.material(b).name
                );
                if let Some(first) = given.insert((a.min(b), a.max(b)), k) {
                    let by = if first == k {
                        "twice in this entry".to_string()
                    } else {
                        format!("already by [[interaction]] #{}", first + 1)
                    };
                    return Err(format!(
                        "{at}: key 'materials': the pair {}–{} is given {by}; expected each pair of materials in one [[interaction]] only",
                        table.material(a).name,
                        table.material(b).name
                    ));
                }
                let mut reader = ParamReader::new(raw.clone(), at);
                reader.mark_used("materials");
                let ctx = LawContext {
                    material_a: table.material(a),
                    material_b: table.material(b),
                    elastic: PairElastic::of(table.material(a), table.material(b)),
                };
                let contact = RoleChoice::read(&mut reader)?
                    .build(&ctx, &mut reader)?
                    .into_law();
                let rolling = read_rolling(&ctx, &mut reader)?.map(Arc::from);
                reader.finish()?;
                table.set_interaction(a, b, Interaction { contact, rolling });
            }
        }
        Ok(table)
    }
}

/// The pairs an `[[interaction]]` names: `materials = ["a", "b"]` or
/// `materials = [["a", "b"], ["a", "c"], …]`.
fn interaction_pairs(
    raw: &toml::Table,
    table: &MaterialTable,
    origin: &str,
    k: usize,
) -> Result<Vec<(u16, u16)>, String> {
    let at = format!("{origin}: [[interaction]] #{}", k + 1);
    let expected = "expected two material names, e.g. [\"pot\", \"soil\"], or a list of such pairs, e.g. [[\"pot\", \"soil\"], [\"pot\", \"steel\"]]";
    let pair_of = |v: &toml::Value| -> Option<[String; 2]> {
        match v.as_array()?.as_slice() {
            [a, b] => Some([a.as_str()?.to_string(), b.as_str()?.to_string()]),
            _ => None,
        }
    };
    let names: Vec<[String; 2]> = match raw.get("materials") {
        Some(v @ toml::Value::Array(a)) if a.iter().all(|x| x.is_str()) => {
            pair_of(v).into_iter().collect()
        }
        Some(toml::Value::Array(a)) if a.iter().all(|x| x.is_array()) => a
            .iter()
            .map(pair_of)
            .collect::<Option<Vec<_>>>()
            .unwrap_or_default(),
        _ => Vec::new(),
    };
    let found = match raw.get("materials") {
        None => "missing".to_string(),
        Some(v) => format!("found {v}"),
    };
    if names.is_empty() {
        return Err(format!("{at}: key 'materials': {found}, {expected}"));
    }
    let find = |name: &str| {
        table.index_of(name).ok_or_else(|| {
            let known: Vec<&str> = table.materials().iter().map(|m| m.name.as_str()).collect();
            format!("{at}: key 'materials': unknown material \"{name}\", expected one of {known:?}")
        })
    };
    names
        .iter()
        .map(|[a, b]| Ok((find(a)?, find(b)?)))
        .collect()
}
