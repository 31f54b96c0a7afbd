//! Bonded-particle model: stiffness of a two-sphere beam in tension, compression, bending,
//! twist and shear; breakage at the tensile and shear strengths (and never in compression);
//! yield (elastic–perfectly plastic in tension, bending and shear, the set it keeps, tearing
//! at the plastic limit); the fastest free oscillation of a bond's springs, against a ringing
//! pair;
//! determinism across thread counts, rebuilds and reordering; an unbreakable cluster dropped
//! on a floor; and bond formation.

use crate::common;

use common::{index, table, world};
use dibble::dem::bonds::{BondParams, BreakMode};
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::world::World;
use dibble::dem::Vec3;
use dibble::rng::SplitMix64;

const RADIUS: f64 = 0.002;
/// Gap between the two spheres of the beam, so that no contact force mixes in.
const GAP: f64 = 1e-5;
const DT: f64 = 1e-5;

fn stiff_params(tensile_strength: f64, shear_strength: f64) -> BondParams {
    BondParams::new(1e10, 7e9, tensile_strength, shear_strength, 0.001)
}

/// Two spheres on the z axis, bonded with `params`, both moved kinematically (fixed, with
/// imposed velocities): particle 0 at the origin, particle 1 above it.
fn beam(params: BondParams) -> World {
    bonded_pair(params, DT, true)
}

/// The two spheres of [`beam`], a gap apart and bonded with `params`, stepped at `dt`: fixed
/// (moved kinematically) or free.
fn bonded_pair(params: BondParams, dt: f64, fixed: bool) -> World {
    let t = table("restitution = 0.5\nstatic_friction = 0.0");
    let density = t.material(0).density;
    let mut p = Particles::new();
    p.push(Vec3::ZERO, RADIUS, 0, density);
    p.push(Vec3::new(0.0, 0.0, 2.0 * RADIUS + GAP), RADIUS, 0, density);
    if fixed {
        p.fix(0);
        p.fix(1);
    }
    let mut w = world(t, p, vec![], dt, Vec3::ZERO);
    assert_eq!(w.form_bonds(|_, _| Some(params), 1.01), 1);
    w
}

/// Imposes velocities and spins on the two beam particles (by stable id).
fn drive(w: &mut World, velocity: [Vec3; 2], omega: [Vec3; 2]) {
    for id in 0..2 {
        let k = index(w, id);
        w.particles.velocity[k] = velocity[id as usize];
        w.particles.omega[k] = omega[id as usize];
    }
}

fn run(w: &mut World, steps: usize) {
    for _ in 0..steps {
        w.step().unwrap();
    }
}

fn relative_error(measured: f64, expected: f64) -> f64 {
    (measured / expected - 1.0).abs()
}

#[test]
fn axial_stiffness_is_normal_stiffness_times_area() {
    for sign in [1.0, -1.0] {
        let params = stiff_params(f64::INFINITY, f64::INFINITY);
        let mut w = beam(params);
        let u = sign * 1e-3;
        drive(
            &mut w,
            [Vec3::new(0.0, 0.0, -u), Vec3::new(0.0, 0.0, u)],
            [Vec3::ZERO; 2],
        );
        run(&mut w, 100);
        let (a, b) = (index(&w, 0), index(&w, 1));
        let stretch =
            (w.particles.position[b] - w.particles.position[a]).length() - (2.0 * RADIUS + GAP);
        let bond = w.bonds.bond(0);
        let area = bond.properties.area();
        let stiffness = -bond.normal_force / stretch;
        let err = relative_error(stiffness, params.normal_stiffness * area);
        eprintln!(
            "axial ({}): F_n/Δx error {err:.2e}",
            if sign > 0.0 { "tension" } else { "compression" }
        );
        assert!(stretch.abs() > 1e-6, "the pair moved by {stretch}");
        assert!(
            err < 0.01,
            "axial stiffness {stiffness} vs {}",
            params.normal_stiffness * area
        );
        // The gather applies the bond force: on particle 1 it is F_n along +z.
        let on_b = w.particles.force[b];
        assert!(
            relative_error(on_b.z, bond.normal_force) < 1e-9,
            "force on particle 1 {on_b:?}"
        );
        assert!(on_b.x.abs() + on_b.y.abs() < 1e-12 * on_b.z.abs());
        assert_eq!(w.particles.force[a], -on_b);
    }
}

#[test]
fn bending_stiffness_is_normal_stiffness_times_half_polar_moment() {
    let params = stiff_params(f64::INFINITY, f64::INFINITY);
    let mut w = beam(params);
    let spin = 0.05;
    drive(
        &mut w,
        [Vec3::ZERO; 2],
        [Vec3::new(-spin, 0.0, 0.0), Vec3::new(spin, 0.0, 0.0)],
    );
    let steps = 100;
    run(&mut w, steps);
    let angle = 2.0 * spin * steps as f64 * DT;
    let bond = w.bonds.bond(0);
    let expected = params.normal_stiffness * 0.5 * bond.properties.polar_moment();
    let stiffness = -bond.bending_moment.x / angle;
    let err = relative_error(stiffness, expected);
    eprintln!("bending: M_t/θ error {err:.2e}");
    assert!(err < 0.01, "bending stiffness {stiffness} vs {expected}");
    assert!(
        bond.shear_force.length() < 1e-12,
        "symmetric bending shears nothing"
    );
    // The moment reaches the particles: +M on particle 1, −M on particle 0.
    let b = index(&w, 1);
    assert!(relative_error(w.particles.torque[b].x, bond.bending_moment.x) < 1e-9);
    assert!(relative_error(w.particles.torque[index(&w, 0)].x, -bond.bending_moment.x) < 1e-9);
}

#[test]
fn twist_stiffness_is_shear_stiffness_times_polar_moment() {
    let params = stiff_params(f64::INFINITY, f64::INFINITY);
    let mut w = beam(params);
    let spin = 0.05;
    drive(
        &mut w,
        [Vec3::ZERO; 2],
        [Vec3::new(0.0, 0.0, -spin), Vec3::new(0.0, 0.0, spin)],
    );
    let steps = 100;
    run(&mut w, steps);
    let angle = 2.0 * spin * steps as f64 * DT;
    let bond = w.bonds.bond(0);
    let expected = params.shear_stiffness * bond.properties.polar_moment();
    let stiffness = -bond.twist_moment.z / angle;
    let err = relative_error(stiffness, expected);
    eprintln!("twist: M_n/θ error {err:.2e}");
    assert!(err < 0.01, "twist stiffness {stiffness} vs {expected}");
    assert!(bond.bending_moment.length() < 1e-15 && bond.normal_force.abs() < 1e-12);
}

#[test]
fn shear_stiffness_is_shear_stiffness_times_area() {
    let params = stiff_params(f64::INFINITY, f64::INFINITY);
    let mut w = beam(params);
    let u = 2e-3;
    drive(
        &mut w,
        [Vec3::ZERO, Vec3::new(u, 0.0, 0.0)],
        [Vec3::ZERO; 2],
    );
    let steps = 100;
    run(&mut w, steps);
    let slide = u * steps as f64 * DT;
    let bond = w.bonds.bond(0);
    let expected = params.shear_stiffness * bond.properties.area();
    let stiffness = bond.shear_force.length() / slide;
    let err = relative_error(stiffness, expected);
    eprintln!("shear: F_t/Δ error {err:.2e}");
    assert!(err < 0.01, "shear stiffness {stiffness} vs {expected}");
    assert!(
        bond.shear_force.x < 0.0,
        "the shear force on 1 opposes its motion"
    );
    // Angular momentum balance: the shear force also turns both particles the same way.
    let (ta, tb) = (
        w.particles.torque[index(&w, 0)],
        w.particles.torque[index(&w, 1)],
    );
    assert!(ta.y > 0.0 && tb.y > 0.0, "torques {ta:?} {tb:?}");
}

/// Pulls the beam apart (or pushes it together) at a slow constant rate until the bond breaks
/// or `max_steps` pass; returns the tensile stress of the last step it was intact.
fn load_until_break(w: &mut World, velocity: [Vec3; 2], max_steps: usize) -> f64 {
    drive(w, velocity, [Vec3::ZERO; 2]);
    let mut last_intact = 0.0;
    for _ in 0..max_steps {
        w.step().unwrap();
        let bond = w.bonds.bond(0);
        if !bond.is_intact() {
            break;
        }
        last_intact = bond.tensile_stress();
    }
    last_intact
}

#[test]
fn bond_breaks_in_tension_at_the_tensile_strength_and_never_in_compression() {
    let strength = 2e5;
    let params = stiff_params(strength, f64::INFINITY);
    // Breaking stretch 20 µm, reached in about 1000 steps.
    let u = 1e-3;
    let mut w = beam(params);
    let pull = [Vec3::new(0.0, 0.0, -u), Vec3::new(0.0, 0.0, u)];
    let start = w.step_count;
    let sigma = load_until_break(&mut w, pull, 5000);
    let bond = w.bonds.bond(0);
    let breakage = bond.broken.expect("the bond broke");
    let err = relative_error(sigma, strength);
    eprintln!(
        "tension: −F_n/A at breakage error {err:.2e} (step {}, stress above σ_c {:.2e})",
        breakage.step,
        breakage.tensile_stress / strength - 1.0
    );
    assert_eq!(breakage.mode, BreakMode::Tension);
    assert!(breakage.tensile_stress > strength && sigma <= strength);
    assert!(err < 0.02, "broke at {sigma} Pa, strength {strength}");
    assert_eq!(w.bonds.broken_since(start).len(), 1);
    assert!(w.bonds.broken_since(breakage.step).is_empty());
    assert_eq!((w.bonds.intact_count(), w.bonds.broken_count()), (0, 1));
    // Broken: it exerts nothing, even when the pair is pushed back.
    run(&mut w, 10);
    drive(&mut w, [pull[1], pull[0]], [Vec3::ZERO; 2]);
    run(&mut w, 500);
    assert!(w.bonds.bond(0).broken == Some(breakage));
    assert_eq!(w.particles.force[index(&w, 1)], Vec3::ZERO);
    // The same and ten times the load in compression: never breaks.
    let mut w = beam(params);
    load_until_break(&mut w, [pull[1], pull[0]], 10_000);
    let bond = w.bonds.bond(0);
    assert!(
        bond.is_intact(),
        "compression broke the bond: {:?}",
        bond.broken
    );
    assert!(
        bond.normal_force / bond.properties.area() > 9.9 * strength,
        "compressive stress {} only",
        bond.normal_force / bond.properties.area()
    );
}

#[test]
fn bond_breaks_in_shear_at_the_shear_strength() {
    let strength = 1.5e5;
    let params = stiff_params(f64::INFINITY, strength);
    let mut w = beam(params);
    let u = 2e-3;
    drive(
        &mut w,
        [Vec3::ZERO, Vec3::new(u, 0.0, 0.0)],
        [Vec3::ZERO; 2],
    );
    let mut last_intact = 0.0;
    for _ in 0..5000 {
        w.step().unwrap();
        let bond = w.bonds.bond(0);
        if !bond.is_intact() {
            break;
        }
        last_intact = bond.shear_stress();
    }
    let breakage = w.bonds.bond(0).broken.expect("the bond broke");
    let err = relative_error(last_intact, strength);
    eprintln!("shear: |F_t|/A at breakage error {err:.2e}");
    assert_eq!(breakage.mode, BreakMode::Shear);
    assert!(err < 0.02, "broke at {last_intact} Pa, strength {strength}");
}

/// Steps until the bond's normal force changes sign (at most `max_steps`); returns the count.
/// Steps between the first and the last of the first `crossings` sign changes of `signal`
/// along a run, over their number less one: half a period.
fn half_period_steps(w: &mut World, signal: impl Fn(&World) -> f64, crossings: usize) -> f64 {
    let mut sign = signal(w).signum();
    let mut at = Vec::new();
    for k in 1..=1_000_000usize {
        w.step().unwrap();
        let s = signal(w).signum();
        if s != sign && s != 0.0 {
            at.push(k as f64);
            sign = s;
            if at.len() == crossings {
                break;
            }
        }
    }
    assert_eq!(at.len(), crossings, "the spring did not oscillate");
    (at[crossings - 1] - at[0]) / (crossings - 1) as f64
}

/// Rings a free bonded pair of `params` by moving its spheres apart at ±`velocity`: the
/// fastest oscillation is `spring` at `expected` (rad/s), and the signal `load` rings at it.
fn rings_at(
    params: BondParams,
    spring: dibble::dem::bonds::BondSpring,
    expected: impl Fn(f64) -> f64,
    velocity: Vec3,
    load: impl Fn(&World) -> f64,
) {
    let dt = 1e-7;
    let mut w = bonded_pair(params, dt, false);
    let o = w
        .bonds
        .fastest_oscillation(&w.particles, |_, _| true)
        .unwrap();
    assert_eq!(o.spring, spring);
    let expected = expected(w.particles.mass[0]);
    assert!(
        relative_error(o.omega, expected) < 1e-12,
        "{} {expected}",
        o.omega
    );
    drive(&mut w, [-velocity, velocity], [Vec3::ZERO; 2]);
    let half = half_period_steps(&mut w, load, 7);
    let measured = std::f64::consts::PI / (half * dt);
    assert!(
        relative_error(measured, o.omega) < 0.01,
        "ω {measured} against {}",
        o.omega
    );
}

#[test]
fn fastest_bond_oscillation_is_the_period_a_free_pair_rings_at() {
    use dibble::dem::bonds::BondSpring;
    let area = std::f64::consts::PI * 0.001 * 0.001;
    // Normal spring alone (the shear springs a thousandth): ω² = 2 S_n A / m, rung by
    // pulling the pair apart.
    rings_at(
        BondParams::new(1e10, 1e7, f64::INFINITY, f64::INFINITY, 0.001),
        BondSpring::Normal,
        |m| (2.0 * 1e10 * area / m).sqrt(),
        Vec3::new(0.0, 0.0, 1e-3),
        |w| w.bonds.bond(0).normal_force,
    );
    // Shear spring alone (the normal springs a thousandth), with the levers: ω² = S_t A
    // (2/m + 2 r²/I) = 7 S_t A / m for solid spheres, rung by shearing the pair.
    rings_at(
        BondParams::new(1e7, 1e10, f64::INFINITY, f64::INFINITY, 0.001),
        BondSpring::Shear,
        |m| (7.0 * 1e10 * area / m).sqrt(),
        Vec3::new(1e-3, 0.0, 0.0),
        |w| w.bonds.bond(0).shear_force.x,
    );
    let dt = 1e-7;
    let mass = |w: &World| w.particles.mass[0];
    // A compacting bond unloads 1/e_b² stiffer: its normal spring rings 1/e_b faster there.
    let params = BondParams::new(1e10, 1e7, f64::INFINITY, f64::INFINITY, 0.001)
        .with_compression_restitution(0.5);
    let w = bonded_pair(params, dt, false);
    let o = w
        .bonds
        .fastest_oscillation(&w.particles, |_, _| true)
        .unwrap();
    assert_eq!(o.spring, BondSpring::CompactedNormal);
    let expected = (2.0 * 1e10 * area / mass(&w)).sqrt() / 0.5;
    assert!(
        relative_error(o.omega, expected) < 1e-12,
        "{} {expected}",
        o.omega
    );
    assert!((o.steps_per_period(dt) - std::f64::consts::TAU / (expected * dt)).abs() < 1e-9);
    // Bonds not picked, or none: nothing.
    assert!(w
        .bonds
        .fastest_oscillation(&w.particles, |_, _| false)
        .is_none());
}

fn steps_until_normal_force_crosses_zero(w: &mut World, max_steps: usize) -> usize {
    let start_sign = w.bonds.bond(0).normal_force.signum();
    for k in 1..=max_steps {
        w.step().unwrap();
        if w.bonds.bond(0).normal_force.signum() != start_sign {
            return k;
        }
    }
    max_steps
}

#[test]
fn yielding_bond_flows_at_the_tensile_yield_unloads_elastically_and_keeps_the_set() {
    // σ_y = 1e5 Pa below σ_c = 2e5 Pa: stretched at 2e-8 m a step, the bond is elastic for the
    // 1e-5 m that σ_y A / k takes (500 steps), then carries σ_y A while it flows; after 1000
    // steps 1e-5 m of it is plastic. Pushed back at the same rate, it unloads at the bond
    // stiffness and is at zero force 500 steps later, with the set 1e-5 m kept; it never
    // breaks, the stress never passing σ_y.
    let (yield_stress, strength) = (1e5, 2e5);
    let params =
        stiff_params(strength, f64::INFINITY).with_yield(yield_stress, f64::INFINITY, Some(1.0));
    let mut w = beam(params);
    let props = w.bonds.bond(0).properties;
    let (area, k) = (props.area(), props.normal_stiffness * props.area());
    let u = 1e-3;
    let pull = [Vec3::new(0.0, 0.0, -u), Vec3::new(0.0, 0.0, u)];
    drive(&mut w, pull, [Vec3::ZERO; 2]);
    let mut largest_stress: f64 = 0.0;
    for _ in 0..1000 {
        w.step().unwrap();
        largest_stress = largest_stress.max(w.bonds.bond(0).tensile_stress());
    }
    let bond = w.bonds.bond(0);
    assert!(bond.is_intact());
    assert!(
        relative_error(-bond.normal_force, yield_stress * area) < 1e-9,
        "flowing force {} vs σ_y A {}",
        -bond.normal_force,
        yield_stress * area
    );
    assert!(largest_stress <= yield_stress * (1.0 + 1e-12));
    let stretch = 2.0 * u * DT * 1000.0;
    let plastic = stretch - yield_stress * area / k;
    assert!(
        relative_error(bond.plastic_displacement, plastic) < 1e-6,
        "plastic {} vs {plastic}",
        bond.plastic_displacement
    );
    // The particles feel the capped force.
    assert!(relative_error(w.particles.force[index(&w, 1)].z, bond.normal_force) < 1e-9);
    drive(&mut w, [pull[1], pull[0]], [Vec3::ZERO; 2]);
    let back = steps_until_normal_force_crosses_zero(&mut w, 2000);
    assert!(
        (back as f64 - 500.0).abs() <= 1.0,
        "zero force after {back} steps back, expected 500"
    );
    let set = stretch - 2.0 * u * DT * back as f64;
    eprintln!(
        "yield: flowing force / σ_y A − 1 = {:.1e}; plastic {:.4e} m (expected {plastic:.4e}); set {set:.4e} m after {back} steps back",
        -bond.normal_force / (yield_stress * area) - 1.0,
        bond.plastic_displacement
    );
    assert!(relative_error(set, plastic) < 0.01, "set {set}");
    // Beyond the set, compression is elastic and uncapped.
    run(&mut w, 2000);
    let bond = w.bonds.bond(0);
    assert!(bond.is_intact());
    assert!(bond.normal_force / area > 3.0 * yield_stress);
    assert!(relative_error(bond.plastic_displacement, plastic) < 1e-6);
}

#[test]
fn yielding_bond_tears_once_its_plastic_displacement_passes_the_limit() {
    // With a plastic limit of 5e-6 m the bond of the test above tears 250 steps into its flow
    // (at 1.5e-5 m of stretch, step 750), far below its strength.
    let params = stiff_params(2e5, f64::INFINITY).with_yield(1e5, f64::INFINITY, Some(5e-6));
    let mut w = beam(params);
    let u = 1e-3;
    let stress = load_until_break(
        &mut w,
        [Vec3::new(0.0, 0.0, -u), Vec3::new(0.0, 0.0, u)],
        5000,
    );
    let breakage = w.bonds.bond(0).broken.expect("the bond tore");
    assert_eq!(breakage.mode, BreakMode::Tension);
    assert!(
        (breakage.step as f64 - 750.0).abs() <= 1.0,
        "tore at step {}",
        breakage.step
    );
    assert!(
        relative_error(stress, 1e5) < 1e-9,
        "stress before tearing {stress}"
    );
    // Torn: it exerts nothing.
    run(&mut w, 1);
    assert_eq!(w.particles.force[index(&w, 1)], Vec3::ZERO);
    // The default limit is the bond radius (1 mm here).
    assert_eq!(
        stiff_params(2e5, 2e5)
            .with_yield(1e5, 1e5, None)
            .resolve(RADIUS, RADIUS)
            .plastic_limit,
        0.001
    );
}

#[test]
fn yielding_bond_flows_in_shear_and_in_bending_at_its_yields() {
    // Shear: sheared at 2e-8 m a step, the shear force levels off at τ_y A.
    let params = stiff_params(f64::INFINITY, 1.5e5).with_yield(f64::INFINITY, 5e4, Some(1.0));
    let mut w = beam(params);
    drive(
        &mut w,
        [Vec3::ZERO, Vec3::new(2e-3, 0.0, 0.0)],
        [Vec3::ZERO; 2],
    );
    run(&mut w, 3000);
    let bond = w.bonds.bond(0);
    let area = bond.properties.area();
    assert!(bond.is_intact());
    let err = relative_error(bond.shear_stress(), 5e4);
    assert!(err < 1e-9, "shear stress {} Pa", bond.shear_stress());
    assert!(bond.plastic_displacement > 0.0);
    // Bending under compression: pressed to 2e4 Pa and then bent, the rim's stress levels
    // off at σ_y with the compression kept (only the bending is scaled back).
    let params =
        stiff_params(f64::INFINITY, f64::INFINITY).with_yield(5e4, f64::INFINITY, Some(1.0));
    let mut w = beam(params);
    let k = w.bonds.bond(0).properties.normal_stiffness * area;
    let squeeze = 2e4 * area / k;
    let v = 1e-3;
    drive(
        &mut w,
        [Vec3::new(0.0, 0.0, v), Vec3::new(0.0, 0.0, -v)],
        [Vec3::ZERO; 2],
    );
    run(&mut w, (squeeze / (2.0 * v * DT)).round() as usize);
    let pressed = w.bonds.bond(0).normal_force;
    assert!(
        relative_error(pressed / area, 2e4) < 1e-6,
        "{}",
        pressed / area
    );
    drive(
        &mut w,
        [Vec3::ZERO; 2],
        [Vec3::new(-0.05, 0.0, 0.0), Vec3::new(0.05, 0.0, 0.0)],
    );
    // S_n R_B θ reaches σ_y + 2e4 Pa at θ = 7e-3 rad (7000 steps).
    run(&mut w, 10_000);
    let bond = w.bonds.bond(0);
    assert!(bond.is_intact());
    assert!(
        relative_error(bond.tensile_stress(), 5e4) < 1e-9,
        "{}",
        bond.tensile_stress()
    );
    assert!(relative_error(bond.normal_force, pressed) < 1e-9);
    assert!(bond.plastic_displacement > 0.0);
}

#[test]
fn bond_yields_must_be_positive() {
    for (tensile, shear, limit, field) in [
        (-1.0, 1.0, None, "tensile_yield"),
        (1.0, 0.0, None, "shear_yield"),
        (1.0, 1.0, Some(0.0), "plastic_limit"),
    ] {
        let err = BondParams::new(1.0, 1.0, 1.0, 1.0, 1.0)
            .with_yield(tensile, shear, limit)
            .validate()
            .expect_err("invalid yield");
        assert!(err.contains(field), "{err}");
    }
}

/// A cubic lattice of `side`³ spheres 8 µm apart, bonded with `params`, `height` above a
/// floor, falling at `speed` with small random velocities on top.
fn bonded_cube(
    side: usize,
    params: BondParams,
    friction: f64,
    height: f64,
    speed: f64,
    reorder_every: u32,
) -> World {
    let t = table(&format!("restitution = 0.5\nstatic_friction = {friction}"));
    let density = t.material(0).density;
    let mut p = Particles::new();
    let mut rng = SplitMix64::new(11);
    for k in 0..side * side * side {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        // Not touching: spheres exactly in contact would switch their contacts on and off
        // with rounding.
        let c = Vec3::new(x as f64, y as f64, z as f64) * (2.0 * RADIUS + 8e-6)
            + Vec3::new(0.0, 0.0, RADIUS + height);
        let id = p.push(c, RADIUS, 0, density);
        p.velocity[id as usize] = Vec3::new(
            rng.range(-0.05, 0.05),
            rng.range(-0.05, 0.05),
            rng.range(-0.05, 0.05) - speed,
        );
    }
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], 5e-6, Vec3::new(0.0, 0.0, -9.81));
    w.config.reorder_every = reorder_every;
    let formed = w.form_bonds(|_, _| Some(params), 1.01);
    assert_eq!(
        formed,
        3 * side * side * (side - 1),
        "one bond per lattice edge"
    );
    w
}

/// What a cube run ends with.
struct CubeEnd {
    /// Positions by stable id, bit for bit.
    positions: Vec<[u64; 3]>,
    /// Bond normal forces in the order of their particles' ids, bit for bit.
    bond_forces: Vec<u64>,
    broken: usize,
    list_builds: u64,
    /// True when the particles are no longer in creation order.
    reordered: bool,
}

/// The settings of one cube run.
struct CubeRun {
    threads: usize,
    /// Force a list rebuild before every step.
    disturb: bool,
    reorder_every: u32,
    friction: f64,
    strength: f64,
}

fn cube_run(run: CubeRun, steps: usize) -> CubeEnd {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(run.threads)
        .build()
        .unwrap();
    pool.install(|| {
        let params = BondParams::new(1e9, 7e8, run.strength, run.strength, 0.001);
        let mut w = bonded_cube(10, params, run.friction, 0.0005, 1.5, run.reorder_every);
        for _ in 0..steps {
            if run.disturb {
                w.neighbours.invalidate();
            }
            w.step().unwrap();
        }
        let p = &w.particles;
        let mut by_id = vec![[0u64; 3]; p.len()];
        for k in 0..p.len() {
            let x = p.position[k];
            by_id[p.id[k] as usize] = [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()];
        }
        // By the bonds' particle ids: reordering the particles reorders the bonds too.
        let mut bonds = w.bonds.bonds();
        bonds.sort_by_key(|b| b.ids);
        let forces = bonds.iter().map(|b| b.normal_force.to_bits()).collect();
        CubeEnd {
            positions: by_id,
            bond_forces: forces,
            broken: w.bonds.broken_count(),
            list_builds: w.neighbours.builds,
            reordered: p.id.windows(2).any(|ids| ids[0] > ids[1]),
        }
    })
}

#[test]
fn bonded_cube_is_bitwise_identical_on_1_and_2_threads_and_survives_reordering() {
    let steps = 1500;
    // Friction, impact and breakage: every sum in a fixed order, whatever the thread count.
    let breaking = |threads| CubeRun {
        threads,
        disturb: false,
        reorder_every: 1,
        friction: 0.5,
        strength: 2e4,
    };
    let one = cube_run(breaking(1), steps);
    let two = cube_run(breaking(2), steps);
    eprintln!("cube: {} bonds broke on impact", one.broken);
    assert!(
        one.broken > 0 && one.broken < one.bond_forces.len(),
        "some bonds break: {}",
        one.broken
    );
    assert!(one.reordered, "particles were reordered");
    assert!(
        one.positions == two.positions,
        "positions differ between 1 and 2 threads"
    );
    assert!(
        one.bond_forces == two.bond_forces,
        "bond forces differ between 1 and 2 threads"
    );
    assert_eq!(one.broken, two.broken);
    // Rebuilds and reordering every step change only the order of additions. Stick–slip and
    // breakage would amplify those rounding differences, so this part is frictionless and
    // unbreakable (still with the impact).
    let smooth = |disturb| CubeRun {
        threads: 2,
        disturb,
        reorder_every: if disturb { 1 } else { 0 },
        friction: 0.0,
        strength: f64::INFINITY,
    };
    let quiet = cube_run(smooth(false), steps);
    let shaken = cube_run(smooth(true), steps);
    let f = |b: u64| f64::from_bits(b);
    assert!(shaken.reordered && !quiet.reordered);
    assert!(
        shaken.list_builds > steps as u64 && quiet.list_builds < 100,
        "list builds {} vs {}",
        shaken.list_builds,
        quiet.list_builds
    );
    let worst_position = quiet
        .positions
        .iter()
        .zip(&shaken.positions)
        .flat_map(|(a, b)| (0..3).map(move |c| (f(a[c]) - f(b[c])).abs()))
        .fold(0.0, f64::max);
    let largest_force = quiet
        .bond_forces
        .iter()
        .map(|&b| f(b).abs())
        .fold(0.0, f64::max);
    let worst_force = quiet
        .bond_forces
        .iter()
        .zip(&shaken.bond_forces)
        .map(|(&a, &b)| (f(a) - f(b)).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "cube: reordering changes positions by {worst_position:.1e} m, bond forces by {:.1e} of the largest",
        worst_force / largest_force
    );
    assert_eq!(shaken.broken, 0);
    assert!(
        worst_position < 1e-12,
        "positions differ by {worst_position}"
    );
    assert!(
        worst_force < 1e-9 * largest_force,
        "bond forces differ by {worst_force}"
    );
}

#[test]
fn unbreakable_cluster_dropped_on_a_floor_stays_whole() {
    let params = BondParams::new(1e9, 7e8, f64::INFINITY, f64::INFINITY, 0.001);
    let mut w = bonded_cube(5, params, 0.5, 0.02, 0.0, 20);
    let mass: f64 = w.particles.mass.iter().sum();
    let mut peak_floor: f64 = 0.0;
    for _ in 0..20_000 {
        w.step().unwrap();
        peak_floor = peak_floor.max(-w.walls[0].force.z);
    }
    let weight = mass * 9.81;
    assert!(
        peak_floor > 5.0 * weight,
        "the cluster hit the floor ({peak_floor} N)"
    );
    assert_eq!(w.bonds.broken_count(), 0);
    assert_eq!(w.bonds.intact_count(), 300);
    let held = w.bonded_components(&[0]);
    assert_eq!(
        held,
        (0..125).collect::<Vec<u32>>(),
        "every particle is held"
    );
    let held_mass: f64 = held.iter().map(|&id| w.particles.mass[index(&w, id)]).sum();
    assert_eq!(w.particles.len(), 125);
    assert!(
        (held_mass / mass - 1.0).abs() < 1e-12,
        "mass {held_mass} of {mass}"
    );
    let lowest = w
        .particles
        .position
        .iter()
        .map(|x| x.z)
        .fold(f64::INFINITY, f64::min);
    assert!(
        lowest > 0.9 * RADIUS && lowest < 1.5 * RADIUS,
        "lowest centre at {lowest}"
    );
}

#[test]
fn formation_bonds_pairs_within_the_radius_once() {
    let t = table("restitution = 0.5\nstatic_friction = 0.0");
    let density = t.material(0).density;
    let mut p = Particles::new();
    let touch = 2.0 * RADIUS;
    // 0–1 just inside 1.05 × (R + R), 1–2 just outside, 3 smaller and close to 2.
    p.push(Vec3::ZERO, RADIUS, 0, density);
    p.push(Vec3::new(0.99 * 1.05 * touch, 0.0, 0.0), RADIUS, 0, density);
    let x2 = 0.99 * 1.05 * touch + 1.01 * 1.05 * touch;
    p.push(Vec3::new(x2, 0.0, 0.0), RADIUS, 0, density);
    p.push(Vec3::new(x2, 0.0, 1.5 * RADIUS), 0.5 * RADIUS, 0, density);
    let mut w = world(t, p, vec![], DT, Vec3::ZERO);
    let params = BondParams::with_radius_ratio(1e9, 7e8, 1e6, 1e6, 0.5);
    assert!(params.validate().is_ok());
    assert!(BondParams::new(-1.0, 1.0, 1.0, 1.0, 1.0)
        .validate()
        .is_err());
    assert!(BondParams::new(1.0, 1.0, 0.0, 1.0, 1.0).validate().is_err());
    assert_eq!(
        w.form_bonds(|_, _| None, 1.05),
        0,
        "no parameters, no bonds"
    );
    // Only the pairs that pass the filter: 2–3, not 0–1.
    assert_eq!(
        w.form_bonds_where(|_, _| Some(params), 1.05, |a, _| a >= 2),
        1
    );
    assert!(w.bonds.between(3, 2).is_some());
    assert_eq!(w.form_bonds(|_, _| Some(params), 1.05), 1);
    assert_eq!(w.form_bonds(|_, _| Some(params), 1.05), 0, "no duplicates");
    assert!(w.bonds.between(1, 0).is_some() && w.bonds.between(1, 2).is_none());
    assert_eq!(w.bonds.bond(0).properties.radius, 0.25 * RADIUS);
    assert_eq!(w.bonds.bond(1).properties.radius, 0.5 * RADIUS);
    // A wider radius than the pair list reaches: 1–2 now, still nothing twice.
    assert_eq!(w.form_bonds(|_, _| Some(params), 1.3), 1);
    assert!(w.bonds.between(1, 2).is_some() && w.bonds.between(0, 2).is_none());
    assert!(w.bonds.between(1, 3).is_none());
    assert_eq!(w.bonds.len(), 3);
    assert_eq!(w.bonded_components(&[0]), vec![0, 1, 2, 3]);
    assert_eq!(w.bonds.intact_count(), 3);
}

#[test]
fn loads_turn_with_a_pair_rotating_as_a_rigid_body() {
    // Load the bond in tension, shear and bending, then turn the pair rigidly by 45° about y
    // (tilting the normal from z towards x), then spin it half a turn about its axis.
    let params = stiff_params(f64::INFINITY, f64::INFINITY);
    let mut w = beam(params);
    let (u, spin) = (1e-2, 0.05);
    drive(
        &mut w,
        [Vec3::new(-u, 0.0, -u), Vec3::new(u, 0.0, u)],
        [Vec3::new(-spin, 0.0, 0.0), Vec3::new(spin, 0.0, 0.0)],
    );
    run(&mut w, 100);
    let loaded = w.bonds.bond(0);
    assert!(loaded.normal_force < 0.0 && loaded.shear_force.x < 0.0);
    assert!(loaded.bending_moment.x < 0.0);
    // Rigid motion: v = Ω × (x − centre), ω = Ω for both; the velocities follow the turn.
    // Straight drift steps off the circle stretch the pair by about d Ω Δt θ / 2 (0.2 % of the
    // initial stretch here): that is the time integration, not the bond.
    let turn = |w: &mut World, rate: Vec3, steps: usize| {
        for _ in 0..steps {
            let (a, b) = (index(w, 0), index(w, 1));
            let centre = 0.5 * (w.particles.position[a] + w.particles.position[b]);
            for k in [a, b] {
                w.particles.velocity[k] = rate.cross(w.particles.position[k] - centre);
                w.particles.omega[k] = rate;
            }
            w.step().unwrap();
        }
    };
    let rate = 2.0;
    let eighth = (std::f64::consts::FRAC_PI_4 / (rate * DT)).round() as usize;
    turn(&mut w, Vec3::new(0.0, rate, 0.0), eighth);
    let turned = w.bonds.bond(0);
    let tilt = turned.normal.x.atan2(turned.normal.z) - loaded.normal.x.atan2(loaded.normal.z);
    assert!(
        (tilt.to_degrees() - 45.0).abs() < 0.1,
        "normal now {:?}",
        turned.normal
    );
    let normal_change = turned.normal_force / loaded.normal_force - 1.0;
    eprintln!("rigid turn: normal force changed by {normal_change:.1e}");
    assert!(normal_change.abs() < 0.01);
    let same = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-6;
    assert!(same(
        turned.shear_force.length(),
        loaded.shear_force.length()
    ));
    assert!(same(
        turned.bending_moment.length(),
        loaded.bending_moment.length()
    ));
    // Both started along −x = −y × n and must stay so.
    let expected = -Vec3::Y.cross(turned.normal);
    let shear_dir = turned.shear_force.normalize();
    let bending_dir = turned.bending_moment.normalize();
    assert!(
        (shear_dir - expected).length() < 1e-9,
        "shear along {shear_dir:?}"
    );
    assert!(
        (bending_dir - expected).length() < 1e-9,
        "bending along {bending_dir:?}"
    );
    // Half a turn about the bond axis reverses the tangential loads (rounded to whole steps).
    let axis = turned.normal;
    let spin_rate = 20.0;
    let half = (std::f64::consts::PI / (spin_rate * DT)).round() as usize;
    turn(&mut w, axis * spin_rate, half);
    let spun = w.bonds.bond(0);
    let angle = half as f64 * spin_rate * DT;
    let expected = shear_dir * angle.cos() + axis.cross(shear_dir) * angle.sin();
    let flipped = spun.shear_force.normalize();
    assert!(
        (flipped - expected).length() < 1e-9,
        "shear along {flipped:?}"
    );
    assert!((flipped + shear_dir).length() < 1e-4);
    assert!(same(spun.shear_force.length(), loaded.shear_force.length()));
    assert!(same(spun.normal_force, turned.normal_force));
    // Spinning together twists nothing.
    assert!(
        (spun.twist_moment - turned.twist_moment).length() <= 1e-9 * turned.twist_moment.length()
    );
}

/// Successive maxima of a sampled signal.
fn maxima(signal: &[f64]) -> Vec<f64> {
    signal
        .windows(3)
        .filter(|w| w[1] > w[0] && w[1] >= w[2])
        .map(|w| w[1])
        .collect()
}

#[test]
fn bond_damping_decays_a_free_axial_oscillation_at_the_set_ratio() {
    // Two free spheres joined by a soft, damped bond and pulled apart: a damped oscillator of
    // stiffness S_n A and reduced mass m/2. Successive stretch maxima must fall by
    // exp(−2πζ/√(1−ζ²)), and the undamped bond must not decay at all.
    for zeta in [0.0, 0.05, 0.2] {
        let params =
            BondParams::new(1e8, 7e7, f64::INFINITY, f64::INFINITY, 0.001).with_damping(zeta);
        let mut w = bonded_pair(params, DT, false);
        drive(
            &mut w,
            [Vec3::new(0.0, 0.0, -1e-3), Vec3::new(0.0, 0.0, 1e-3)],
            [Vec3::ZERO; 2],
        );
        let mut stretch = Vec::new();
        for _ in 0..2000 {
            w.step().unwrap();
            let (a, b) = (index(&w, 0), index(&w, 1));
            let d = (w.particles.position[b] - w.particles.position[a]).length();
            stretch.push(d - (2.0 * RADIUS + GAP));
        }
        let peaks = maxima(&stretch);
        assert!(peaks.len() >= 3, "ζ {zeta}: {} maxima", peaks.len());
        let measured = peaks[2] / peaks[1];
        let expected = (-2.0 * std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        eprintln!("bond damping ζ {zeta}: peak ratio {measured:.5} vs {expected:.5}");
        assert!(
            (measured - expected).abs() < 0.01 * expected,
            "ζ {zeta}: peak ratio {measured} vs {expected}"
        );
    }
    assert!(BondParams::new(1.0, 1.0, 1.0, 1.0, 1.0)
        .with_damping(-0.1)
        .validate()
        .is_err());
}

#[test]
fn hysteretic_bond_rebounds_with_its_compression_restitution_then_stays_elastic() {
    // Two free spheres joined across a gap by a bond whose normal spring is hysteretic in
    // compression, thrown together at 2 cm/s (the compression, 5 µm at most, never closes the
    // 10 µm gap, so no contact force mixes in). When the bond first returns to zero force the
    // pair separates at e_b times the approach speed; the next compressions retrace the stiff
    // branch up to the same largest force and lose nothing more. Tolerance 0.5 %: the step
    // (1 µs) resolves the stiff branch with about 400 steps.
    for e_b in [1.0, 0.7, 0.4] {
        let params = BondParams::new(1e8, 7e7, f64::INFINITY, f64::INFINITY, 0.001)
            .with_compression_restitution(e_b);
        let mut w = bonded_pair(params, 1e-6, false);
        let approach = 0.02;
        drive(
            &mut w,
            [
                Vec3::new(0.0, 0.0, 0.5 * approach),
                Vec3::new(0.0, 0.0, -0.5 * approach),
            ],
            [Vec3::ZERO; 2],
        );
        let relative = |w: &World| {
            let (a, b) = (index(w, 0), index(w, 1));
            w.particles.velocity[b].z - w.particles.velocity[a].z
        };
        let mut separation = None;
        let mut compressions = vec![0.0f64];
        let mut last = 0.0;
        for _ in 0..20_000 {
            w.step().unwrap();
            let f = w.bonds.bond(0).normal_force;
            if f > 0.0 {
                *compressions.last_mut().unwrap() = compressions.last().unwrap().max(f);
            }
            if last > 0.0 && f <= 0.0 {
                separation.get_or_insert(relative(&w));
                compressions.push(0.0);
            }
            last = f;
        }
        let e = separation.expect("the bond unloads") / approach;
        eprintln!("bond e_b {e_b}: rebound {e:.5}, compressions {compressions:.5?}");
        assert!((e / e_b - 1.0).abs() < 0.005, "e_b {e_b}: rebound {e}");
        let first = compressions[0];
        assert!(compressions.len() >= 4);
        for later in &compressions[1..compressions.len() - 1] {
            assert!(
                (later / first - 1.0).abs() < 0.01,
                "e_b {e_b}: later compression {later} vs {first}"
            );
        }
        assert_eq!(w.bonds.bond(0).max_compression > 0.0, e_b < 1.0);
    }
    for bad in [0.0, -0.5, 1.2, f64::NAN] {
        let params = BondParams::new(1.0, 1.0, 1.0, 1.0, 1.0).with_compression_restitution(bad);
        let err = params.validate().expect_err("invalid restitution");
        assert!(err.contains("compression_restitution"), "{err}");
    }
}

#[test]
fn hysteretic_bond_keeps_a_permanent_set_of_one_minus_e_b_squared() {
    // Quasi-statically (both ends driven): compress by 5 µm, then pull back. The force falls
    // 1/e_b² times faster than it rose and reaches zero after e_b² of the compression, leaving
    // the set (1 − e_b²) × 5 µm; beyond it the bond is in elastic tension. Pushing in again
    // retraces the stiff branch to the largest force, then loads at the bond stiffness.
    let e_b: f64 = 0.5;
    let mut w = beam(stiff_params(f64::INFINITY, f64::INFINITY).with_compression_restitution(e_b));
    let k = {
        let props = w.bonds.bond(0).properties;
        props.normal_stiffness * props.area()
    };
    let v = 5e-4;
    drive(
        &mut w,
        [Vec3::new(0.0, 0.0, v), Vec3::new(0.0, 0.0, -v)],
        [Vec3::ZERO; 2],
    );
    run(&mut w, 500);
    let f_max = w.bonds.bond(0).normal_force;
    assert!(
        relative_error(f_max, k * 5e-6) < 1e-9,
        "{f_max} vs {}",
        k * 5e-6
    );
    drive(
        &mut w,
        [Vec3::new(0.0, 0.0, -v), Vec3::new(0.0, 0.0, v)],
        [Vec3::ZERO; 2],
    );
    let zero_at = e_b * e_b * 500.0;
    let mut steps = 0;
    while w.bonds.bond(0).normal_force > 0.0 {
        run(&mut w, 1);
        steps += 1;
    }
    assert!(
        (steps as f64 - zero_at).abs() <= 1.0,
        "zero after {steps} steps, expected {zero_at}"
    );
    let set = 5e-6 - 2.0 * v * DT * steps as f64;
    assert!(
        relative_error(set, (1.0 - e_b * e_b) * 5e-6) < 0.01,
        "set {set}"
    );
    // 100 steps more: elastic tension, at the bond stiffness.
    let before = w.bonds.bond(0).normal_force;
    run(&mut w, 100);
    let tension = w.bonds.bond(0).normal_force - before;
    assert!(
        relative_error(tension, -k * 2.0 * v * DT * 100.0) < 1e-6,
        "{tension}"
    );
    // Back in: through zero elastically, then stiff up to f_max, then soft.
    drive(
        &mut w,
        [Vec3::new(0.0, 0.0, v), Vec3::new(0.0, 0.0, -v)],
        [Vec3::ZERO; 2],
    );
    run(&mut w, 100 + steps + 200);
    let beyond = w.bonds.bond(0).normal_force;
    assert!(
        relative_error(beyond, f_max + k * 2.0 * v * DT * 200.0) < 0.01,
        "{beyond}"
    );
    assert!(relative_error(w.bonds.bond(0).max_compression, beyond) < 1e-12);
}

/// A soft bonded cube dropped 20 mm onto a floor: the rise of its centre after the bounce
/// over its fall before it (both from the centre at rest height, RADIUS + the cube's half
/// height above the floor, approximately). Its bonds store part of the impact and give it
/// back.
fn cube_rebound_ratio(params: BondParams, spin: f64) -> f64 {
    let mut w = bonded_cube(4, params, 0.5, 0.02, 0.0, 20);
    let mass: f64 = w.particles.mass.iter().sum();
    let middle = (0..w.particles.len())
        .map(|k| w.particles.position[k] * w.particles.mass[k])
        .fold(Vec3::ZERO, |a, b| a + b)
        * (1.0 / mass);
    // Turning about x as a rigid body, the cube lands on an edge, which bends and shears its
    // bonds as well as compressing them.
    let omega = Vec3::new(spin, 0.0, 0.0);
    for k in 0..w.particles.len() {
        let arm = w.particles.position[k] - middle;
        w.particles.velocity[k] += omega.cross(arm);
        w.particles.omega[k] = omega;
    }
    let centre = |w: &World| {
        (0..w.particles.len())
            .map(|k| w.particles.mass[k] * w.particles.position[k].z)
            .sum::<f64>()
            / mass
    };
    let start = centre(&w);
    let (mut touched, mut left, mut apex) = (false, false, f64::NEG_INFINITY);
    for _ in 0..60_000 {
        w.step().unwrap();
        let on_floor = w.walls[0].force.z != 0.0;
        touched |= on_floor;
        left |= touched && !on_floor;
        if left {
            apex = apex.max(centre(&w));
        }
        if left && on_floor {
            break;
        }
    }
    assert!(left, "{params:?}: the cube never left the floor");
    assert_eq!(w.bonds.broken_count(), 0, "{params:?}");
    let rest = start - 0.02;
    (apex - rest) / (start - rest)
}

fn soft_cube_bonds() -> BondParams {
    BondParams::new(1e8, 7e7, f64::INFINITY, f64::INFINITY, 0.001)
}

#[test]
fn hysteretic_bonds_lower_the_rebound_of_a_dropped_cluster() {
    // Hysteretic bonds keep part of what the impact stores, so the cube rises less.
    let elastic = cube_rebound_ratio(soft_cube_bonds(), 0.0);
    let hysteretic = cube_rebound_ratio(soft_cube_bonds().with_compression_restitution(0.3), 0.0);
    eprintln!("cube rebound height ratio: elastic bonds {elastic:.4}, e_b 0.3 {hysteretic:.4}");
    assert!(elastic > 0.0 && hysteretic > 0.0);
    assert!(
        hysteretic < 0.8 * elastic,
        "hysteretic bonds {hysteretic} vs elastic {elastic}"
    );
}

#[test]
fn yielding_bonds_lower_the_rebound_of_a_dropped_cluster_the_more_the_lower_the_yield() {
    // Bonds that flow past a yield stress do not store what they flow by: the lower the
    // yield, the less the cube gives back (the pot's substrate, `yielding_pot`). A yield
    // above every stress the impact makes changes nothing.
    let ratio = |y: f64| cube_rebound_ratio(soft_cube_bonds().with_yield(y, y, None), 12.0);
    let elastic = cube_rebound_ratio(soft_cube_bonds(), 12.0);
    let ratios: Vec<f64> = [1e9, 2e4, 1.5e4, 1e4].map(ratio).to_vec();
    eprintln!("cube rebound height ratio: elastic {elastic:.4}, yielding at 1e9 / 2e4 / 1.5e4 / 1e4 Pa {ratios:.4?}");
    assert_eq!(ratios[0], elastic, "a yield never reached changes nothing");
    assert!(ratios[1..].windows(2).all(|w| w[1] < w[0]), "{ratios:?}");
    assert!(ratios[1] <= elastic, "{ratios:?}");
    assert!(ratios[3] < 0.6 * elastic, "{ratios:?} vs elastic {elastic}");
}
