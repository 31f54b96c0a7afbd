//! A yielding pot: the substrate of the root ball flows plastically under the impact instead
//! of storing it in its bonds and giving it back in the rebound.

use super::{pair_entry_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let stress = values["substrate_yield_kpa"] * 1e3;
    let bond = pair_entry_mut(root, "bond", "pot", "pot")?;
    set(bond, "tensile_yield", stress);
    set(bond, "shear_yield", stress);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "yielding_pot",
        summary: "The pot's substrate yields: the pot–pot bonds are elastic–perfectly plastic in tension, bending, shear and twist at a yield stress below their strength (tensile_yield, shear_yield), keep the set and tear after a plastic displacement of the bond radius. A wet, loosely packed root ball deforms for good where it lands: what the impact strains past the yield is not stored and does not come back in the rebound, which the bonds' compression hysteresis alone (hysteretic_bonds) hardly lowers, because the impact loads them in shear and bending as much as in compression. Lowers the rebound and the film's reading with it (the reading is bounded by the impulse); bonds that yield before they break change the matrix loss. Acts on every bonded pot.",
        parameters: &[EffectParameter {
            name: "substrate_yield_kpa",
            range: (0.5, f64::INFINITY),
            two_sided: false,
            unit: "kPa",
            absent: f64::INFINITY,
            typical: 2.5,
            summary: "yield stress of the pot's bonds in tension and in shear (a third of the shipped pot's strength of 7.5 kPa)",
        }],
        moves: &["restitution", "bounce_height", "impact_force", "matrix_loss"],
        apply,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pot_bonds_yield_and_the_soil_bonds_are_left_alone() {
        let text = "kind = \"drop\"\n[model]\n[[model.bond]]\nmaterials = [\"soil\", \"soil\"]\n\
                    tensile_strength = 2.35e5\n[[model.bond]]\nmaterials = [\"pot\", \"pot\"]\n\
                    tensile_strength = 7500.0\n";
        let mut root: toml::Table = toml::from_str(text).unwrap();
        let values: EffectValues = [("substrate_yield_kpa".to_string(), 2.5)].into();
        apply(&mut root, &values).unwrap();
        let bonds = root["model"]["bond"].as_array().unwrap();
        assert!(bonds[0].get("tensile_yield").is_none());
        assert_eq!(bonds[1]["tensile_yield"].as_float(), Some(2500.0));
        assert_eq!(bonds[1]["shear_yield"].as_float(), Some(2500.0));
    }
}
