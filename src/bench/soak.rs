//! The soak run: a long run of the benchmark box (≥ 10⁸ particle-steps by default) that
//! samples the process's resident memory as it goes, to show that it stays flat: nothing
//! grows with the number of steps (neighbour rebuilds, reordering, checkpoints of the state).
//!
//! Memory is read from /proc/self/status (VmRSS now, VmHWM the peak), so the figures exist
//! on Linux only.

use super::BoxBench;
use crate::io::binary::Encoder;
use serde::Serialize;
use std::time::Instant;

/// Settings of a soak run.
#[derive(Clone, Debug)]
pub struct Soak {
    /// Lattice layers of 35 × 35 spheres in the benchmark box (2: 2 450 spheres).
    pub layers: usize,
    /// Steps to run.
    pub steps: u64,
    /// Memory samples over the run.
    pub samples: u64,
    /// Steps between in-memory checkpoints of the world state (0: none).
    pub checkpoint_every: u64,
}

impl Default for Soak {
    fn default() -> Self {
        Self {
            layers: 2,
            steps: 50_000,
            samples: 20,
            checkpoint_every: 5_000,
        }
    }
}

/// Memory of the process, MiB.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MemorySample {
    /// Steps done when sampled.
    pub step: u64,
    /// Resident set size (VmRSS), MiB.
    pub rss_mib: f64,
}

/// What a soak run measured.
#[derive(Clone, Debug, Serialize)]
pub struct SoakReport {
    /// Particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
    /// Particles × steps.
    pub particle_steps: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Resident memory over the run.
    pub samples: Vec<MemorySample>,
    /// Resident memory at 10 %, 50 % and 100 % of the steps, MiB.
    pub rss_at_10_50_100_pct_mib: [f64; 3],
    /// Peak resident memory of the process (VmHWM), MiB.
    pub peak_rss_mib: f64,
}

/// (VmRSS, VmHWM) of this process in MiB, if /proc tells.
pub fn resident_memory_mib() -> Option<(f64, f64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<f64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib / 1024.0)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

impl Soak {
    /// Runs the soak, calling `on_sample` at each memory sample.
    pub fn run(&self, mut on_sample: impl FnMut(&MemorySample)) -> Result<SoakReport, String> {
        if self.steps == 0 || self.samples == 0 {
            return Err("soak: expected at least one step and one sample".into());
        }
        let bench = BoxBench {
            layers: self.layers,
            ..BoxBench::default()
        };
        let mut world = bench.world()?;
        let rss = || {
            resident_memory_mib()
                .map(|m| m.0)
                .ok_or_else(|| "soak: /proc/self/status gives no VmRSS".to_string())
        };
        let every = (self.steps / self.samples).max(1);
        let mut samples = Vec::new();
        let started = Instant::now();
        for step in 1..=self.steps {
            world.step().map_err(|e| e.to_string())?;
            if self.checkpoint_every > 0 && step % self.checkpoint_every == 0 {
                let mut out = Encoder::new();
                world.save_state(&mut out);
                std::hint::black_box(out.into_bytes());
            }
            if step % every == 0 || step == self.steps {
                let s = MemorySample {
                    step,
                    rss_mib: rss()?,
                };
                on_sample(&s);
                samples.push(s);
            }
        }
        let wall_s = started.elapsed().as_secs_f64();
        let at = |fraction: f64| {
            let target = (fraction * self.steps as f64).round() as u64;
            samples
                .iter()
                .find(|s| s.step >= target)
                .map_or(f64::NAN, |s| s.rss_mib)
        };
        let n = world.particles.len();
        Ok(SoakReport {
            particles: n,
            steps: self.steps,
            particle_steps: n as f64 * self.steps as f64,
            wall_s,
            threads: rayon::current_num_threads(),
            rss_at_10_50_100_pct_mib: [at(0.1), at(0.5), at(1.0)],
            peak_rss_mib: resident_memory_mib().map_or(f64::NAN, |m| m.1),
            samples,
        })
    }
}
