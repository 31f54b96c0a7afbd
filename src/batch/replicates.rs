//! Replicates: a deterministic DEM repeated at the same point returns the same numbers, so
//! the repetitions of a point are told apart by seeds. The r-th replicate (r = 0, 1, …) adds
//! r to every seed path; replicate 0 is the scenario as written. By default a drop or a
//! bounce (and a drop series) varies `drop.pot.seed` (another packing of the pot) and
//! `drop.film.seed` (another phase of the pressure film's frame clock), an incline
//! `drop.pot.seed`, a transplant `transplant.pot.seed` and `transplant.seat_seed` (where
//! in the cup the pot comes to rest), a bench `bench.replicate` (each of its tests' seeds), and any other kind the scenario's `seed` (the jitter of its particle
//! lattices). A seed absent from the scenario counts as 0. Naming `drop.soil.seed` too
//! gives each replicate its own soil bed (built once per seed).

use super::overrides::{BaseScenario, Override, TargetPath};

/// The seed paths a replicate of a scenario of kind `kind` varies by default.
pub fn default_seed_paths(kind: Option<&str>) -> Vec<String> {
    let paths: &[&str] = match kind {
        Some("drop" | "bounce" | "drop_series") => &["drop.pot.seed", "drop.film.seed"],
        Some("incline") => &["drop.pot.seed"],
        Some("transplant") => &["transplant.pot.seed", "transplant.seat_seed"],
        Some("bench") => &["bench.replicate"],
        _ => &["seed"],
    };
    paths.iter().map(|p| p.to_string()).collect()
}

/// The seed paths of a batch with their values in the base scenario.
#[derive(Debug, Clone, Default)]
pub struct ReplicateSeeds {
    /// Path and base value of each seed.
    pub seeds: Vec<(TargetPath, i64)>,
}

impl ReplicateSeeds {
    /// Checks `paths` (the kind's defaults when `None`) on `base`: each must hold an integer
    /// (or be absent), differ from the `factors`' paths and take the value of a next
    /// replicate. Errors name `origin` and the key `key[k]` of the offending path.
    pub fn check(
        base: &BaseScenario,
        paths: Option<&[String]>,
        factors: &[&TargetPath],
        origin: &str,
        key: &str,
    ) -> Result<Self, String> {
        let paths = match paths {
            Some(list) => list.to_vec(),
            None => default_seed_paths(base.kind()),
        };
        let mut seeds = Vec::new();
        for (k, text) in paths.iter().enumerate() {
            let key = format!("{key}[{k}]");
            let err = |msg: String| format!("{origin}: key '{key}': {msg}");
            let path = TargetPath::parse(text).map_err(err)?;
            let value = match base.get(&path) {
                None => 0,
                Some(toml::Value::Integer(i)) => *i,
                Some(other) => {
                    return Err(err(format!(
                        "\"{path}\" holds a {}, expected an integer seed",
                        other.type_str()
                    )))
                }
            };
            if factors.iter().any(|f| **f == path) {
                return Err(err(format!(
                    "\"{path}\" is a factor's target; a replicate seed must be another key"
                )));
            }
            base.resolve(&[Override {
                path: path.clone(),
                value: toml::Value::Integer(value + 1),
            }])
            .map_err(|e| format!("{origin}: {key}: {}", e))?;
            seeds.push((path, value));
        }
        Ok(Self { seeds })
    }

    /// The overrides that make replicate `replicate` (none for replicate 0, so that it is
    /// the scenario as written and shares its runs with other batches of it).
    pub fn overrides(&self, replicate: usize) -> Vec<Override> {
        if replicate == 0 {
            return Vec::new();
        }
        self.seeds
            .iter()
            .map(|(path, base)| Override {
                path: path.clone(),
                value: toml::Value::Integer(base + replicate as i64),
            })
            .collect()
    }
}
