//! Several bench tests of one pot and soil model as one run (`kind = "bench"`): a drop, a
//! bounce, an incline, a firmness test… each a scenario file of its own, all run with the
//! bench scenario's model, so that a calibration's factor (`interaction.pot/soil.…`,
//! `bond.pot/pot.…`) moves every test at once and one design point yields every test's
//! observables: `<test>.<observable>` (`bounce.restitution`, `drop.matrix_loss_pct`).
//!
//! ```toml
//! kind = "bench"
//! model = "../models/pot-72cell.toml"
//! [time]
//! duration = 3.0                 # the longest a test may run, s
//! rayleigh_fraction = 0.1        # every test's step, unless its `set` gives its own
//! [bench]
//! replicate = 0                  # added to each test's replicate seeds
//! [[bench.test]]
//! name = "drop"
//! scenario = "drop-350mm.toml"
//! set = { "time.duration" = 0.15 }
//! seeds = ["drop.pot.seed", "drop.film.seed"]   # the default of a drop
//! ```
//!
//! Each test is its scenario file with its `model` replaced by the bench's, then `set`
//! written in, then `bench.replicate` added to each of its `seeds` paths (by default its
//! kind's replicate seeds: another pot packing, another film phase), so that a batch's
//! replicates of a bench vary `bench.replicate`.
//! The tests are one sweep through the shared batch runner, as the drop series'
//! ([`super::drop_series`]): run in parallel, kept as `OUT/runs/<hash>.json` with their
//! outputs in `OUT/runs/<hash>/`, so a bench run again re-runs nothing it has and an
//! interrupted bench resumes with what it finished. `bench_results.csv` lists each test's
//! run.

use super::control::run_sweep;
use crate::batch::overrides::{BaseScenario, Override, ResolvedScenario, TargetPath};
use crate::batch::replicates::ReplicateSeeds;
use crate::batch::results::{ResultRow, ResultsTable};
use crate::batch::runner::{BatchDir, RunRequest};
use crate::run::{RunControl, RunError, RunOptions, Summary, WallReport};
use crate::scenario::kinds::{from_table, KindSchema, KindSettings};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// The `[bench]` table.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BenchSpec {
    /// Added to every test's `seeds` paths.
    #[serde(default)]
    pub replicate: u64,
    /// The tests, in order.
    #[serde(rename = "test", default)]
    pub tests: Vec<BenchTest>,
}

/// One `[[bench.test]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BenchTest {
    /// Prefix of its observables.
    pub name: String,
    /// Its scenario file, relative to the bench scenario.
    pub scenario: String,
    /// Settings written into it: path = value.
    #[serde(default)]
    pub set: toml::Table,
    /// Integer paths the bench's `replicate` is added to (default: its kind's replicate
    /// seeds, [`crate::batch::replicates::default_seed_paths`]).
    #[serde(default)]
    pub seeds: Option<Vec<String>>,
}

/// The settings of a bench scenario.
#[derive(Clone, Debug, Serialize)]
pub struct BenchSettings {
    /// The `[bench]` table.
    pub bench: BenchSpec,
}

fn parse(mut tables: toml::Table, at: &str) -> Result<Arc<dyn KindSettings>, String> {
    let Some(toml::Value::Table(table)) = tables.remove("bench") else {
        return Err(format!(
            "{at}: key 'bench': missing; kind = \"bench\" needs a [bench] table with [[bench.test]]s"
        ));
    };
    let bench: BenchSpec = from_table(table, at, "bench")?;
    if bench.tests.is_empty() {
        return Err(format!(
            "{at}: key 'bench.test': no tests; expected at least one [[bench.test]]"
        ));
    }
    for (k, t) in bench.tests.iter().enumerate() {
        let valid = !t.name.is_empty()
            && t.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !valid {
            return Err(format!(
                "{at}: key 'bench.test[{k}].name': found \"{}\", expected letters, digits, '_' or '-'",
                t.name
            ));
        }
        if bench.tests[..k].iter().any(|u| u.name == t.name) {
            return Err(format!(
                "{at}: key 'bench.test[{k}].name': \"{}\" is used twice; expected distinct names",
                t.name
            ));
        }
    }
    Ok(Arc::new(BenchSettings { bench }))
}

inventory::submit! {
    KindSchema {
        name: "bench",
        summary: "several bench tests (drop, bounce, incline, firmness…) with one model as one cached, parallel run: each test's observables as <test>.<observable>",
        tables: &["bench"],
        parse,
    }
}

impl KindSettings for BenchSettings {
    fn resolved(&self) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => serde_json::Map::new(),
        }
    }

    fn describe(&self) -> Option<String> {
        let names: Vec<&str> = self.bench.tests.iter().map(|t| t.name.as_str()).collect();
        Some(format!(
            "{} tests with the bench's model: {}",
            names.len(),
            names.join(", ")
        ))
    }

    fn run(
        &self,
        scenario: &Scenario,
        out: &Path,
        options: &RunOptions,
        control: &RunControl,
    ) -> Result<Summary, RunError> {
        run_bench(scenario, &self.bench, out, options, control)
    }

    fn inputs(&self, scenario: &Scenario) -> Result<Option<String>, String> {
        // Each test as resolved: its file, the bench's model, its settings and seeds.
        let tests = resolve_tests(scenario, &self.bench)?;
        Ok(Some(
            self.bench
                .tests
                .iter()
                .zip(tests)
                .map(|(t, r)| format!("# bench.test {}: {} {}\n", t.name, t.scenario, r.hash))
                .collect(),
        ))
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// Each test's scenario, resolved with the bench's model, its settings and its seeds.
pub fn resolve_tests(
    scenario: &Scenario,
    bench: &BenchSpec,
) -> Result<Vec<ResolvedScenario>, String> {
    let model = toml::Table::try_from(&scenario.model)
        .map_err(|e| format!("{}: cannot write its model as TOML: {e}", scenario.origin))?;
    bench
        .tests
        .iter()
        .enumerate()
        .map(|(k, test)| {
            let at = format!("{}: bench.test[{k}] (\"{}\")", scenario.origin, test.name);
            let file = scenario.base_dir.join(&test.scenario);
            let base = BaseScenario::load(&file)
                .map_err(|e| format!("{at}: key 'scenario': {e}"))?
                .edited(|t| {
                    t.insert("model".into(), toml::Value::Table(model.clone()));
                    Ok(())
                })?;
            let mut overrides = Vec::new();
            for (path, value) in &test.set {
                overrides.push(Override {
                    path: TargetPath::parse(path).map_err(|e| format!("{at}: key 'set': {e}"))?,
                    value: value.clone(),
                });
            }
            // One step rule for every test, unless a test sets its own.
            let own_step = test.set.contains_key("time.rayleigh_fraction")
                || test.set.contains_key("time.dt");
            if let (Some(f), false) = (scenario.spec.time.rayleigh_fraction, own_step) {
                overrides.push(Override::number(
                    TargetPath::parse("time.rayleigh_fraction")?,
                    f,
                ));
            }
            let base = base
                .with_overrides(&overrides)
                .map_err(|e| format!("{at}: key 'set': {e}"))?;
            let duration = base
                .get(&TargetPath::parse("time.duration")?)
                .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                .unwrap_or(f64::INFINITY);
            if duration > scenario.spec.time.duration {
                return Err(format!(
                    "{at}: its time.duration {duration} s is longer than the bench's time.duration {} s, the longest a test may run",
                    scenario.spec.time.duration
                ));
            }
            let seeds = ReplicateSeeds::check(
                &base,
                test.seeds.as_deref(),
                &[],
                &at,
                "seeds",
            )?;
            base.resolve(&seeds.overrides(bench.replicate as usize))
                .map_err(|e| format!("{at}: key 'seeds': {e}"))
        })
        .collect()
}

fn run_bench(
    scenario: &Scenario,
    bench: &BenchSpec,
    out: &Path,
    options: &RunOptions,
    control: &RunControl,
) -> Result<Summary, RunError> {
    let started = Instant::now();
    let resolved = resolve_tests(scenario, bench)?;
    let requests: Vec<RunRequest> = bench
        .tests
        .iter()
        .zip(resolved)
        .map(|(test, resolved)| RunRequest {
            label: test.name.clone(),
            group: "bench".into(),
            overrides: BTreeMap::new(),
            resolved,
        })
        .collect();
    let dir = BatchDir::create(out)?;
    let table = ResultsTable {
        factors: Vec::new(),
        responses: Vec::new(),
        rows: requests
            .iter()
            .map(|r| ResultRow {
                label: r.label.clone(),
                replicate: bench.replicate as usize,
                coded: Vec::new(),
                actual: Vec::new(),
                hash: r.resolved.hash.clone(),
            })
            .collect(),
    };
    let records = run_sweep(scenario, out, &requests, &table, options, control)?;
    let mut obs = serde_json::Map::new();
    let mut csv_text = String::from("test,scenario,run_dir,steps,particles\n");
    let (mut steps, mut particles, mut particle_steps) = (0u64, 0usize, 0.0);
    // The bench's step is its finest test's.
    let mut time_step: Option<crate::dem::timestep::TimeStepReport> = None;
    for (test, record) in bench.tests.iter().zip(&records) {
        if let Some(t) = super::drop_series::read_time_step(&dir.output_dir(&record.hash)) {
            if time_step.as_ref().is_none_or(|best| t.dt < best.dt) {
                time_step = Some(t);
            }
        }
        for (name, value) in &record.observables {
            obs.insert(format!("{}.{name}", test.name), value.clone());
        }
        csv_text.push_str(&format!(
            "{},{},runs/{},{},{}\n",
            test.name, test.scenario, record.hash, record.steps, record.particles
        ));
        steps += record.steps;
        particles = particles.max(record.particles);
        particle_steps += record.particles as f64 * record.steps as f64;
    }
    obs.insert(
        "tests".into(),
        json!(bench.tests.iter().map(|t| &t.name).collect::<Vec<_>>()),
    );
    crate::io::write_atomic(&out.join("bench_results.csv"), csv_text.as_bytes())?;
    let time_step = time_step.ok_or("bench: no test reported its time step")?;
    let wall_seconds = started.elapsed().as_secs_f64();
    Ok(Summary {
        scenario: scenario.spec.name.clone(),
        kind: "bench".into(),
        seed: scenario.spec.seed,
        particles,
        steps,
        dt: time_step.dt,
        simulated_time_s: records.iter().map(|r| r.simulated_time_s).sum(),
        wall_seconds,
        particle_steps_per_second: particle_steps / wall_seconds.max(1e-9),
        threads: rayon::current_num_threads(),
        neighbour_builds: 0,
        time_step,
        observables: obs,
        walls: Vec::<WallReport>::new(),
        setup_wall_seconds: 0.0,
        step_timings: None,
        substeps: None,
    })
}
