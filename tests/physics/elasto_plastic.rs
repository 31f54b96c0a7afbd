//! The elasto-plastic (Thornton) contact law: Hertz–Mindlin bit for bit when it cannot yield;
//! a head-on impact without viscous damping rebounds with the restitution its loading and
//! unloading curves give; restitution falls and the peak force grows more slowly than Hertz's
//! with impact speed.

use crate::common;

use common::{contact_geometry as geometry, index, table, world};
use dibble::dem::contact::normal::plastic::Plastic;
use dibble::dem::contact::{Composed, ContactHistory, ContactLaw};
use dibble::dem::particles::Particles;
use dibble::dem::Vec3;
use std::f64::consts::PI;

const RADIUS: f64 = 0.002;
const YIELD_PRESSURE: f64 = 2.0e5;

/// Relative speed after and before, and the peak normal force, of two equal spheres meeting
/// head-on at relative speed `speed` under the plastic law with no viscous damping.
fn impact(speed: f64) -> (f64, f64, f64, f64) {
    let t = table(&format!(
        "law = \"hertz_mindlin_plastic\"\nrestitution = 1.0\nstatic_friction = 0.0\nyield_pressure = {YIELD_PRESSURE:e}"
    ));
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::ZERO, RADIUS, 0, density);
    p.push(Vec3::new(0.0, 0.0, 2.0 * RADIUS + 1e-6), RADIUS, 0, density);
    let mass = p.mass[0];
    let mut w = world(t, p, vec![], 2e-8, Vec3::ZERO);
    let (a, b) = (index(&w, 0), index(&w, 1));
    w.particles.velocity[a] = Vec3::new(0.0, 0.0, 0.5 * speed);
    w.particles.velocity[b] = Vec3::new(0.0, 0.0, -0.5 * speed);
    let mut peak: f64 = 0.0;
    let mut touched = false;
    for _ in 0..2_000_000 {
        w.step().unwrap();
        let (a, b) = (index(&w, 0), index(&w, 1));
        let gap = (w.particles.position[b] - w.particles.position[a]).length() - 2.0 * RADIUS;
        let force = w.particles.force[a].length();
        peak = peak.max(force);
        touched |= gap < 0.0;
        if touched && force == 0.0 && w.particles.velocity[b].z > w.particles.velocity[a].z {
            break;
        }
    }
    let (a, b) = (index(&w, 0), index(&w, 1));
    let after = w.particles.velocity[b].z - w.particles.velocity[a].z;
    (after, speed, peak, mass)
}

/// Effective modulus E* of the common test material (G 1 MPa, ν 0.3) with itself.
fn effective_youngs() -> f64 {
    let (g, nu) = (1.0e6, 0.3);
    let e = 2.0 * g * (1.0 + nu);
    e / (2.0 * (1.0 - nu * nu))
}

/// Restitution from the two curves: the kinetic energy ½ m* v² is spent along the loading
/// curve up to δ_max; what returns is the area under the unloading Hertz curve.
fn expected_restitution(speed: f64, mass: f64) -> f64 {
    let law = Plastic::new(effective_youngs(), YIELD_PRESSURE);
    let r = 0.5 * RADIUS;
    let m = 0.5 * mass;
    let energy = 0.5 * m * speed * speed;
    let dy = law.yield_overlap(r);
    let (fy, _) = law.elastic_force(dy, dy, r);
    let wy = 0.4 * fy * dy;
    assert!(energy > wy, "the impact must yield");
    // F_y x + ½ π p_y R* x² = energy − W_y, x = δ_max − δ_y.
    let k = PI * YIELD_PRESSURE * r;
    let x = (-fy + (fy * fy + 2.0 * k * (energy - wy)).sqrt()) / k;
    let dmax = dy + x;
    let (fmax, _) = law.elastic_force(dmax, dmax, r);
    let dp = law.plastic_overlap(dmax, r);
    (0.4 * fmax * (dmax - dp) / energy).sqrt()
}

#[test]
fn plastic_impact_returns_the_energy_under_the_unloading_curve() {
    let mut restitutions = Vec::new();
    let mut peaks = Vec::new();
    for speed in [0.5, 1.0, 2.0] {
        let (after, before, peak, mass) = impact(speed);
        let e = after / before;
        let expected = expected_restitution(speed, mass);
        eprintln!("v {speed} m/s: e {e:.5} vs {expected:.5}, peak {peak:.5} N");
        assert!(
            (e / expected - 1.0).abs() < 0.01,
            "v {speed}: restitution {e} vs {expected}"
        );
        restitutions.push(e);
        peaks.push(peak);
    }
    assert!(restitutions.windows(2).all(|w| w[1] < w[0]));
    // Above yield the peak force grows about linearly with speed, slower than Hertz's v^1.2.
    let growth = peaks[2] / peaks[1];
    assert!(growth < 2.0f64.powf(1.2) * 0.95, "peak growth {growth}");
}

#[test]
fn slow_impact_below_yield_is_elastic() {
    let (after, before, _, _) = impact(0.02);
    let e = after / before;
    assert!((e - 1.0).abs() < 1e-3, "restitution {e}");
}

#[test]
fn infinite_yield_pressure_is_hertz_mindlin_bit_for_bit() {
    let hertz = Composed::hertz_mindlin(1.0e6, 4.0e5, 0.4, 0.5);
    let plastic = hertz
        .clone()
        .with_normal(Plastic::new(1.0e6, f64::INFINITY));
    let (mut h1, mut h2) = (ContactHistory::default(), ContactHistory::default());
    for k in 0..200 {
        let s = (k as f64 * 0.05).sin();
        let g = geometry(
            1e-5 * (1.0 + s),
            1e-3,
            Vec3::new(0.01 * s, -0.02, 0.1 * s.cos()),
        );
        let (a, b) = (hertz.force(&g, &mut h1), plastic.force(&g, &mut h2));
        assert_eq!(a.force, b.force);
        assert_eq!(a.normal_force.to_bits(), b.normal_force.to_bits());
        assert_eq!(h1, h2);
    }
}

#[test]
fn unloaded_contact_remembers_its_indentation() {
    let e = 1.0e6;
    let curve = Plastic::new(e, 1.0e5);
    let law = Composed::hertz_mindlin(e, 4e5, 1.0, 0.5).with_normal(curve.clone());
    let r = 1e-3;
    let dy = curve.yield_overlap(r);
    let geometry = |overlap: f64| geometry(overlap, r, Vec3::ZERO);
    let mut h = ContactHistory::default();
    let loaded = law.force(&geometry(5.0 * dy), &mut h).normal_force;
    assert_eq!(h.max_overlap, 5.0 * dy);
    let dp = curve.plastic_overlap(5.0 * dy, r);
    // Below δ_p the surfaces have parted: no force, but the history stays.
    let parted = law.force(&geometry(0.9 * dp), &mut h);
    assert!(!parted.active && parted.normal_force == 0.0 && h.max_overlap == 5.0 * dy);
    // Reloading retraces the unloading curve up to the old maximum...
    let back = law.force(&geometry(5.0 * dy), &mut h).normal_force;
    assert!((back / loaded - 1.0).abs() < 1e-12, "{back} vs {loaded}");
    // ...and a contact that ends forgets it.
    law.force(&geometry(-1e-9), &mut h);
    assert_eq!(h, ContactHistory::default());
}
