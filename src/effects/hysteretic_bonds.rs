//! Hysteretic pot bonds: the substrate compacts under the impact, its bonds unloading stiffer
//! than they loaded and keeping a permanent set.

use super::{pair_entry_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let bond = pair_entry_mut(root, "bond", "pot", "pot")?;
    set(
        bond,
        "compression_restitution",
        values["compression_restitution"],
    );
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "hysteretic_bonds",
        summary: "The pot–pot bond springs unload stiffer than they load in compression and keep a permanent set (compression_restitution below 1), as a loose substrate compacts when the pot lands: the pot flattens a little and gives back less energy, at every drop height. Lowers the rebound, and the matrix loss a little. Acts on every bonded pot.",
        parameters: &[EffectParameter {
            name: "compression_restitution",
            range: (0.05, 1.0),
            two_sided: false,
            unit: "",
            absent: 1.0,
            typical: 0.6,
            summary: "restitution of each pot bond's compression cycle",
        }],
        moves: &["restitution", "bounce_height", "matrix_loss"],
        apply,
    }
}
