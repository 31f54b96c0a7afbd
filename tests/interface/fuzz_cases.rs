//! Regression inputs for the parsers: every file in tests/fuzz-cases/ (inputs that broke a
//! parser once, and crafted nasty ones: empty files, huge numbers, NaN text, deep nesting,
//! bytes that are not UTF-8, damaged checkpoints) goes through each parser, which must answer
//! with an error or a value, never a panic. Add a file there whenever an input breaks one.

use dibble::batch::data::parse_dataset;
use dibble::calibrate::levels::parse_factor_levels;
use dibble::checkpoint::{Checkpoint, CheckpointEvery};
use dibble::io::coordinates::{parse_coordinates, read_coordinates};
use dibble::model::ModelSpec;
use dibble::scenario::{Scenario, DEFAULT_MODEL};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

fn cases() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-cases");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

/// Runs every parser on one file; returns the names of those that panicked, and whether the
/// scenario parsers accepted it.
fn parse_everything(path: &Path) -> (Vec<&'static str>, bool) {
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let origin = path.display().to_string();
    let base = path.parent().unwrap();
    let mut panicked = Vec::new();
    let mut scenario_ok = false;
    let mut attempt = |name: &'static str, f: &mut dyn FnMut()| {
        if catch_unwind(AssertUnwindSafe(f)).is_err() {
            panicked.push(name);
        }
    };
    attempt("Scenario::load", &mut || {
        scenario_ok |= Scenario::load(path).is_ok();
    });
    attempt("Scenario::from_str", &mut || {
        scenario_ok |= Scenario::from_str(&text, &origin, base, Some(DEFAULT_MODEL)).is_ok();
    });
    attempt("ModelSpec::load", &mut || {
        if let Ok(model) = ModelSpec::load(path) {
            let _ = model.build(&origin);
        }
    });
    attempt("model from text", &mut || {
        if let Ok(model) = toml::from_str::<ModelSpec>(&text) {
            let _ = model.build(&origin);
        }
    });
    attempt("read_coordinates", &mut || {
        let _ = read_coordinates(path);
    });
    attempt("parse_coordinates", &mut || {
        let _ = parse_coordinates(&text, &origin);
    });
    attempt("parse_dataset", &mut || {
        let factors = ["A_coded".to_string(), "B_coded".to_string()];
        let _ = parse_dataset(&origin, &bytes, &factors, &["impact_force_N".to_string()]);
    });
    attempt("parse_factor_levels", &mut || {
        let _ = parse_factor_levels(&origin, &bytes);
    });
    attempt("Checkpoint::from_bytes", &mut || {
        let _ = Checkpoint::from_bytes(&bytes, path);
    });
    attempt("CheckpointEvery::from_str", &mut || {
        let _ = text.lines().next().unwrap_or("").parse::<CheckpointEvery>();
    });
    (panicked, scenario_ok)
}

#[test]
fn no_parser_panics_on_any_fuzz_case() {
    let files = cases();
    assert!(files.len() >= 10, "the fuzz cases are missing");
    let mut failures = Vec::new();
    for path in &files {
        // Deeply nested input must not overflow the stack either: run on a thread with the
        // default stack of a spawned thread (2 MiB), not a larger one.
        let p = path.clone();
        let (panicked, scenario_ok) = std::thread::spawn(move || parse_everything(&p))
            .join()
            .expect("parsing thread");
        if !panicked.is_empty() {
            failures.push(format!("{}: {panicked:?}", path.display()));
        }
        assert!(!scenario_ok, "{} is no valid scenario", path.display());
        if path.extension().is_some_and(|e| e == "ckpt") {
            let e = Checkpoint::read(path).unwrap_err();
            assert!(e.contains("not a usable checkpoint"), "{e}");
        }
    }
    assert!(
        failures.is_empty(),
        "parsers panicked:\n{}",
        failures.join("\n")
    );
}
