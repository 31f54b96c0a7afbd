//! Plastic yield of the soil surface under the pot: the pot–soil contact yields at a mean
//! pressure (Thornton's elastic–perfectly plastic curve), so the soil keeps the dent and the
//! pot gives back less of its impact energy, the less the faster it lands.

use super::{interaction_roles_mut, set, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let pressure = values["yield_pressure_kpa"] * 1e3;
    let entry = interaction_roles_mut(root, "pot", "soil")?;
    entry.insert("normal".into(), toml::Value::String("plastic".into()));
    set(entry, "yield_pressure", pressure);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "plastic_soil_surface",
        summary: "The soil surface under the pot yields: the pot–soil normal contact follows Thornton's elastic–perfectly plastic curve (normal = \"plastic\"), Hertzian up to a mean pressure p_y and flat beyond, unloading along a flattened Hertz curve that leaves a permanent dent. The rebound falls with impact speed (≈ v^-1/4 well above yield) and the peak force grows as v rather than v^6/5. Acts wherever the pot meets the soil.",
        parameters: &[EffectParameter {
            name: "yield_pressure_kpa",
            range: (10.0, f64::INFINITY),
            two_sided: false,
            unit: "kPa",
            absent: f64::INFINITY,
            typical: 300.0,
            summary: "mean contact pressure at which the pot–soil contact yields",
        }],
        moves: &["restitution", "bounce_height", "impact_force"],
        apply,
    }
}
