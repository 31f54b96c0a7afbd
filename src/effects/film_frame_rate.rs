//! The pressure film as an instrument: it reads the contact pressure in frames at its frame
//! rate, so a short impact peak falls between frames and the reading is lower, by an amount
//! that depends on the frame clock's phase.

use super::{kind, set, table_mut, EffectParameter, EffectSchema, EffectValues};

fn apply(root: &mut toml::Table, values: &EffectValues) -> Result<(), String> {
    if !matches!(kind(root), "drop" | "bounce" | "drop_series") {
        return Ok(());
    }
    let rate = values["frame_rate_hz"];
    let film = table_mut(table_mut(root, "drop")?, "film")?;
    // A film read every step is the film of infinite frame rate.
    set(
        film,
        "frame_rate_hz",
        if rate.is_finite() { rate } else { 0.0 },
    );
    Ok(())
}

inventory::submit! {
    EffectSchema {
        name: "film_frame_rate",
        summary: "The film's frame rate as a measurement effect: the sensor scans its sensels frame by frame, so the recorded peak is the largest frame, not the true peak; at 100 Hz a 5 ms impact is caught by one or two frames at a phase the frame clock decides. Lowers the film reading the more the shorter the impact (the higher the drop, the shorter). Acts on the film of drops.",
        parameters: &[EffectParameter {
            name: "frame_rate_hz",
            range: (10.0, f64::INFINITY),
            two_sided: false,
            unit: "Hz",
            absent: f64::INFINITY,
            typical: 100.0,
            summary: "frames per second of the film",
        }],
        moves: &["impact_force"],
        apply,
    }
}
