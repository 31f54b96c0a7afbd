//! A restitution that falls with the impact speed: the pot–soil damper restitutes e₀ up to a
//! reference speed and e₀ (v/v₀)^(−α) above it, so that a pot dropped from higher bounces
//! back relatively less, while the peak force, set by the elastic curve, hardly moves.

use super::{interaction_roles_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let entry = interaction_roles_mut(root, "pot", "soil")?;
    entry.insert(
        "damping".into(),
        toml::Value::String("velocity_dependent".into()),
    );
    set(
        entry,
        "restitution_exponent",
        values["restitution_exponent"],
    );
    set(entry, "reference_speed", values["reference_speed"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "velocity_dependent_restitution",
        summary: "The pot–soil contact restitutes less the faster it is struck (plastic flow and viscous loss in the wet aggregate): the damper's restitution is the model's own e₀ up to a reference speed v₀ and e₀ (v/v₀)^(−α) above it, v the approach speed at which each contact began (damping = \"velocity_dependent\"). α = 1/4 is the slope of an elastic–perfectly plastic contact well above yield. Unlike a yielding surface it leaves the elastic curve, and so the peak force, nearly as it is: it lowers the rebound, the more the higher the drop. Acts wherever the pot meets the soil.",
        parameters: &[
            EffectParameter {
                name: "restitution_exponent",
                range: (0.0, 4.0),
                two_sided: false,
                unit: "",
                absent: 0.0,
                typical: 0.25,
                summary: "exponent α of the fall of restitution with impact speed above v₀",
            },
            EffectParameter {
                name: "reference_speed",
                range: (1e-3, 100.0),
                two_sided: false,
                unit: "m/s",
                absent: 0.5,
                typical: 0.5,
                summary: "impact speed v₀ up to which the contact restitutes the model's own e₀",
            },
        ],
        moves: &["restitution", "bounce_height"],
        apply,
    }
}
