//! Air drag on the pot's fall: a 15 g pot with a 40 mm square top is slowed by the air over a
//! 350 mm drop (about 1 % at C_d ≈ 1), and the more so the higher it falls.

use super::{kind, set, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    // Only the drops have a free fall before the pot meets the soil.
    if !matches!(kind(root), "drop" | "bounce" | "drop_series") {
        return Ok(());
    }
    let drop = table_mut(root, "drop")?;
    set(drop, "air_drag_coefficient", values["drag_coefficient"]);
    set(drop, "air_density", values["air_density"]);
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "air_drag",
        summary: "Quadratic air drag F = ½ ρ C_d A v² on the pot falling onto the bed (A its top side squared): the impact speed falls short of √(2gh) by a fraction that grows with the drop height, so the impact force and the rebound grow more slowly with height than drag-free. Acts on the free fall of drops and bounces; the incline and the transplant have none.",
        parameters: &[
            EffectParameter {
                name: "drag_coefficient",
                range: (0.0, 100.0),
                two_sided: false,
                unit: "",
                absent: 0.0,
                typical: 1.0,
                summary: "drag coefficient C_d of the falling pot",
            },
            EffectParameter {
                name: "air_density",
                range: (0.1, 10.0),
                two_sided: false,
                unit: "kg/m³",
                absent: 1.204,
                typical: 1.204,
                summary: "density of the air",
            },
        ],
        moves: &["impact_force", "restitution", "bounce_height"],
        apply,
    }
}
