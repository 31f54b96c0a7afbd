//! A yielding soil bed: the soil bonds flow plastically in tension and shear at a yield
//! stress instead of storing the stretch, so a hole a tool has opened stays open when the tool
//! leaves (with `compacting_soil`, which does the same for compression).

use super::{kind, pair_entry_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    // As compacting_soil: a tool deforming the bulk (a planter, a cone); a dropped pot
    // strains the bed's bonds far below any yield.
    if !matches!(kind(root), "transplant" | "firmness") {
        return Ok(());
    }
    let stress = values["bond_yield_kpa"] * 1e3;
    let bond = pair_entry_mut(root, "bond", "soil", "soil")?;
    set(bond, "tensile_yield", stress);
    set(bond, "shear_yield", stress);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "yielding_soil",
        summary: "The soil bonds yield: elastic–perfectly plastic in tension, bending, shear and twist at a yield stress (tensile_yield, shear_yield), keeping the set and tearing after a plastic displacement of the bond radius. The study's soil bonds (S_n 2.4e7 N/m³, σ_c 235 kPa) stretch about 10 mm, more than a sphere's diameter, before they give, so a bonded bed a planter's jaws have pushed aside stores it and closes the hole on the pot when they leave; a moist sandy loam yields at a cohesion of some 10–30 kPa instead. A bed that yields this low also resists a firmness cone far less (bonds that are stiffer as well as yielding keep both). Acts on the beds of the transplant and the firmness tester (formed as without it, so the cached bed serves).",
        parameters: &[EffectParameter {
            name: "bond_yield_kpa",
            range: (1.0, f64::INFINITY),
            two_sided: false,
            unit: "kPa",
            absent: f64::INFINITY,
            typical: 20.0,
            summary: "yield stress of the soil bonds in tension and in shear",
        }],
        moves: &["matrix_loss", "pot_top_depth", "pot_tilt", "firmness", "draft"],
        apply,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolved(kind: &str) -> toml::Table {
        let text = format!(
            "kind = \"{kind}\"\n[model]\n[[model.bond]]\nmaterials = [\"soil\", \"soil\"]\nnormal_stiffness = 2.4e7\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn a_planting_bed_yields_and_a_drop_bed_is_left_alone() {
        let values: EffectValues = [("bond_yield_kpa".to_string(), 20.0)].into();
        let mut bin = resolved("transplant");
        apply(&mut bin, &values).unwrap();
        let bond = &bin["model"]["bond"][0];
        assert_eq!(bond["tensile_yield"].as_float(), Some(2e4));
        assert_eq!(bond["shear_yield"].as_float(), Some(2e4));
        let mut drop = resolved("drop");
        let before = drop.clone();
        apply(&mut drop, &values).unwrap();
        assert_eq!(drop, before);
    }
}
