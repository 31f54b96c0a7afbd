//! The layer over the film: the study's pressure film lay on plastic wrap under a thin layer
//! of soil, which spreads each contact's load before the film feels it.

use super::{kind, set, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    if !matches!(kind(root), "drop" | "bounce" | "drop_series") {
        return Ok(());
    }
    let film = table_mut(table_mut(root, "drop")?, "film")?;
    set(film, "layer_thickness", values["thickness_mm"] * 1e-3);
    set(film, "layer_spread_slope", values["spread_slope"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "film_layer",
        summary: "A soil layer thickness_mm thick between the pot's contacts and the film: each contact's load reaches the film spread over a disc of radius spread_slope × thickness (0.5: the 2:1 rule), so the pressure per sensel is lower and fewer sensels saturate (the 5250 saturates at 179 kPa), the loaded area is larger and more of it crosses the film's edge. Raises a saturated reading toward the true force; changes nothing the pot feels. Acts on the film of drops.",
        parameters: &[
            EffectParameter {
                name: "thickness_mm",
                two_sided: false,
                range: (0.0, 20.0),
                unit: "mm",
                absent: 0.0,
                typical: 3.0,
                summary: "thickness of the soil layer over the film",
            },
            EffectParameter {
                name: "spread_slope",
                two_sided: false,
                range: (0.0, 2.0),
                unit: "",
                absent: 0.5,
                typical: 0.5,
                summary: "spread radius per unit depth",
            },
        ],
        moves: &["impact_force"],
        apply,
    }
}
