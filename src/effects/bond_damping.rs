//! Damped pot bonds: the substrate's bonds dissipate as they vibrate, so the pot rings down
//! faster and gives back less of its impact.

use super::{pair_entry_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let bond = pair_entry_mut(root, "bond", "pot", "pot")?;
    set(bond, "damping_ratio", values["damping_ratio"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "bond_damping",
        summary: "Each pot–pot bond spring gets a dashpot at damping_ratio of critical: the root ball's internal friction. The energy the impact puts into the pot's own vibration is lost instead of returning to the rebound, and the pot rings down within a few periods. Lowers the rebound; the impact force changes little. Acts on every bonded pot.",
        parameters: &[EffectParameter {
            name: "damping_ratio",
            range: (0.0, 1.0),
            two_sided: false,
            unit: "",
            absent: 0.0,
            typical: 0.2,
            summary: "fraction of critical damping of each pot bond",
        }],
        moves: &["restitution", "bounce_height"],
        apply,
    }
}
