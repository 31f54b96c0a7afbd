//! Moisture: a wetter or drier substrate and soil than the model's, changing the strength of
//! the bonds that hold pot and soil together and the adhesion between them.

use super::{pair_entry_mut, scale, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    let dw = values["moisture_change_pp"];
    let bond_factor = (1.0 + values["bond_strength_per_pp"] * dw).max(0.0);
    let adhesion_factor = (1.0 + values["adhesion_per_pp"] * dw).max(0.0);
    for (a, b) in [("soil", "soil"), ("pot", "pot")] {
        let what = format!("[[bond]] {a}/{b}");
        if let Ok(bond) = pair_entry_mut(root, "bond", a, b) {
            scale(bond, "tensile_strength", bond_factor, &what)?;
            scale(bond, "shear_strength", bond_factor, &what)?;
        }
    }
    let contact = pair_entry_mut(root, "interaction", "pot", "soil")?;
    if contact.contains_key("surface_energy") {
        scale(
            contact,
            "surface_energy",
            adhesion_factor,
            "interaction pot/soil",
        )?;
    }
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "moisture",
        summary: "A moisture content moisture_change_pp percentage points above the model's (below if negative): the soil–soil and pot–pot bond strengths (tensile and shear) scale by 1 + bond_strength_per_pp × Δw, the liquid bridges weakening past the optimum, and the pot–soil surface energy by 1 + adhesion_per_pp × Δw, the wetter surfaces sticking more. Moves the matrix loss most, and the rebound at low drop heights where adhesion holds the pot. The rates are the user's to set from a moisture series.",
        parameters: &[
            EffectParameter {
                name: "moisture_change_pp",
                range: (-10.0, 10.0),
                two_sided: true,
                unit: "percentage points",
                absent: 0.0,
                typical: 2.0,
                summary: "moisture content above the model's",
            },
            EffectParameter {
                name: "bond_strength_per_pp",
                range: (-1.0, 1.0),
                two_sided: true,
                unit: "1/pp",
                absent: -0.08,
                typical: -0.08,
                summary: "relative change of bond strength per percentage point",
            },
            EffectParameter {
                name: "adhesion_per_pp",
                range: (-1.0, 1.0),
                two_sided: true,
                unit: "1/pp",
                absent: 0.1,
                typical: 0.1,
                summary: "relative change of pot–soil surface energy per percentage point",
            },
        ],
        moves: &["matrix_loss", "restitution", "bounce_height"],
        apply,
    }
}
