//! A biased pot mass: the null alternative of a diagnosis. A heavier or lighter pot than the
//! model's is no new physics, and a model whose parameters can absorb it should be told to
//! re-calibrate rather than to add an effect.

use super::{assembly_table, scale, set, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let factor = values["mass_factor"];
    let table = assembly_table(root);
    if !root.contains_key(table) {
        return Ok(());
    }
    let pot = table_mut(table_mut(root, table)?, "pot")?;
    if pot.contains_key("mass") {
        scale(pot, "mass", factor, &format!("[{table}.pot]"))
    } else {
        set(
            pot,
            "mass",
            crate::builders::pot::PotSpec::default().mass * factor,
        );
        Ok(())
    }
}

inventory::submit! {
    EffectSchema {
        name: "pot_mass_bias",
        summary: "The pot's mass scaled by mass_factor (its spheres' density matched to it): a parameter bias, not new physics. A heavier pot lands with more momentum at the same speed, so the impact force scales with it at every height alike. Listed so that a diagnosis can say when re-fitting a parameter explains the data as well as an effect does. Acts on every experiment with a pot.",
        parameters: &[EffectParameter {
            name: "mass_factor",
            range: (0.5, 2.0),
            two_sided: true,
            unit: "",
            absent: 1.0,
            typical: 1.1,
            summary: "pot mass over the model's",
        }],
        moves: &["impact_force", "matrix_loss"],
        apply,
    }
}
