//! Checks of the Hertz–Mindlin with JKR cohesion law (Johnson, Kendall & Roberts 1971): the
//! force–overlap curve against the two JKR equations, the touch hysteresis and the critical
//! gap, pull-off of a sphere from a wall and from a sphere (law sweep, displacement-controlled
//! and load-controlled runs), identity with Hertz–Mindlin at γ = 0, and the model file.

use crate::common;

use common::{index, table, world};
use dibble::dem::contact::{ContactGeometry, ContactHistory, ContactLaw};
use dibble::dem::material::{MaterialTable, PairElastic};
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::Vec3;
use dibble::model::ModelSpec;
use std::f64::consts::PI;
use std::sync::Arc;

const R: f64 = 0.002;
const GAMMA: f64 = 0.1;

fn jkr_keys(gamma: f64) -> String {
    format!(
        "law = \"hertz_mindlin_jkr\"\nrestitution = 0.5\nstatic_friction = 0.5\nsurface_energy = {gamma}"
    )
}

/// The JKR law of the test material, with its E* and G*.
fn jkr_law(gamma: f64) -> (Arc<dyn ContactLaw>, f64, f64) {
    let t = table(&jkr_keys(gamma));
    let pe = PairElastic::of(t.material(0), t.material(0));
    let law = t.interaction(0, 0).expect("interaction").contact.clone();
    assert_eq!(law.name(), "hertz_mindlin_jkr");
    (law, pe.effective_youngs, pe.effective_shear)
}

/// The curve, written out independently of the law: δ(a) and F(a).
fn jkr_overlap(a: f64, r: f64, e: f64, gamma: f64) -> f64 {
    a * a / r - (4.0 * PI * gamma * a / e).sqrt()
}

fn jkr_force(a: f64, r: f64, e: f64, gamma: f64) -> f64 {
    4.0 * e * a.powi(3) / (3.0 * r) - 4.0 * (PI * gamma * e).sqrt() * a.powf(1.5)
}

/// The critical contact radius a_c and overlap δ_c at which a JKR contact lets go.
fn critical(r: f64, e: f64, gamma: f64) -> (f64, f64) {
    let a_c = (9.0 * PI * gamma * r * r / (2.0 * e) * (0.75 - 1.0 / 2f64.sqrt())).cbrt();
    (a_c, jkr_overlap(a_c, r, e, gamma))
}

/// The contact radius on the branch that joins Hertz (a ≥ a_m, dδ/da(a_m) = 0), by bisection.
fn stable_radius(delta: f64, r: f64, e: f64, gamma: f64) -> f64 {
    let mut lo = (PI * gamma * r * r / (4.0 * e)).cbrt();
    let mut hi = lo + (r * delta.abs()).sqrt() + (4.0 * PI * gamma * r * r / e).cbrt();
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if jkr_overlap(mid, r, e, gamma) < delta {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A static contact of effective radius `r` at overlap `delta`.
fn geometry(delta: f64, r: f64) -> ContactGeometry {
    ContactGeometry {
        normal: Vec3::Z,
        overlap: delta,
        effective_radius: r,
        effective_mass: 1e-5,
        lever_i: R,
        lever_j: R,
        relative_velocity: Vec3::ZERO,
        omega_i: Vec3::ZERO,
        omega_j: Vec3::ZERO,
        mass_i: 2e-5,
        mass_j: 2e-5,
        inertia_i: 1e-12,
        inertia_j: 1e-12,
        dt: 1e-6,
    }
}

fn touched() -> ContactHistory {
    ContactHistory {
        flags: ContactHistory::TOUCHED,
        ..ContactHistory::default()
    }
}

#[test]
fn force_overlap_curve_solves_both_jkr_equations() {
    let (law, e, g_star) = jkr_law(GAMMA);
    for r in [R, 0.5 * R] {
        let (_, delta_c) = critical(r, e, GAMMA);
        let scale = delta_c.abs();
        for m in [-1.0, -0.9, -0.5, -0.1, 0.0, 0.3, 3.0, 30.0, 3000.0] {
            let delta = m * scale;
            let f = law.force(&geometry(delta, r), &mut touched());
            assert!(f.active, "δ = {m} |δ_c| must act");
            // The law reports S_t = 8 G* a: recover its contact radius.
            let a = f.tangential_stiffness / (8.0 * g_star);
            let residual = jkr_overlap(a, r, e, GAMMA) - delta;
            assert!(
                residual.abs() <= 1e-9 * a * a / r,
                "R* {r}, δ = {m} |δ_c|: overlap equation off by {residual}"
            );
            let expected = jkr_force(a, r, e, GAMMA);
            assert!(
                (f.normal_force - expected).abs() <= 1e-9 * expected.abs(),
                "R* {r}, δ = {m} |δ_c|: force {} vs {expected}",
                f.normal_force
            );
            // On the branch that joins Hertz, not the unstable one.
            let a_stable = stable_radius(delta, r, e, GAMMA);
            assert!((a / a_stable - 1.0).abs() < 1e-9, "a {a} vs {a_stable}");
            // Force on i is −n F_n.
            assert!((f.force.z + f.normal_force).abs() <= 1e-12 * f.normal_force.abs());
        }
    }
}

#[test]
fn curve_is_continuous_at_contact_and_ends_at_the_critical_gap() {
    let (law, e, _) = jkr_law(GAMMA);
    let r = R;
    let (a_c, delta_c) = critical(r, e, GAMMA);
    let pull = PI * GAMMA * r;
    // At δ = 0: a³ = 4πγR*²/E*, F = −(8/3)πγR*; no jump either side.
    let at_zero = law.force(&geometry(0.0, r), &mut touched()).normal_force;
    assert!(
        (at_zero / (-8.0 / 3.0 * pull) - 1.0).abs() < 1e-9,
        "F(0) {at_zero}"
    );
    let eps = 1e-9 * delta_c.abs();
    let above = law.force(&geometry(eps, r), &mut touched()).normal_force;
    let below = law.force(&geometry(-eps, r), &mut touched()).normal_force;
    assert!(
        (above / at_zero - 1.0).abs() < 1e-7,
        "F(0+) {above} vs {at_zero}"
    );
    assert!(
        (below / at_zero - 1.0).abs() < 1e-7,
        "F(0−) {below} vs {at_zero}"
    );
    // At δ_c the force is the analytic value on the stable branch, ≈ −1.83 πγR*.
    let at_critical = law.force(&geometry(delta_c, r), &mut touched());
    assert!(at_critical.active);
    let expected = jkr_force(stable_radius(delta_c, r, e, GAMMA), r, e, GAMMA);
    assert!(
        (at_critical.normal_force / expected - 1.0).abs() < 1e-9,
        "F(δ_c) {} vs {expected}",
        at_critical.normal_force
    );
    assert!(
        (expected / pull + 1.8322).abs() < 1e-3,
        "F(δ_c) / πγR* = {}",
        expected / pull
    );
    // a_c itself is the point of the curve where F = −(3/2)πγR*.
    assert!((jkr_force(a_c, r, e, GAMMA) / pull + 1.5).abs() < 1e-12);
    // Beyond δ_c nothing acts and the history is reset.
    let mut history = touched();
    history.tangential = Vec3::X;
    let beyond = law.force(&geometry(delta_c * (1.0 + 1e-9), r), &mut history);
    assert!(!beyond.active);
    assert_eq!(beyond.normal_force, 0.0);
    assert_eq!(beyond.force, Vec3::ZERO);
    assert_eq!(history, ContactHistory::default());
    // The neighbour search sees the tail: max_gap is |δ_c| at the largest radius.
    assert!((law.max_gap(r) / delta_c.abs() - 1.0).abs() < 1e-12);
}

#[test]
fn attraction_needs_a_touch_and_lasts_to_the_critical_gap() {
    let (law, e, _) = jkr_law(GAMMA);
    let (_, delta_c) = critical(R, e, GAMMA);
    let in_gap = geometry(0.5 * delta_c, R);
    let mut history = ContactHistory::default();
    // Approaching from a gap: nothing until the surfaces touch.
    let f = law.force(&in_gap, &mut history);
    assert!(!f.active && f.normal_force == 0.0);
    assert!(history.is_empty());
    let f = law.force(&geometry(0.0, R), &mut history);
    assert!(f.active && f.normal_force < 0.0);
    assert_ne!(history.flags & ContactHistory::TOUCHED, 0);
    // Separating: still attracted inside the gap.
    let f = law.force(&in_gap, &mut history);
    assert!(
        f.active && f.normal_force < 0.0,
        "touched pair in the gap: {f:?}"
    );
    // Past δ_c the contact ends; coming back into the gap does not revive it.
    assert!(!law.force(&geometry(1.01 * delta_c, R), &mut history).active);
    assert!(history.is_empty());
    assert!(!law.force(&in_gap, &mut history).active);
}

/// Most attractive force the law returns along a slow sweep from compression to past δ_c.
fn swept_max_attraction(law: &dyn ContactLaw, r: f64, delta_c: f64) -> f64 {
    let mut history = ContactHistory::default();
    let steps = 200_000;
    let (start, end) = (2.0 * delta_c.abs(), 1.01 * delta_c);
    let mut most: f64 = 0.0;
    for k in 0..=steps {
        let delta = start + (end - start) * k as f64 / steps as f64;
        let f = law.force(&geometry(delta, r), &mut history);
        most = most.max(-f.normal_force);
    }
    assert!(history.is_empty(), "the sweep must end past δ_c");
    most
}

/// Expected largest attraction of the curve: min F at a³ = 9πγR*²/(4E*), F = −3πγR*.
fn curve_pull_off(r: f64) -> f64 {
    3.0 * PI * GAMMA * r
}

#[test]
fn quasi_static_sweep_pull_off_is_3_pi_gamma_r() {
    let (law, e, _) = jkr_law(GAMMA);
    for (label, r) in [("wall", R), ("pair", 0.5 * R)] {
        let (_, delta_c) = critical(r, e, GAMMA);
        let measured = swept_max_attraction(law.as_ref(), r, delta_c);
        let error = measured / curve_pull_off(r) - 1.0;
        println!(
            "{label}: swept pull-off {measured:.6e} N, 3πγR* {:.6e} N, error {error:+.2e}; (3/2)πγR* error {:+.3}",
            curve_pull_off(r),
            measured / (1.5 * PI * GAMMA * r) - 1.0
        );
        assert!(error.abs() < 0.02, "{label}: pull-off error {error}");
    }
}

/// A kinematic sphere, touching at the equilibrium overlap (F = 0, a³ = 9πγR*²/E*), is moved
/// away at `speed` from a plane (or from a second fixed sphere); returns the most attractive
/// force measured and the overlap at which the contact let go.
fn displacement_controlled(against_wall: bool, speed: f64) -> (f64, f64) {
    let t = table(&jkr_keys(GAMMA));
    let pe = PairElastic::of(t.material(0), t.material(0));
    let density = t.material(0).density;
    let r_eff = if against_wall { R } else { 0.5 * R };
    let a_eq = (9.0 * PI * GAMMA * r_eff * r_eff / pe.effective_youngs).cbrt();
    let delta_eq = jkr_overlap(a_eq, r_eff, pe.effective_youngs, GAMMA);
    let (_, delta_c) = critical(r_eff, pe.effective_youngs, GAMMA);
    let mut p = Particles::new();
    let mut walls = Vec::new();
    if against_wall {
        p.push(Vec3::new(0.0, 0.0, R - delta_eq), R, 0, density);
        p.fix(0);
        p.velocity[0] = Vec3::new(0.0, 0.0, speed);
        walls.push(Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z));
    } else {
        p.push(Vec3::ZERO, R, 0, density);
        p.push(Vec3::new(2.0 * R - delta_eq, 0.0, 0.0), R, 0, density);
        p.fix(0);
        p.fix(1);
        p.velocity[1] = Vec3::new(speed, 0.0, 0.0);
    }
    let dt = 5e-6;
    let mut w = world(t, p, walls, dt, Vec3::ZERO);
    let travel = delta_eq - 1.2 * delta_c;
    let steps = (travel / (speed * dt)) as usize;
    let mut most: f64 = 0.0;
    let mut let_go = f64::NAN;
    for _ in 0..steps {
        let overlap = if against_wall {
            R - w.particles.position[0].z
        } else {
            let (i, j) = (index(&w, 0), index(&w, 1));
            2.0 * R - (w.particles.position[j] - w.particles.position[i]).length()
        };
        w.step().unwrap();
        // Attraction pulls the moving sphere back: towards the wall, or towards sphere 0.
        let attraction = if against_wall {
            w.walls[0].force.z
        } else {
            -w.particles.force[index(&w, 1)].x
        };
        most = most.max(attraction);
        if attraction == 0.0 && let_go.is_nan() && overlap < 0.0 {
            let_go = overlap;
        }
    }
    (most, let_go / delta_c)
}

#[test]
fn displacement_controlled_pull_off_from_wall_and_sphere() {
    for (label, wall, r) in [("wall", true, R), ("pair", false, 0.5 * R)] {
        let (measured, let_go) = displacement_controlled(wall, 1e-4);
        let error = measured / curve_pull_off(r) - 1.0;
        println!(
            "{label}: displacement-controlled pull-off {measured:.6e} N, error {error:+.2e}; (3/2)πγR* error {:+.3}; let go at {let_go:.4} δ_c",
            measured / (1.5 * PI * GAMMA * r) - 1.0
        );
        assert!(error.abs() < 0.02, "{label}: pull-off error {error}");
        // The contact ends at δ_c (within one step of travel).
        assert!(
            (let_go - 1.0).abs() < 0.01,
            "{label}: let go at {let_go} δ_c"
        );
    }
}

/// A free sphere stuck at its equilibrium overlap to a plane (or to a fixed sphere) is pulled
/// off by a body force ramped slowly from zero; returns the pulling force at which it came off
/// and the most attractive contact force measured.
fn load_controlled(against_wall: bool) -> (f64, f64) {
    let t = table(&jkr_keys(GAMMA));
    let pe = PairElastic::of(t.material(0), t.material(0));
    let density = t.material(0).density;
    let r_eff = if against_wall { R } else { 0.5 * R };
    let a_eq = (9.0 * PI * GAMMA * r_eff * r_eff / pe.effective_youngs).cbrt();
    let delta_eq = jkr_overlap(a_eq, r_eff, pe.effective_youngs, GAMMA);
    let mut p = Particles::new();
    let mut walls = Vec::new();
    let free = if against_wall {
        walls.push(Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z));
        p.push(Vec3::new(0.0, 0.0, R - delta_eq), R, 0, density)
    } else {
        p.push(Vec3::ZERO, R, 0, density);
        p.fix(0);
        p.push(Vec3::new(0.0, 0.0, 2.0 * R - delta_eq), R, 0, density)
    };
    let mass = p.mass[free as usize];
    let dt = 5e-6;
    let mut w = world(t, p, walls, dt, Vec3::ZERO);
    let target = curve_pull_off(r_eff);
    // From zero to 1.2 × the expected pull-off over 2 s: slow against the ≈ 1 ms contact
    // period, so the sphere follows the curve.
    let ramp = 1.2 * target / 2.0 / mass;
    let mut most: f64 = 0.0;
    for _ in 0..(2.0 / dt) as usize {
        w.config.gravity = Vec3::new(0.0, 0.0, ramp * w.time);
        w.step().unwrap();
        let k = index(&w, free);
        let contact = w.particles.force[k].z - mass * w.config.gravity.z;
        most = most.max(-contact);
        // Came off: the contact no longer acts once the gap has opened.
        let gap = w.particles.position[k].z - if against_wall { R } else { 2.0 * R };
        if gap > 0.0 && contact.abs() < 1e-9 * target {
            return (mass * w.config.gravity.z, most);
        }
    }
    panic!("the sphere never came off");
}

#[test]
fn load_controlled_pull_off_from_wall_and_sphere() {
    for (label, wall, r) in [("wall", true, R), ("pair", false, 0.5 * R)] {
        let (load, most) = load_controlled(wall);
        let load_error = load / curve_pull_off(r) - 1.0;
        let force_error = most / curve_pull_off(r) - 1.0;
        println!(
            "{label}: load-controlled pull-off load {load:.6e} N (error {load_error:+.2e}), most attractive contact force {most:.6e} N (error {force_error:+.2e}); (3/2)πγR* error {:+.3}",
            load / (1.5 * PI * GAMMA * r) - 1.0
        );
        assert!(
            load_error.abs() < 0.02,
            "{label}: pull-off load error {load_error}"
        );
        assert!(
            force_error.abs() < 0.02,
            "{label}: contact force error {force_error}"
        );
    }
}

/// Positions and velocities after a short run of a small heap on a floor.
fn heap_run(t: MaterialTable) -> Vec<[u64; 6]> {
    let density = t.material(0).density;
    let mut p = Particles::new();
    for k in 0..8 {
        let x = 0.3 * R * (k as f64 * 1.7).sin();
        let y = 0.3 * R * (k as f64 * 2.3).cos();
        let id = p.push(Vec3::new(x, y, R + k as f64 * 2.1 * R), R, 0, density);
        p.velocity[id as usize] = Vec3::new(0.05 * (k as f64).cos(), 0.0, -0.2);
    }
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], 2e-6, Vec3::new(0.0, 0.0, -9.81));
    let mut most_contacts = 0;
    for step in 0..20_000 {
        w.step().unwrap();
        if step % 100 == 0 {
            most_contacts = most_contacts.max(w.contact_count());
        }
    }
    assert!(most_contacts >= 3, "the run must exercise contacts");
    (0..w.particles.len() as u32)
        .map(|id| {
            let k = index(&w, id);
            let (x, v) = (w.particles.position[k], w.particles.velocity[k]);
            [x.x, x.y, x.z, v.x, v.y, v.z].map(f64::to_bits)
        })
        .collect()
}

#[test]
fn zero_surface_energy_is_bitwise_hertz_mindlin() {
    for options in [
        "",
        "normal_force = \"clamped\"\nfriction_cap = \"spring\"\ntangential_spring = \"displacement\"",
    ] {
        let hertz = heap_run(table(&format!(
            "restitution = 0.5\nstatic_friction = 0.5\n{options}"
        )));
        let jkr = heap_run(table(&format!("{}\n{options}", jkr_keys(0.0))));
        assert_eq!(hertz, jkr, "options [{options}]");
        // And cohesion changes the result, so the comparison can tell them apart.
        let sticky = heap_run(table(&format!("{}\n{options}", jkr_keys(GAMMA))));
        assert_ne!(hertz, sticky);
    }
}

fn build_model(interaction: &str) -> Result<MaterialTable, String> {
    let text = format!(
        "[[material]]\nname = \"m\"\ndensity = 1000.0\nshear_modulus = 1.0e6\npoisson_ratio = 0.3\n\n[[interaction]]\nmaterials = [\"m\", \"m\"]\n{interaction}\n"
    );
    let spec: ModelSpec = toml::from_str(&text).expect("model text parses");
    spec.build("jkr model")
}

#[test]
fn model_file_names_the_law_and_checks_surface_energy() {
    let t = build_model(&jkr_keys(0.25)).expect("jkr model builds");
    let law = &t.interaction(0, 0).unwrap().contact;
    assert_eq!(law.name(), "hertz_mindlin_jkr");
    assert_eq!(law.restitution(), Some(0.5));
    assert!(law.max_gap(R) > 0.0);
    // Larger γ reaches further.
    let weaker = build_model(&jkr_keys(0.1)).unwrap();
    assert!(weaker.interaction(0, 0).unwrap().contact.max_gap(R) < law.max_gap(R));
    for (keys, needle) in [
        (jkr_keys(-0.1), "surface_energy"),
        (
            "law = \"hertz_mindlin_jkr\"\nrestitution = 0.5\nstatic_friction = 0.5".to_string(),
            "surface_energy",
        ),
        (
            format!("{}\nsurface_enrgy = 0.1", jkr_keys(0.1)),
            "surface_enrgy",
        ),
    ] {
        let err = build_model(&keys).err().expect("must be rejected");
        assert!(err.contains(needle), "error '{err}' should name '{needle}'");
    }
}
