//! The pressure film's spatial averaging as a measurement effect: each sensel reports the
//! pressure averaged over its area, and a sensel whose average stays below the sensor's
//! sensitivity reports nothing, so the thinly loaded fringe of a footprint is lost.

use super::{kind, set, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    if !matches!(kind(root), "drop" | "bounce" | "drop_series") {
        return Ok(());
    }
    let film = table_mut(table_mut(root, "drop")?, "film")?;
    set(film, "sensitivity_pa", values["sensitivity_kpa"] * 1e3);
    set(film, "sensels_per_cm2", values["sensels_per_cm2"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "film_spatial_averaging",
        summary: "The film senses pressure sensel by sensel: each sensel (5.6 mm square on the 5250) reports the pressure averaged over its area, and one whose average stays below the sensor's sensitivity reports nothing. A pot's 40 mm footprint covers some fifty sensels; where its load is thin — the rim, the sensels touched by a few particle contacts, the whole footprint of a low drop — the force goes unrecorded. Lowers the film reading, the more the lower the pressures (the lower the drop and the softer the contact); the true force is unchanged. Acts on the film of drops.",
        parameters: &[
            EffectParameter {
                name: "sensitivity_kpa",
                range: (0.0, 179.0),
                two_sided: false,
                unit: "kPa",
                absent: 0.0,
                typical: 3.6,
                summary: "area-averaged pressure below which a sensel reads nothing (2 % of the 5250's 179 kPa range is typical)",
            },
            EffectParameter {
                name: "sensels_per_cm2",
                range: (0.01, 100.0),
                two_sided: false,
                unit: "1/cm²",
                absent: 3.2,
                typical: 3.2,
                summary: "sensel density, over whose sensels the pressure is averaged",
            },
        ],
        moves: &["impact_force"],
        apply,
    }
}
