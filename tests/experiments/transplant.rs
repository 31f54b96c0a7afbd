//! The reduced transplanting run (scenarios/transplant-reduced.toml): the pot loses some but
//! not all of its matrix and lands below the surface, the shut cup carries its weight (and
//! the soil none) until the jaws open, no particle gets inside a planter wall
//! at any step of the pass, a deeper pass takes larger loads, a planter that does not enter
//! drops the pot into a carved hole and takes no soil load, a bed whose bonds yield keeps the
//! hole the jaws opened where a compacting one closes it on the pot, the run is the same bit for
//! bit on one thread and on two and when stopped and resumed from its checkpoint, the far bin
//! put to sleep is stepped less and woken where the planter comes, and a malformed
//! `[transplant]` or `[mechanism]` table is refused naming the file and the key.

use crate::resume_kinds::{resume_from_checkpoint, same_outputs};
use dibble::experiments::{self, RunControl, RunError, RunOptions, Summary};
use dibble::scenario::Scenario;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped reduced scenario, copied beside its model and URDF paths as they resolve from
/// scenarios/, with `edit` applied and the cache in `dir`.
fn reduced(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/transplant-reduced.toml")).unwrap();
    let models = root.join("models");
    let text = text
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .replace(
            "[transplant]\n",
            &format!(
                "[transplant]\ncache_dir = \"{}\"\n",
                dir.join("cache").display()
            ),
        );
    let file = dir.join("case.toml");
    std::fs::write(&file, edit(text)).unwrap();
    file
}

fn run_on(threads: usize, scenario: &Scenario, out: &Path) -> Summary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| experiments::run(scenario, out, &RunOptions::default()).unwrap())
}

#[test]
fn the_reduced_transplant_plants_the_pot_and_is_the_same_on_one_and_two_threads_and_resumed() {
    let dir = temp_dir("transplant-threads");
    // Every step checked for a particle inside a planter wall: the run stops if one is.
    let s = Scenario::load(&reduced(&dir, |t| {
        t.replacen("cup = 0", "cup = 0\ninside_check_every = 1", 1)
    }))
    .expect("valid scenario");
    let two = run_on(2, &s, &dir.join("two"));
    let obs = &two.observables;
    let loss = obs["matrix_loss_pct"].as_f64().unwrap();
    assert!(loss > 0.0 && loss < 100.0, "matrix loss {loss} %");
    assert!(obs["peak_vertical_force_n"].as_f64().unwrap() > 0.0);
    assert!(obs["peak_draft_n"].as_f64().unwrap() > 0.0);
    assert!(
        (obs["lowest_tip_depth_mm"].as_f64().unwrap() - 50.0).abs() < 0.5,
        "{obs:?}"
    );
    // The pot left the cup: it ends below where it was carried, in the soil.
    assert!(obs["phase_times_s"]["pot_in_hole"].is_number(), "{obs:?}");
    for file in [
        "phases.png",
        "pictures/phase-c-lowest-point.png",
        "planter_forces.svg",
        "pot_support.svg",
    ] {
        assert!(dir.join("two").join(file).is_file(), "{file} written");
    }
    // Carried in the shut cup over the 60 ms before the jaws open, the pot weighs on the
    // planter alone: its weight, and the little more that the cup's slowing descent asks
    // (R ω² ≈ 1.7 m/s² at the bottom of the path), none of it on the soil.
    let weight = obs["pot_mass_kg"].as_f64().unwrap() * 9.81;
    let jaws_open = obs["phase_times_s"]["jaws_open"].as_f64().unwrap();
    let mut rows = csv::Reader::from_path(dir.join("two/series.csv")).unwrap();
    let header = rows.headers().unwrap().clone();
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (t, by_planter, by_soil) = (
        column("time_s"),
        column("pot_lift_by_planter_n"),
        column("pot_lift_by_soil_n"),
    );
    let carried: Vec<(f64, f64)> = rows
        .records()
        .map(|r| r.unwrap())
        .filter(|r| {
            let time: f64 = r[t].parse().unwrap();
            time >= jaws_open - 0.06 && time < jaws_open
        })
        .map(|r| (r[by_planter].parse().unwrap(), r[by_soil].parse().unwrap()))
        .collect();
    assert!(carried.len() > 30, "{} rows", carried.len());
    let mean =
        |f: &dyn Fn(&(f64, f64)) -> f64| carried.iter().map(f).sum::<f64>() / carried.len() as f64;
    let (planter, soil) = (mean(&|r| r.0), mean(&|r| r.1));
    assert!(
        planter > 0.9 * weight && planter < 1.3 * weight,
        "the cup holds {planter} N of a {weight} N pot"
    );
    assert!(soil.abs() < 0.01 * weight, "the soil holds {soil} N");
    // Matrix was lost, so some of the pot's own bonds broke: among all that broke, and
    // counted as the summary counts them.
    let mut rows = csv::Reader::from_path(dir.join("two/series.csv")).unwrap();
    let last = rows.records().last().unwrap().unwrap();
    let (all, own): (f64, f64) = (
        last[column("bonds_broken")].parse().unwrap(),
        last[column("pot_bonds_broken")].parse().unwrap(),
    );
    let own_at_end = obs["pot_bonds_broken"].as_u64().unwrap() as f64;
    assert!(
        own > 0.0 && own <= all && own <= own_at_end,
        "{own} of {all}, {own_at_end} at the end"
    );
    let one = run_on(1, &s, &dir.join("one"));
    assert_eq!(
        serde_json::to_string(&one.observables).unwrap(),
        serde_json::to_string(obs).unwrap()
    );
    same_outputs(&dir.join("two"), &dir.join("one"), "one and two threads");

    let cut = dir.join("cut");
    let stop = two.steps / 2;
    let control = RunControl {
        stop_after_step: Some(stop),
        ..RunControl::default()
    };
    let stopped = experiments::run_controlled(&s, &cut, &RunOptions::default(), &control);
    assert!(
        matches!(stopped, Err(RunError::Interrupted { step, .. }) if step == stop),
        "{stopped:?}"
    );
    let resumed = resume_from_checkpoint(&s, &cut);
    assert_eq!(
        serde_json::to_string(&resumed.observables).unwrap(),
        serde_json::to_string(obs).unwrap()
    );
    same_outputs(&dir.join("two"), &cut, "stopped half way and resumed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_transplant_or_mechanism_table_names_the_file_and_key() {
    let dir = temp_dir("transplant-keys");
    for (edit, key) in [
        (("depth = 0.05", "deepness = 0.05"), "deepness"),
        (
            (
                "rotor_joint = \"rotor\"",
                "rotor_joint = \"rotor\"\nrotor_speed = 3",
            ),
            "rotor_speed",
        ),
        (("depth = 0.05", "depth = -0.05"), "transplant.depth"),
        (("cup = 0", "cup = 9"), "transplant.cup"),
        (
            ("cup = 0", "cup = 0\nseat_play = -0.001"),
            "transplant.seat_play",
        ),
        (
            ("cup = 0", "cup = 0\nstart_above_surface = 0.0"),
            "transplant.start_above_surface",
        ),
        (
            ("cup = 0", "cup = 0\nsoil_sleeps_beyond = -0.03"),
            "transplant.soil_sleeps_beyond",
        ),
        (
            ("cup = 0", "cup = 0\nsoil_sleeps_again_below = 0.002"),
            "transplant.soil_sleeps_again_below",
        ),
        (
            (
                "cup = 0",
                "cup = 0\nsoil_sleeps = true\nsoil_sleeps_beyond = 0.03",
            ),
            "transplant.soil_sleeps_beyond",
        ),
    ] {
        let file = reduced(&dir, |t| t.replacen(edit.0, edit.1, 1));
        let err = Scenario::load(&file).expect_err("refused");
        assert!(
            err.contains(&file.display().to_string()) && err.contains(key),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_far_bin_asleep_wakes_where_the_planter_comes_and_is_the_same_on_one_and_two_threads() {
    // Down to just past the lowest point, where the loads peak: the whole bin live, and the
    // bin farther than 30 mm from the planter and the pot asleep (put back to sleep once
    // still). That is an approximation (the sleepers are a fixed boundary), judged over
    // replicates of the full-size pass; here the loads must stay near the live bin's, as
    // they could not if the soil ahead of the tip were not woken before the tip reached it
    // (it would be a fixed wall bonded to what the tip pushes).
    let dir = temp_dir("transplant-far-bin");
    let case = |beyond: &str| {
        Scenario::load(&reduced(&dir, |t| {
            let t = t.replacen("duration = 0.8 ", "duration = 0.3 ", 1);
            if beyond == "0" {
                return t;
            }
            t.replacen(
                "cup = 0",
                &format!("cup = 0\nsoil_sleeps_beyond = {beyond}\nsoil_sleeps_again_below = 0.002"),
                1,
            ) + "\n[solver]\nwake_speed = inf\n"
        }))
        .expect("valid scenario")
    };
    let live = run_on(2, &case("0"), &dir.join("live"));
    let asleep = case("0.03");
    let two = run_on(2, &asleep, &dir.join("two"));
    let (live, obs) = (&live.observables, &two.observables);
    let value = |o: &serde_json::Map<String, serde_json::Value>, key: &str| {
        o[key].as_f64().unwrap_or_else(|| panic!("{key} in {o:?}"))
    };
    let n_soil = value(obs, "soil_particles");
    assert_eq!(value(live, "soil_awake_mean"), n_soil);
    let awake = value(obs, "soil_awake_mean");
    assert!(
        awake > 0.2 * n_soil && awake < 0.8 * n_soil,
        "{awake} of {n_soil} soil spheres awake on average"
    );
    for key in [
        "peak_vertical_force_n",
        "peak_draft_n",
        "peak_drive_torque_nm",
        "peak_jaw_opening_load_nm",
    ] {
        let (a, b) = (value(obs, key), value(live, key));
        assert!(
            (a - b).abs() < 0.2 * b,
            "{key}: {a} with the far bin asleep, {b} with it live"
        );
    }
    let one = run_on(1, &asleep, &dir.join("one"));
    assert_eq!(
        serde_json::to_string(&one.observables).unwrap(),
        serde_json::to_string(obs).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_deeper_pass_takes_a_larger_vertical_force_and_draft() {
    // Up to just past the lowest point (the peaks come on the way down), at 30 and 50 mm.
    let dir = temp_dir("transplant-depth");
    let peaks = |depth: &str| {
        let s = Scenario::load(&reduced(&dir, |t| {
            t.replacen("depth = 0.05 ", &format!("depth = {depth} "), 1)
                .replacen("duration = 0.8 ", "duration = 0.3 ", 1)
        }))
        .expect("valid scenario");
        let summary = run_on(2, &s, &dir.join(depth));
        let obs = &summary.observables;
        (
            obs["peak_vertical_force_n"].as_f64().unwrap(),
            obs["peak_draft_n"].as_f64().unwrap(),
        )
    };
    let (shallow, deep) = (peaks("0.03"), peaks("0.05"));
    assert!(
        deep.0 > 1.3 * shallow.0,
        "vertical {deep:?} at 50 mm, {shallow:?} at 30 mm"
    );
    assert!(
        deep.1 > shallow.1,
        "draft {deep:?} at 50 mm, {shallow:?} at 30 mm"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped transplant model with its soil compacting (hysteretic contacts and bonds at
/// 0.3, as the compacting_soil effect) and, when `yield_pa` is given, its soil bonds yielding
/// at that stress (as the yielding_soil effect), written into `dir`.
fn soil_model(dir: &Path, yield_pa: Option<f64>) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("models/transplant-72cell.toml")).unwrap();
    let contact = "materials = [\"soil\", \"soil\"]\nrestitution = 0.45\n";
    let bond = "radius = 0.0035            # m\n";
    assert!(text.contains(contact) && text.contains(bond));
    let mut bond_keys = "compression_restitution = 0.3\n".to_string();
    if let Some(y) = yield_pa {
        bond_keys += &format!("tensile_yield = {y:e}\nshear_yield = {y:e}\n");
    }
    let text = text
        .replacen(
            contact,
            &format!("{contact}normal = \"hysteretic\"\nplastic_restitution = 0.3\n"),
            1,
        )
        .replacen(bond, &format!("{bond}{bond_keys}"), 1);
    let file = dir.join(match yield_pa {
        Some(_) => "model-yielding.toml",
        None => "model-compacting.toml",
    });
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn a_bed_whose_bonds_yield_keeps_the_hole_open_where_a_compacting_bed_crushes_the_pot() {
    // The soil bonds stretch σ_c / S_n ≈ 10 mm before they break: the bed the opening jaws
    // push aside stores it, and when the cup rises out the hole closes on the pot. Bonds
    // that yield at 20 kPa flow instead; the pot stays whole in an open hole, and the cup
    // drags less soil on its way out.
    let dir = temp_dir("transplant-yield");
    let pass = |yield_pa: Option<f64>, tag: &str| {
        let model = soil_model(&dir, yield_pa);
        let s = Scenario::load(&reduced(&dir, |t| {
            let at = t.find("\nmodel = ").unwrap();
            let end = at + 1 + t[at + 1..].find('\n').unwrap();
            format!("{}\nmodel = \"{}\"{}", &t[..at], model.display(), &t[end..])
        }))
        .expect("valid scenario");
        let summary = run_on(2, &s, &dir.join(tag));
        let obs = &summary.observables;
        (
            obs["pot_bonds_broken"].as_u64().unwrap(),
            obs["peak_draft_n"].as_f64().unwrap(),
        )
    };
    let (compacting, yielding) = (pass(None, "compacting"), pass(Some(2e4), "yielding"));
    eprintln!("pot bonds broken and peak draft: compacting {compacting:?}, yielding {yielding:?}");
    assert!(
        compacting.0 > 100 && yielding.0 * 4 < compacting.0,
        "pot bonds broken: compacting {}, yielding {}",
        compacting.0,
        yielding.0
    );
    assert!(
        yielding.1 < 0.8 * compacting.1,
        "peak draft: compacting {} N, yielding {} N",
        compacting.1,
        yielding.1
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_planter_not_entering_releases_the_pot_into_a_ready_hole_and_takes_no_soil_load() {
    // Table 7's second case on the reduced pass: the hole is carved beforehand (what the cup
    // sweeps down to its lowest point) and the planter passes above the surface.
    let dir = temp_dir("transplant-no-entry");
    let s = Scenario::load(&reduced(&dir, |t| {
        t.replacen(
            "planter_enters_hole = true",
            "planter_enters_hole = false",
            1,
        )
    }))
    .expect("valid scenario");
    let summary = run_on(2, &s, &dir.join("out"));
    let obs = &summary.observables;
    let removed = obs["soil_removed_for_hole"].as_u64().unwrap();
    assert!(removed > 50, "{removed} spheres carved for the hole");
    // The pot falls below the surface, into the hole.
    assert!(obs["phase_times_s"]["pot_in_hole"].is_number(), "{obs:?}");
    assert!(obs["phase_times_s"]["tip_in_soil"].is_null(), "{obs:?}");
    // Only the pot touches the planter: a few newtons at most, where the entering pass
    // takes about a kilonewton.
    let vertical = obs["peak_vertical_force_n"].as_f64().unwrap();
    assert!(vertical < 10.0, "peak vertical force {vertical} N");
    let loss = obs["matrix_loss_pct"].as_f64().unwrap();
    assert!((0.0..100.0).contains(&loss), "matrix loss {loss} %");
    let _ = std::fs::remove_dir_all(&dir);
}
