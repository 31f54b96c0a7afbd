//! Property tests: the scenario, model and coordinate parsers return an error, never panic,
//! on arbitrary input, including inputs that are almost valid (a valid file with one value or
//! key changed).

use dibble::io::coordinates::parse_coordinates;
use dibble::model::ModelSpec;
use dibble::scenario::Scenario;
use proptest::prelude::*;
use std::path::Path;

const SCENARIO: &str = include_str!("../../scenarios/settle-soil-bed.toml");
const MODEL: &str = include_str!("../../models/soil-sandy-loam.toml");
const DROP: &str = include_str!("../../scenarios/drop-350mm.toml");

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Replaces the `k`-th value (text after an `=`) with `value`.
fn mutate_value(text: &str, k: usize, value: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let with_eq: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].contains('='))
        .collect();
    if with_eq.is_empty() {
        return text.to_string();
    }
    let target = with_eq[k % with_eq.len()];
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i == target {
                let key = l.split('=').next().unwrap_or("");
                format!("{key}= {value}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn values() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("-1.0".to_string()),
        Just("0".to_string()),
        Just("1e308".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("\"\"".to_string()),
        Just("[]".to_string()),
        Just("[1.0, 2.0]".to_string()),
        Just("true".to_string()),
        Just("{}".to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|x| x.to_string()),
        "[a-z_\"\\[\\]{}=., 0-9-]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn scenario_parser_never_panics_on_bytes(text in "\\PC{0,400}") {
        let _ = Scenario::from_str(&text, "fuzz.toml", repo(), Some(MODEL));
    }

    #[test]
    fn scenario_parser_never_panics_on_mutated_files(k in 0usize..64, value in values(), drop in any::<bool>()) {
        let base = if drop { DROP } else { SCENARIO };
        let text = mutate_value(base, k, &value);
        // Build the world too when the file still validates: validation must have caught
        // everything that would make the builders panic.
        if let Ok(s) = Scenario::from_str(&text, "fuzz.toml", &repo().join("scenarios"), Some(MODEL)) {
            if !drop {
                let _ = s.build_parts();
            }
        }
    }

    #[test]
    fn model_parser_never_panics(k in 0usize..64, value in values()) {
        let text = mutate_value(MODEL, k, &value);
        if let Ok(spec) = toml::from_str::<ModelSpec>(&text) {
            let _ = spec.build("fuzz-model.toml");
        }
    }

    #[test]
    fn coordinate_parser_never_panics(text in "[0-9eE.+\\- \\n#a-z]{0,300}") {
        let _ = parse_coordinates(&text, "fuzz.xyz");
    }
}
