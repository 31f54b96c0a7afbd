//! A compacting soil bed: the bulk of the bed yields and keeps its compaction where a tool has
//! pressed it, instead of springing back as an elastic bonded bed does. Soil–soil contacts
//! load along Hertz and unload along a stiffer curve (Walton–Braun), and the soil bonds
//! unload stiffer than they loaded in compression and keep a permanent set.

use super::{
    interaction_roles_mut, kind, pair_entry_mut, set, EffectParameter, EffectSchema, EffectValues,
};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    // A tool pressed deep into the bed (a planter's tip and jaws, a cone) compacts its bulk;
    // a dropped pot loads only the surface under it, which plastic_soil_surface is for.
    if !matches!(kind(root), "transplant" | "firmness") {
        return Ok(());
    }
    let e = values["compaction_restitution"];
    let contact = interaction_roles_mut(root, "soil", "soil")?;
    contact.insert("normal".into(), toml::Value::String("hysteretic".into()));
    set(contact, "plastic_restitution", e);
    let bond = pair_entry_mut(root, "bond", "soil", "soil")?;
    set(bond, "compression_restitution", e);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "compacting_soil",
        summary: "The soil bed compacts where a tool presses it and keeps the compaction: soil–soil contacts unload along a stiffer Hertz curve that keeps a permanent overlap (normal = \"hysteretic\", plastic_restitution) and the soil bonds unload stiffer in compression and keep a set (compression_restitution), both at compaction_restitution. Without it the bonded bed under a planter's tip springs back when the jaws open and lifts the pot out of its hole. Acts on the beds of the transplant and the firmness tester (formed elastic as without it, so the cached bed serves, and yielding from the run on); a drop loads only the surface under the pot.",
        parameters: &[EffectParameter {
            name: "compaction_restitution",
            range: (0.05, 1.0),
            two_sided: false,
            unit: "",
            absent: 1.0,
            typical: 0.3,
            summary: "restitution of a soil contact's and a soil bond's compression cycle",
        }],
        moves: &["matrix_loss", "pot_top_depth", "firmness"],
        apply,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolved(kind: &str) -> toml::Table {
        let text = format!(
            "kind = \"{kind}\"\n[model]\n[[model.interaction]]\nmaterials = [\"soil\", \"soil\"]\nrestitution = 0.45\n[[model.bond]]\nmaterials = [\"soil\", \"soil\"]\nnormal_stiffness = 2.4e7\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn a_planting_bed_compacts_and_a_drop_bed_is_left_alone() {
        let values: EffectValues = [("compaction_restitution".to_string(), 0.3)].into();
        let mut bin = resolved("transplant");
        apply(&mut bin, &values).unwrap();
        let model = bin["model"].as_table().unwrap();
        let contact = model["interaction"][0].as_table().unwrap();
        assert_eq!(contact["normal"].as_str(), Some("hysteretic"));
        assert_eq!(contact["plastic_restitution"].as_float(), Some(0.3));
        assert_eq!(
            model["bond"][0]["compression_restitution"].as_float(),
            Some(0.3)
        );
        let mut drop = resolved("drop");
        let before = drop.clone();
        apply(&mut drop, &values).unwrap();
        assert_eq!(drop, before);
    }
}
