//! How long a run of a batch will take, told before it runs: from the runs of the same
//! scenario already in the batch directory, else from the size its kind tells
//! ([`crate::scenario::kinds::KindSettings::size`]). The Slurm backend sets a task's time
//! limit by it; the local backend starts the longest runs first, so that no core waits
//! idle on one long run at the end of a batch.

use super::runner::{BatchDir, RunRecord};
use crate::scenario::Scenario;

/// Particle-steps per second of one thread, for a run no earlier run of its scenario in the
/// batch directory measured. Measured on the project's 2-core VM (release build): the first
/// drop of `scenarios/calibration-small.toml`, alone on one thread, took 17.1 s for 2860
/// particles × 7345 steps, 1.2 M particle-steps/s with its set-up; taken lower, as a slower
/// cluster core would be.
pub const PARTICLE_STEPS_PER_THREAD_SECOND: f64 = 0.8e6;

/// The work of a run and how fast it goes, as far as it can be told before running it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workload {
    /// Particles × steps.
    pub particle_steps: f64,
    /// Particle-steps per second of one run on its threads.
    pub rate: f64,
}

impl Workload {
    /// Estimated seconds of stepping.
    pub fn seconds(&self) -> f64 {
        self.particle_steps / self.rate
    }
}

/// The finished runs in `dir`.
pub fn earlier_records(dir: &BatchDir) -> Vec<RunRecord> {
    std::fs::read_dir(dir.runs())
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let hash = name.strip_suffix(".json")?;
            dir.read_record(hash)
        })
        .collect()
}

/// The workload of `scenario` with `threads` per run: from the runs of the same scenario in
/// `earlier` (a batch varies parameters, not the size: their particles × steps, scaled to
/// this run's duration, at the slowest rate they ran at), else from the size its kind tells
/// at [`PARTICLE_STEPS_PER_THREAD_SECOND`]. None when neither tells.
pub fn workload(scenario: &Scenario, earlier: &[RunRecord], threads: usize) -> Option<Workload> {
    let duration = scenario.spec.time.duration;
    let measured: Vec<(f64, f64)> = earlier
        .iter()
        .filter(|r| r.scenario == scenario.spec.name && r.wall_seconds > 0.0)
        .filter(|r| r.simulated_time_s > 0.0 && r.steps > 0)
        .map(|r| {
            let work = r.particles as f64 * r.steps as f64;
            (
                work * (duration / r.simulated_time_s).max(1.0),
                work / r.wall_seconds,
            )
        })
        .collect();
    if !measured.is_empty() {
        return Some(Workload {
            particle_steps: measured.iter().map(|m| m.0).fold(0.0, f64::max),
            rate: measured.iter().map(|m| m.1).fold(f64::INFINITY, f64::min),
        });
    }
    let size = scenario.settings.size(scenario)?;
    if size.particles == 0 || size.steps.is_nan() || size.steps <= 0.0 {
        return None;
    }
    Some(Workload {
        particle_steps: size.particles as f64 * size.steps,
        rate: PARTICLE_STEPS_PER_THREAD_SECOND * threads as f64,
    })
}

/// The order to start `scenarios` in: longest first (those whose length cannot be told
/// first of all, as they may be the longest), ties in the given order.
pub fn longest_first(scenarios: &[&Scenario], earlier: &[RunRecord], threads: usize) -> Vec<usize> {
    let seconds: Vec<f64> = scenarios
        .iter()
        .map(|s| workload(s, earlier, threads).map_or(f64::INFINITY, |w| w.seconds()))
        .collect();
    let mut order: Vec<usize> = (0..scenarios.len()).collect();
    order.sort_by(|&a, &b| seconds[b].total_cmp(&seconds[a]));
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn record(
        scenario: &str,
        particles: usize,
        steps: u64,
        simulated: f64,
        wall: f64,
    ) -> RunRecord {
        RunRecord {
            format: 1,
            hash: String::new(),
            scenario: scenario.into(),
            label: String::new(),
            overrides: BTreeMap::new(),
            observables: serde_json::Map::new(),
            particles,
            steps,
            simulated_time_s: simulated,
            wall_seconds: wall,
            resolved: String::new(),
        }
    }

    #[test]
    fn workload_comes_from_earlier_runs_of_the_scenario() {
        let scenario = Scenario::builtin_default();
        let duration = scenario.spec.time.duration;
        let name = scenario.spec.name.clone();
        // A run that stopped at half the duration (the pot came to rest) counts in full;
        // the slowest rate is taken.
        let earlier = [
            record(&name, 1000, 2000, duration / 2.0, 4.0),
            record(&name, 1000, 1000, duration, 1.0),
            record("another", 1_000_000, 1_000_000, 1.0, 1.0),
        ];
        let w = workload(&scenario, &earlier, 1).unwrap();
        assert_eq!(w.particle_steps, 4.0e6);
        assert_eq!(w.rate, 0.5e6);
    }

    #[test]
    fn the_longest_run_goes_first() {
        let short = Scenario::builtin_default();
        let mut long = Scenario::builtin_default();
        long.spec.name = "long".into();
        let earlier = [
            record(&short.spec.name, 1000, 1000, short.spec.time.duration, 1.0),
            record("long", 1000, 1000, long.spec.time.duration, 10.0),
        ];
        let order = longest_first(&[&short, &long, &short], &earlier, 1);
        assert_eq!(order, vec![1, 0, 2]);
    }
}
