//! The hysteretic Hertz–Mindlin contact law: a load cycle returns e_p² of its work at any
//! depth, so a head-on impact without viscous damping rebounds with e_p at every speed; it is
//! Hertz–Mindlin bit for bit at e_p = 1; reloading below the largest overlap retraces the
//! unloading curve without loss.

use crate::common;

use common::{contact_geometry, index, table, world};
use dibble::dem::contact::normal::hysteretic::Hysteretic;
use dibble::dem::contact::normal::NormalCurve;
use dibble::dem::contact::{Composed, ContactGeometry, ContactHistory, ContactLaw};
use dibble::dem::particles::Particles;
use dibble::dem::Vec3;

const RADIUS: f64 = 0.002;

/// A contact along z at `overlap`, at rest.
fn geometry(overlap: f64, r: f64) -> ContactGeometry {
    contact_geometry(overlap, r, Vec3::ZERO)
}

/// Relative speed after over before of two equal spheres meeting head-on at `speed` under the
/// hysteretic law with plastic restitution `e_p` and no viscous damping, and the steps the
/// contact lasted.
fn impact(speed: f64, e_p: f64) -> (f64, usize) {
    let t = table(&format!(
        "law = \"hertz_mindlin_hysteretic\"\nrestitution = 1.0\nstatic_friction = 0.0\nplastic_restitution = {e_p}"
    ));
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::ZERO, RADIUS, 0, density);
    p.push(Vec3::new(0.0, 0.0, 2.0 * RADIUS + 1e-7), RADIUS, 0, density);
    let mut w = world(t, p, vec![], 1e-8, Vec3::ZERO);
    let (a, b) = (index(&w, 0), index(&w, 1));
    w.particles.velocity[a] = Vec3::new(0.0, 0.0, 0.5 * speed);
    w.particles.velocity[b] = Vec3::new(0.0, 0.0, -0.5 * speed);
    let (mut touched, mut steps) = (false, 0);
    for _ in 0..5_000_000 {
        w.step().unwrap();
        let (a, b) = (index(&w, 0), index(&w, 1));
        let force = w.particles.force[a].length();
        if force > 0.0 {
            touched = true;
            steps += 1;
        }
        if touched && force == 0.0 && w.particles.velocity[b].z > w.particles.velocity[a].z {
            break;
        }
    }
    let (a, b) = (index(&w, 0), index(&w, 1));
    let after = w.particles.velocity[b].z - w.particles.velocity[a].z;
    (after / speed, steps)
}

/// Work of the law's normal force along the overlaps `path` (trapezoids), history carried.
fn work_along(law: &Composed, path: &[f64], r: f64, h: &mut ContactHistory) -> f64 {
    let mut work = 0.0;
    let mut last: Option<(f64, f64)> = None;
    for &d in path {
        let f = law.force(&geometry(d, r), h).normal_force;
        if let Some((d0, f0)) = last {
            work += 0.5 * (f + f0) * (d - d0);
        }
        last = Some((d, f));
    }
    work
}

fn ramp(from: f64, to: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|k| from + (to - from) * k as f64 / n as f64)
        .collect()
}

#[test]
fn impact_rebounds_with_the_plastic_restitution_at_every_speed() {
    // Tolerance 0.5 %: the time step (10 ns) resolves the stiff unloading branch with
    // hundreds of steps; the residual is the step's discretisation of the turning point.
    for e_p in [0.8, 0.5] {
        for speed in [0.2, 1.0, 3.0] {
            let (e, steps) = impact(speed, e_p);
            eprintln!("e_p {e_p}, v {speed} m/s: e {e:.5} over {steps} steps");
            assert!(steps > 100, "contact under-resolved: {steps} steps");
            assert!((e / e_p - 1.0).abs() < 0.005, "e_p {e_p}, v {speed}: e {e}");
        }
    }
}

#[test]
fn a_load_cycle_returns_the_square_of_the_plastic_restitution() {
    let e_star = 1.0e6;
    let r = 1e-3;
    for e_p in [0.9, 0.6, 0.3] {
        let law = Composed::hertz_mindlin(e_star, 4e5, 1.0, 0.5)
            .with_normal(Hysteretic::new(e_star, e_p));
        for depth in [1e-6, 2e-5, 1e-4] {
            let mut h = ContactHistory::default();
            let put_in = work_along(&law, &ramp(0.0, depth, 20_000), r, &mut h);
            let back = -work_along(&law, &ramp(depth, 0.0, 20_000), r, &mut h);
            let hertz = 8.0 / 15.0 * e_star * r.sqrt() * depth.powf(2.5);
            // Trapezoids on 20 000 intervals: 1e-6 relative.
            assert!(
                (put_in / hertz - 1.0).abs() < 1e-6,
                "loading work {put_in} vs {hertz}"
            );
            let ratio = back / put_in;
            assert!(
                (ratio / (e_p * e_p) - 1.0).abs() < 1e-4,
                "e_p {e_p}, δ {depth}: returned {ratio}"
            );
        }
    }
}

#[test]
fn reloading_below_the_largest_overlap_is_elastic() {
    let e_star = 1.0e6;
    let r = 1e-3;
    let law =
        Composed::hertz_mindlin(e_star, 4e5, 1.0, 0.5).with_normal(Hysteretic::new(e_star, 0.5));
    let mut h = ContactHistory::default();
    work_along(&law, &ramp(0.0, 5e-5, 1000), r, &mut h);
    assert_eq!(h.max_overlap, 5e-5);
    // A cycle between 4.5e-5 and 4.9e-5 returns what it took, to the trapezoids' accuracy.
    let down = work_along(&law, &ramp(5e-5, 4.5e-5, 10_000), r, &mut h);
    let up = work_along(&law, &ramp(4.5e-5, 4.9e-5, 10_000), r, &mut h);
    let down_again = work_along(&law, &ramp(4.9e-5, 4.5e-5, 10_000), r, &mut h);
    assert!(
        (up + down_again).abs() < 1e-8 * up.abs(),
        "{up} vs {down_again}"
    );
    assert!(down < 0.0 && h.max_overlap == 5e-5);
    // Below δ_p = 0.75 δ_max the surfaces part; the indentation is kept until the pair
    // separates geometrically.
    let parted = law.force(&geometry(3.7e-5, r), &mut h);
    assert!(!parted.active && parted.normal_force == 0.0 && h.max_overlap == 5e-5);
    law.force(&geometry(-1e-9, r), &mut h);
    assert_eq!(h, ContactHistory::default());
}

#[test]
fn plastic_restitution_one_is_hertz_mindlin_bit_for_bit() {
    let hertz = Composed::hertz_mindlin(1.0e6, 4.0e5, 0.4, 0.5);
    let law = hertz.clone().with_normal(Hysteretic::new(1.0e6, 1.0));
    let (mut h1, mut h2) = (ContactHistory::default(), ContactHistory::default());
    for k in 0..200 {
        let s = (k as f64 * 0.05).sin();
        let mut g = geometry(1e-5 * (1.0 + s), 1e-3);
        g.relative_velocity = Vec3::new(0.01 * s, -0.02, 0.1 * s.cos());
        let (a, b) = (hertz.force(&g, &mut h1), law.force(&g, &mut h2));
        assert_eq!(a.force, b.force);
        assert_eq!(a.normal_force.to_bits(), b.normal_force.to_bits());
        assert_eq!(h1, h2);
    }
}

#[test]
fn model_files_check_the_plastic_restitution() {
    for bad in ["0.0", "1.5", "-0.2"] {
        let text = format!(
            "[[material]]\nname = \"m\"\ndensity = 1000.0\nshear_modulus = 1e6\npoisson_ratio = 0.3\n\n[[interaction]]\nmaterials = [\"m\", \"m\"]\nlaw = \"hertz_mindlin_hysteretic\"\nrestitution = 0.5\nstatic_friction = 0.5\nplastic_restitution = {bad}\n"
        );
        let spec: dibble::model::ModelSpec = toml::from_str(&text).expect("model text parses");
        let err = spec.build("bad.toml").map(|_| ()).expect_err(bad);
        assert!(
            err.contains("plastic_restitution") && err.contains("bad.toml"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn the_unloading_branch_is_one_over_e_squared_times_stiffer_where_it_leaves_the_loading_one() {
    // What the time step's choice of slow materials relies on: a compacting bed's contacts
    // are 1/e_p² times stiffer on their way back, so their own time is √ that shorter.
    let (e_star, r, d_max) = (1.0e6, 1.5e-3, 2e-5);
    for e_p in [0.3, 0.6, 0.9] {
        let law = Hysteretic::new(e_star, e_p);
        let h = 1e-4 * d_max;
        let loading = (law.elastic_force(d_max, d_max, r).0
            - law.elastic_force(d_max - h, d_max - h, r).0)
            / h;
        let unloading =
            (law.elastic_force(d_max, d_max, r).0 - law.elastic_force(d_max - h, d_max, r).0) / h;
        let ratio = unloading / loading;
        let stated = law.unloading_stiffening();
        eprintln!(
            "e_p {e_p}: unloading / loading stiffness {ratio:.4} (stated {stated:.4}, 1/e² {:.4})",
            1.0 / (e_p * e_p)
        );
        assert!(
            (ratio / stated - 1.0).abs() < 1e-3,
            "{ratio} against {stated}"
        );
        assert!((stated * e_p * e_p - 1.0).abs() < 1e-12);
    }
}
