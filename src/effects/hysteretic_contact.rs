//! A hysteretic pot–soil contact (Walton–Braun, nonlinear): each load cycle returns a fixed
//! share of its work whatever the impact speed, so the rebound falls at every height alike.

use super::{interaction_roles_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let entry = interaction_roles_mut(root, "pot", "soil")?;
    entry.insert("normal".into(), toml::Value::String("hysteretic".into()));
    set(entry, "plastic_restitution", values["plastic_restitution"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "hysteretic_contact",
        summary: "The pot–soil normal contact loads along Hertz and unloads along a stiffer Hertz curve that keeps a permanent indentation (normal = \"hysteretic\"): each cycle returns plastic_restitution² of its work, at any rate, on top of the viscous damping. Lowers the rebound by the same factor at every drop height. Acts wherever the pot meets the soil.",
        parameters: &[EffectParameter {
            name: "plastic_restitution",
            range: (0.05, 1.0),
            two_sided: false,
            unit: "",
            absent: 1.0,
            typical: 0.7,
            summary: "restitution of the hysteresis loop alone",
        }],
        moves: &["restitution", "bounce_height"],
        apply,
    }
}
