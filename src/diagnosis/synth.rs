//! `dibble synth TRUTH.toml CONDITIONS.csv --noise 3% --seed N --out DATA.csv`: synthetic
//! measurements from a truth model, read through the same experiments and instruments as a
//! comparison reads its model (the truth's scenarios), with Gaussian noise of a relative SD,
//! written in the measurement format — data whose hidden effect is known, to prove that a
//! diagnosis finds it.
//!
//! Each row of CONDITIONS.csv (the measurement format; its values, if any, are ignored)
//! becomes one measured value: the truth's prediction (mean over its replicates) times
//! (1 + noise × N(0, 1)), the normal deviate drawn from a SplitMix64 stream seeded by
//! `seed` in row order, with `uncertainty` the noise SD (noise × |prediction|) and one repeat.

use super::compare::{point_of, points_of};
use super::engine::Engine;
use super::measurements::{Measurements, Uncertainty};
use super::model_file::Variant;
use crate::rng::SplitMix64;
use crate::run::RunError;

/// A standard normal deviate (Box–Muller) from two uniforms of `rng`.
pub fn normal(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.next_f64().max(1e-300);
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Synthetic measurements of `variant` (the truth) at the rows of `conditions`.
pub fn synthesize(
    engine: &Engine<'_>,
    variant: &Variant,
    conditions: &Measurements,
    noise: f64,
    seed: u64,
) -> Result<Measurements, RunError> {
    let model = engine.model;
    conditions
        .check_names(
            &model.experiment_names(),
            &|e| model.observable_names(e),
            &model.origin,
        )
        .map_err(RunError::Failed)?;
    let points = points_of(conditions);
    let predictions = engine.predict(std::slice::from_ref(variant), &points)?;
    let mut rng = SplitMix64::new(seed);
    let rows = conditions
        .rows
        .iter()
        .map(|row| {
            let truth = predictions[0][point_of(&points, row)][&row.observable].mean;
            let mut out = row.clone();
            out.value = truth * (1.0 + noise * normal(&mut rng));
            out.uncertainty = Uncertainty::Sd(noise * truth.abs());
            out.repeats = Some(1);
            out.source = format!(
                "synthetic: {} ({} % noise, seed {seed})",
                model.origin,
                100.0 * noise
            );
            out
        })
        .collect();
    Ok(Measurements {
        file: String::new(),
        condition_columns: conditions.condition_columns.clone(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn normal_deviates_have_unit_variance() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let xs: Vec<f64> = (0..20_000).map(|_| super::normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.04,
            "{mean} {var}"
        );
    }
}
