//! Root reinforcement: the seedling's roots run through the plug and hold its substrate, so
//! the bonds along them are stronger than the substrate's own.

use super::{assembly_table, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let table = assembly_table(root);
    if !root.contains_key(table) || super::kind(root) == "incline" {
        // The incline's block is a slab of substrate without roots.
        return Ok(());
    }
    let recipe = table_mut(root, table)?;
    let roots = table_mut(recipe, "roots")?;
    roots.insert(
        "strands".into(),
        toml::Value::Integer(values["strands"].round().max(0.0) as i64),
    );
    roots.insert(
        "radius".into(),
        toml::Value::Float(values["radius_mm"] * 1e-3),
    );
    roots.insert(
        "strength_factor".into(),
        toml::Value::Float(values["strength_factor"]),
    );
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "root_reinforcement",
        summary: "Root strands through the pot: `strands` vertical zones of radius radius_mm placed at random over the plug's bottom square, the pot–pot bonds with both ends in one strength_factor times stronger in tension and shear. A wrapped root ball loses less matrix when it lands or is pushed through the soil, and breaks less near its axis; its stiffness and rebound are unchanged until bonds would have broken. Acts on every experiment with a pot but the incline's root-free block.",
        parameters: &[
            EffectParameter {
                name: "strength_factor",
                two_sided: false,
                range: (1.0, 50.0),
                unit: "",
                absent: 1.0,
                typical: 3.0,
                summary: "bond strength along a root over the substrate's",
            },
            EffectParameter {
                name: "strands",
                two_sided: false,
                range: (1.0, 64.0),
                unit: "",
                absent: 8.0,
                typical: 8.0,
                summary: "number of root strands",
            },
            EffectParameter {
                name: "radius_mm",
                two_sided: false,
                range: (0.5, 10.0),
                unit: "mm",
                absent: 2.0,
                typical: 2.0,
                summary: "radius of the zone a strand reinforces",
            },
        ],
        moves: &["matrix_loss"],
        apply,
    }
}
