//! Bounce and incline on reduced beds: the rebound grows with the pot–soil restitution, and
//! the slide angle grows with the pot–soil friction.

use dibble::experiments::{self, RunOptions};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped pot model with the pot–soil settings `(key, value)` replaced, written into `dir`.
fn model_with(dir: &Path, settings: &[(&str, f64)]) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/pot-72cell.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let mut doc: toml::Table = text.parse().unwrap();
    for ix in doc["interaction"].as_array_mut().unwrap() {
        let t = ix.as_table_mut().unwrap();
        let pair: Vec<&str> = t["materials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        if pair == ["pot", "soil"] {
            for (key, value) in settings {
                t.insert((*key).into(), toml::Value::Float(*value));
            }
        }
    }
    let tag: Vec<String> = settings.iter().map(|(k, v)| format!("{k}-{v}")).collect();
    let out = dir.join(format!("model-{}.toml", tag.join("-")));
    std::fs::write(&out, toml::to_string(&doc).unwrap()).unwrap();
    out
}

fn scenario(kind: &str, model: &Path, cache: &Path, extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "{kind}-reduced"
kind = "{kind}"
seed = 1
model = "{}"
[time]
duration = 0.25
rayleigh_fraction = 0.2
[drop]
cache_dir = "{}"
{extra}
[guards]
max_overlap_ratio = 0.8
[output]
frame_interval = 0.0
series_interval = 0.002
"#,
        model.display(),
        cache.display()
    );
    Scenario::from_str(&text, &format!("{kind}-reduced.toml"), Path::new("."), None)
        .expect("valid scenario")
}

#[test]
fn rebound_grows_with_pot_soil_restitution() {
    let dir = temp_dir("bounce");
    let extra = "height = 0.2\n[drop.film]\nframe_rate_hz = 0.0\n[drop.soil]\nlength = 0.07\nwidth = 0.07\ndepth = 0.024\n[drop.pot]\nheight = 0.02\ntop_side = 0.029\nbottom_side = 0.02\nmass = 0.0044";
    let mut e = Vec::new();
    for r in [0.1, 0.6] {
        let model = model_with(&dir, &[("restitution", r)]);
        let s = scenario("bounce", &model, &dir.join("cache"), extra);
        let out = dir.join(format!("e{r}"));
        let summary = experiments::run(&s, &out, &RunOptions::default()).unwrap();
        let o = &summary.observables;
        let restitution = o["restitution"].as_f64().unwrap();
        assert!(
            restitution > 0.0 && restitution < 1.0,
            "restitution {restitution}"
        );
        assert!(
            summary.simulated_time_s < 0.25,
            "the bounce run stops at the apex, not at the time limit"
        );
        e.push(restitution);
    }
    assert!(
        e[1] > e[0],
        "rebound {e:?} must grow with the pot–soil restitution"
    );
}

#[test]
fn slide_angle_grows_with_pot_soil_friction_without_adhesion() {
    let dir = temp_dir("incline");
    let extra = "height = 0.002\n[drop.soil]\nlength = 0.05\nwidth = 0.05\ndepth = 0.015\n[drop.pot]\nheight = 0.008\ntop_side = 0.0175\nbottom_side = 0.014\nmass = 0.00071\n[incline]\nstart_angle_deg = 10.0\nmax_angle_deg = 75.0\nrate_deg_s = 60.0\nsettle_time = 0.05";
    let mut angles = Vec::new();
    for mu in [0.3, 0.9] {
        // Without adhesion: with the study's γ = 1.07 J/m² a small block sticks at any tilt
        // (each contact's pull-off, 3πγR* ≈ 9 mN, outweighs the block's share of weight).
        let model = model_with(&dir, &[("static_friction", mu), ("surface_energy", 0.0)]);
        let s = scenario("incline", &model, &dir.join("cache"), extra);
        let out = dir.join(format!("mu{mu}"));
        let summary = experiments::run(&s, &out, &RunOptions::default()).unwrap();
        let o = &summary.observables;
        assert_eq!(
            o["onset"], "slide",
            "the low block slides, it does not tip: {o:?}"
        );
        angles.push(o["slide_angle_deg"].as_f64().unwrap());
        assert!(out.join("incline.svg").exists());
    }
    assert!(
        angles[1] > angles[0] + 5.0,
        "slide angle {angles:?} must grow with the friction coefficient"
    );
}

#[test]
fn an_adhesive_block_is_tilted_only_once_it_has_come_to_rest() {
    // The block of scenarios/incline.toml on a bed with a little adhesion, its substrate
    // yielding: set down, it snaps onto the bed and rings for several times the least settle
    // time (in a joint calibration, tilted after 0.1 s, such blocks slid at about 1° in
    // three runs of five). The tilt waits until it is at rest; then it holds until friction
    // and adhesion give way.
    let dir = temp_dir("incline-rest");
    let model = model_with(&dir, &[("static_friction", 0.7), ("surface_energy", 0.15)]);
    let mut doc: toml::Table = std::fs::read_to_string(&model).unwrap().parse().unwrap();
    for bond in doc["bond"].as_array_mut().unwrap() {
        let t = bond.as_table_mut().unwrap();
        if t["materials"].as_array().unwrap()[0].as_str() == Some("pot") {
            t.insert("tensile_yield".into(), toml::Value::Float(3500.0));
            t.insert("shear_yield".into(), toml::Value::Float(3500.0));
        }
    }
    std::fs::write(&model, toml::to_string(&doc).unwrap()).unwrap();
    let run = |rest: &str| {
        let extra = format!(
            "height = 0.002\n[drop.soil]\nlength = 0.08\nwidth = 0.08\ndepth = 0.03\n[drop.pot]\nheight = 0.012\ntop_side = 0.02533\nbottom_side = 0.020\nmass = 0.002211\n[incline]\nstart_angle_deg = 0.0\nmax_angle_deg = 70.0\nrate_deg_s = 20.0\nsettle_time = 0.1\n{rest}"
        );
        let s = scenario("incline", &model, &dir.join("cache"), &extra);
        let out = dir.join(format!("rest{}", rest.len()));
        experiments::run(&s, &out, &RunOptions::default())
            .unwrap()
            .observables
    };
    let waited = run("");
    eprintln!(
        "after coming to rest: {} at {} deg (settled {} s)",
        waited["onset"], waited["onset_or_held_angle_deg"], waited["settled_s"],
    );
    assert_eq!(waited["settled_at_rest"], true, "{waited:?}");
    let settled = waited["settled_s"].as_f64().unwrap();
    assert!(
        settled > 0.2,
        "it rang for longer than the least settle time: {settled}"
    );
    let held = waited["onset_or_held_angle_deg"].as_f64().unwrap();
    assert!(held > 20.0, "a block at rest holds beyond 20°: {held}");
}
