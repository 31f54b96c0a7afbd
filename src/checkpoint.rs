//! Checkpoints: the complete state of a run in one binary file, from which `dibble resume`
//! continues it to the same end, bit for bit, as if it had never stopped.
//!
//! A checkpoint holds the world's dynamic state ([`crate::dem::world::World::save_state`]),
//! the experiment's own state (its observers and instruments, written by the experiment), the
//! step it was taken after, how long the series file was then, the stepping wall time so far,
//! and the resolved scenario and model as JSON, so that a resume is refused when the scenario
//! changed since.
//!
//! # File format
//! `OUT/checkpoint/step-<12-digit step>.ckpt`: the magic bytes `DIBBLECK`, a little-endian
//! `u32` format version, the fields of [`Checkpoint`] in the [`crate::io::binary`] codec
//! (every `f64` as its bits), then the FNV-1a hash of everything before it as a `u64`. Each
//! file is written to a temporary name and renamed, and only the newest two are kept: a
//! checkpoint that exists is complete, and if the newest is damaged anyway the one before it
//! is used.

use crate::io::binary::{fnv1a, Decoder, Encoder, Persist};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"DIBBLECK";
/// Version of the layout; a checkpoint of another version is refused.
pub const FORMAT_VERSION: u32 = 9;
/// How many checkpoints a run keeps.
pub const KEEP: usize = 2;

/// How often a run writes a checkpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckpointEvery {
    /// Every this many steps.
    Steps(u64),
    /// Whenever this much wall-clock time passed since the last one.
    WallClock(Duration),
}

impl FromStr for CheckpointEvery {
    type Err = String;

    /// `5000` (steps), or a wall-clock interval `30s`, `5m`, `2h`.
    fn from_str(text: &str) -> Result<Self, String> {
        let t = text.trim();
        let expected = || {
            format!(
                "found \"{text}\", expected a number of steps (5000) or a wall-clock interval (30s, 5m, 2h)"
            )
        };
        if let Ok(steps) = t.parse::<u64>() {
            return if steps > 0 {
                Ok(Self::Steps(steps))
            } else {
                Err(expected())
            };
        }
        // Split before the last character, which may take more than one byte.
        let cut = t.char_indices().last().map_or(0, |(i, _)| i);
        let (number, unit) = t.split_at(cut);
        let scale = match unit {
            "s" => 1.0,
            "m" => 60.0,
            "h" => 3600.0,
            _ => return Err(expected()),
        };
        let value: f64 = number.parse().map_err(|_| expected())?;
        let seconds = value * scale;
        if !(seconds > 0.0 && seconds < 1e9) {
            return Err(expected());
        }
        Ok(Self::WallClock(Duration::from_secs_f64(seconds)))
    }
}

impl std::fmt::Display for CheckpointEvery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Steps(n) => write!(f, "{n}"),
            Self::WallClock(d) => write!(f, "{}s", d.as_secs_f64()),
        }
    }
}

/// The complete state of a run after one step.
#[derive(Clone, PartialEq)]
pub struct Checkpoint {
    /// Version of dibble that wrote it.
    pub dibble_version: String,
    /// The scenario file the run started from (absolute), or the built-in scenario's label.
    pub scenario_origin: String,
    /// The resolved scenario and model ([`crate::scenario::Scenario::resolved_json`]).
    pub scenario_json: String,
    /// The experiment step after which it was taken.
    pub step: u64,
    /// Simulated time then, s.
    pub time: f64,
    /// The checkpoint cadence the run was given (its text), if any.
    pub every: Option<String>,
    /// Wall-clock seconds of stepping before it.
    pub wall_seconds: f64,
    /// Length of series.csv then, bytes.
    pub series_bytes: u64,
    /// [`crate::dem::world::World::save_state`].
    pub world: Vec<u8>,
    /// The experiment's state ([`crate::experiments::control::ExperimentState`]).
    pub experiment: Vec<u8>,
}

crate::persist_fields!(Checkpoint {
    dibble_version,
    scenario_origin,
    scenario_json,
    step,
    time,
    every,
    wall_seconds,
    series_bytes,
    world,
    experiment,
});

impl std::fmt::Debug for Checkpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checkpoint")
            .field("scenario_origin", &self.scenario_origin)
            .field("step", &self.step)
            .field("time", &self.time)
            .field("world_bytes", &self.world.len())
            .field("experiment_bytes", &self.experiment.len())
            .finish()
    }
}

/// File name of the checkpoint after `step`.
pub fn file_name(step: u64) -> String {
    format!("step-{step:012}.ckpt")
}

/// The checkpoints in `dir`, newest (highest step) first.
pub fn list(dir: &Path) -> Vec<(u64, PathBuf)> {
    let mut found: Vec<(u64, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let step = name
                .strip_prefix("step-")?
                .strip_suffix(".ckpt")?
                .parse()
                .ok()?;
            Some((step, e.path()))
        })
        .collect();
    found.sort_by_key(|f| std::cmp::Reverse(f.0));
    found
}

impl Checkpoint {
    /// The file's bytes: magic, version, fields, hash.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Encoder::new();
        out.raw(MAGIC);
        FORMAT_VERSION.save(&mut out);
        self.save(&mut out);
        let mut bytes = out.into_bytes();
        let hash = fnv1a(&bytes);
        bytes.extend_from_slice(&hash.to_le_bytes());
        bytes
    }

    /// Reads the bytes of a checkpoint file; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self, String> {
        let fail = |what: String| format!("{}: not a usable checkpoint: {what}", origin.display());
        if bytes.len() < MAGIC.len() + 12 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(fail("it does not start with DIBBLECK".into()));
        }
        let (body, hash) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(hash.try_into().expect("8 bytes"));
        if fnv1a(body) != stored {
            return Err(fail(
                "its hash does not match (truncated or damaged)".into(),
            ));
        }
        let mut input = Decoder::new(&body[MAGIC.len()..]);
        let version = u32::load(&mut input).map_err(fail)?;
        if version != FORMAT_VERSION {
            return Err(fail(format!(
                "format version {version}, this dibble reads version {FORMAT_VERSION}"
            )));
        }
        let checkpoint = Checkpoint::load(&mut input).map_err(fail)?;
        input.finish().map_err(fail)?;
        Ok(checkpoint)
    }

    /// Writes the checkpoint into `dir` atomically and deletes all but the newest
    /// [`KEEP`]; returns its path.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, String> {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create checkpoint directory: {e}", dir.display()))?;
        let path = dir.join(file_name(self.step));
        crate::io::write_atomic(&path, &self.to_bytes())?;
        for (_, old) in list(dir).into_iter().skip(KEEP) {
            let _ = std::fs::remove_file(old);
        }
        Ok(path)
    }

    /// Reads one checkpoint file.
    pub fn read(path: &Path) -> Result<Self, String> {
        let bytes =
            std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::from_bytes(&bytes, path)
    }

    /// The newest readable checkpoint in `dir` with its path, and the errors of newer ones
    /// that could not be read.
    pub fn latest(dir: &Path) -> Result<(PathBuf, Checkpoint, Vec<String>), String> {
        let mut skipped = Vec::new();
        for (_, path) in list(dir) {
            match Self::read(&path) {
                Ok(c) => return Ok((path, c, skipped)),
                Err(e) => skipped.push(e),
            }
        }
        let mut message = format!(
            "{}: no usable checkpoint (files step-*.ckpt, written by `dibble run --checkpoint-every` or on an interrupt)",
            dir.display()
        );
        for e in skipped {
            message.push_str("\n  ");
            message.push_str(&e);
        }
        Err(message)
    }
}

/// The first difference between two resolved scenarios (JSON), as "key 'a.b': was X, now Y";
/// `None` when they are the same.
pub fn scenario_difference(before: &str, now: &str) -> Option<String> {
    let (Ok(a), Ok(b)) = (
        serde_json::from_str::<serde_json::Value>(before),
        serde_json::from_str::<serde_json::Value>(now),
    ) else {
        return (before != now).then(|| "the resolved scenario text differs".to_string());
    };
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
        use serde_json::Value;
        let key = |k: &str| {
            if path.is_empty() {
                k.to_string()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => walk(&key(k), u, v),
                    (u, v) => Some(describe(&key(k), u, v)),
                })
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (u, v))| walk(&format!("{path}[{i}]"), u, v)),
            _ if a == b => None,
            _ => Some(describe(path, Some(a), Some(b))),
        }
    }
    fn describe(
        path: &str,
        a: Option<&serde_json::Value>,
        b: Option<&serde_json::Value>,
    ) -> String {
        let show =
            |v: Option<&serde_json::Value>| v.map_or("absent".to_string(), |v| v.to_string());
        format!("key '{path}': was {}, now {}", show(a), show(b))
    }
    walk("", &a, &b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cadence_parses_steps_and_wall_clock() {
        assert_eq!("5000".parse(), Ok(CheckpointEvery::Steps(5000)));
        assert_eq!(
            "30s".parse(),
            Ok(CheckpointEvery::WallClock(Duration::from_secs(30)))
        );
        assert_eq!(
            "1.5h".parse(),
            Ok(CheckpointEvery::WallClock(Duration::from_secs(5400)))
        );
        for bad in [
            "0", "", "s", "-3s", "10x", "nan s", "1e99h", "5é", "\u{fffd}",
        ] {
            let e = bad.parse::<CheckpointEvery>().unwrap_err();
            assert!(e.contains("expected a number of steps"), "{bad}: {e}");
        }
    }

    #[test]
    fn difference_names_the_changed_key() {
        let a = r#"{"scenario":{"time":{"duration":0.1},"walls":[1,2]},"model":{}}"#;
        let b = r#"{"scenario":{"time":{"duration":0.2},"walls":[1,2]},"model":{}}"#;
        assert_eq!(
            scenario_difference(a, b).unwrap(),
            "key 'scenario.time.duration': was 0.1, now 0.2"
        );
        assert_eq!(scenario_difference(a, a), None);
    }

    #[test]
    fn a_damaged_file_is_refused() {
        let c = Checkpoint {
            dibble_version: "x".into(),
            scenario_origin: "s.toml".into(),
            scenario_json: "{}".into(),
            step: 7,
            time: 0.25,
            every: None,
            wall_seconds: 1.0,
            series_bytes: 10,
            world: vec![1, 2, 3],
            experiment: vec![],
        };
        let bytes = c.to_bytes();
        let p = Path::new("c.ckpt");
        assert_eq!(Checkpoint::from_bytes(&bytes, p).unwrap(), c);
        let mut flipped = bytes.clone();
        flipped[20] ^= 1;
        assert!(Checkpoint::from_bytes(&flipped, p)
            .unwrap_err()
            .contains("hash does not match"));
        assert!(Checkpoint::from_bytes(&bytes[..bytes.len() - 1], p).is_err());
    }
}
