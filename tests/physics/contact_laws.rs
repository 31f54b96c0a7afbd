//! Analytic checks of the contact laws: head-on Hertz
//! collisions, restitution, rolling friction and sliding onset on an incline.

use crate::common;

use common::{index, table, world};
use dibble::dem::contact::restitution::{beta_for, commercial_beta, restitution_of};
use dibble::dem::material::PairElastic;
use dibble::dem::particles::Particles;
use dibble::dem::timestep::{hertz_contact_time, hertz_peak_force};
use dibble::dem::walls::Wall;
use dibble::dem::Vec3;

const R: f64 = 0.002;

/// Head-on impact of two equal spheres (or a sphere on a wall) at closing speed `v`:
/// returns (contact time, peak normal force, rebound/approach speed ratio).
fn head_on(
    interaction: &str,
    v: f64,
    against_wall: bool,
    steps_per_contact: f64,
) -> (f64, f64, f64) {
    let t = table(interaction);
    let m = t.material(0).clone();
    let pe = PairElastic::of(&m, &m);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let (m_eff, r_eff) = if against_wall {
        (mass, R)
    } else {
        (0.5 * mass, 0.5 * R)
    };
    let tc = hertz_contact_time(m_eff, r_eff, pe.effective_youngs, v);
    let dt = tc / steps_per_contact;
    let mut p = Particles::new();
    let mut walls = Vec::new();
    if against_wall {
        p.push(Vec3::new(0.0, 0.0, R + 0.5 * v * dt), R, 0, m.density);
        p.velocity[0] = Vec3::new(0.0, 0.0, -v);
        walls.push(Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z));
    } else {
        let gap = 0.5 * v * dt;
        p.push(Vec3::new(-R - gap, 0.0, 0.0), R, 0, m.density);
        p.push(Vec3::new(R + gap, 0.0, 0.0), R, 0, m.density);
        p.velocity[0] = Vec3::new(0.5 * v, 0.0, 0.0);
        p.velocity[1] = Vec3::new(-0.5 * v, 0.0, 0.0);
    }
    let mut w = world(t, p, walls, dt, Vec3::ZERO);
    let mut in_contact = 0u64;
    let mut peak: f64 = 0.0;
    for _ in 0..(10.0 * steps_per_contact) as u64 {
        w.step().unwrap();
        let f = if against_wall {
            w.walls[0].force.length()
        } else {
            let a = index(&w, 0);
            w.particles.force[a].length()
        };
        let overlap = if against_wall {
            R - w.particles.position[0].z
        } else {
            let (a, b) = (index(&w, 0), index(&w, 1));
            2.0 * R - (w.particles.position[b] - w.particles.position[a]).length()
        };
        if overlap > 0.0 {
            in_contact += 1;
        }
        peak = peak.max(f);
    }
    let ratio = if against_wall {
        w.particles.velocity[0].z / v
    } else {
        let (a, b) = (index(&w, 0), index(&w, 1));
        (w.particles.velocity[b].x - w.particles.velocity[a].x) / v
    };
    (in_contact as f64 * dt, peak, ratio)
}

#[test]
fn head_on_sphere_sphere_matches_hertz_within_1_percent() {
    let t = table("restitution = 1.0\nstatic_friction = 0.0");
    let m = t.material(0).clone();
    let pe = PairElastic::of(&m, &m);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    for v in [0.1, 1.0, 3.0] {
        let (tc, peak, e) = head_on("restitution = 1.0\nstatic_friction = 0.0", v, false, 2000.0);
        let tc_a = hertz_contact_time(0.5 * mass, 0.5 * R, pe.effective_youngs, v);
        let f_a = hertz_peak_force(0.5 * mass, 0.5 * R, pe.effective_youngs, v);
        assert!(
            (tc / tc_a - 1.0).abs() < 0.01,
            "v {v}: contact time {tc} vs {tc_a}"
        );
        assert!(
            (peak / f_a - 1.0).abs() < 0.01,
            "v {v}: peak force {peak} vs {f_a}"
        );
        assert!((e - 1.0).abs() < 1e-3, "elastic impact restitutes {e}");
    }
}

#[test]
fn head_on_sphere_wall_matches_hertz_within_1_percent() {
    let t = table("restitution = 1.0\nstatic_friction = 0.0");
    let m = t.material(0).clone();
    let pe = PairElastic::of(&m, &m);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    for v in [0.2, 2.0] {
        let (tc, peak, _) = head_on("restitution = 1.0\nstatic_friction = 0.0", v, true, 2000.0);
        let tc_a = hertz_contact_time(mass, R, pe.effective_youngs, v);
        let f_a = hertz_peak_force(mass, R, pe.effective_youngs, v);
        assert!(
            (tc / tc_a - 1.0).abs() < 0.01,
            "v {v}: contact time {tc} vs {tc_a}"
        );
        assert!(
            (peak / f_a - 1.0).abs() < 0.01,
            "v {v}: peak force {peak} vs {f_a}"
        );
    }
}

#[test]
fn restitution_is_honoured_within_2_percent() {
    for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
        for (label, keys) in [
            (
                "free normal force",
                format!("restitution = {e}\nstatic_friction = 0.0"),
            ),
            (
                "clamped normal force, re-solved beta",
                format!("restitution = {e}\nstatic_friction = 0.0\nnormal_force = \"clamped\""),
            ),
        ] {
            for wall in [false, true] {
                let (_, _, measured) = head_on(&keys, 1.0, wall, 200.0);
                assert!(
                    (measured / e - 1.0).abs() < 0.02,
                    "{label}, wall {wall}: asked {e}, measured {measured}"
                );
            }
        }
    }
}

#[test]
fn commercial_beta_with_clamped_force_restitutes_more() {
    // The known pitfall of the commercial mapping: with the force clamped at zero the commercial mapping
    // gives 0.31 → ≈ 0.40 and 0.45 → ≈ 0.51.
    for (asked, expected) in [(0.31, 0.40), (0.45, 0.51)] {
        let keys = format!(
            "restitution = {asked}\nstatic_friction = 0.0\nnormal_force = \"clamped\"\nrestitution_mapping = \"commercial\""
        );
        let (_, _, measured) = head_on(&keys, 1.0, true, 200.0);
        assert!(
            (measured - expected).abs() < 0.01,
            "asked {asked}: measured {measured}"
        );
        // The dimensionless model agrees with the simulation.
        let model = restitution_of(commercial_beta(asked), true);
        assert!(
            (model - measured).abs() < 0.01,
            "model {model} vs run {measured}"
        );
    }
    // And the free force honours e with the commercial beta unchanged.
    for e in [0.05, 0.31, 0.95] {
        assert!((restitution_of(commercial_beta(e), false) - e).abs() < 1e-3);
        assert_eq!(beta_for(e, false, true), commercial_beta(e));
    }
}

/// A sphere rolling on a plane; returns the centre speed over time.
fn rolling_run(rolling: &str, mu_r: f64, v0: f64, dt: f64, steps: usize) -> Vec<(f64, f64, f64)> {
    let keys = format!("restitution = 0.5\nstatic_friction = 0.8\nrolling = \"{rolling}\"\nrolling_friction = {mu_r}");
    let t = table(&keys);
    let density = t.material(0).density;
    let mut p = Particles::new();
    // Start at the static overlap so that the sphere does not bounce.
    let mass = density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let pe = PairElastic::of(t.material(0), t.material(0));
    let delta = (mass * 9.81 / (4.0 / 3.0 * pe.effective_youngs * R.sqrt())).powf(2.0 / 3.0);
    p.push(Vec3::new(0.0, 0.0, R - delta), R, 0, density);
    p.velocity[0] = Vec3::new(v0, 0.0, 0.0);
    p.omega[0] = Vec3::new(0.0, v0 / (R - delta), 0.0);
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], dt, Vec3::new(0.0, 0.0, -9.81));
    let mut out = Vec::new();
    for _ in 0..steps {
        w.step().unwrap();
        out.push((w.time, w.particles.velocity[0].x, w.particles.omega[0].y));
    }
    out
}

#[test]
fn constant_torque_rolling_decelerates_at_five_sevenths_mu_r_g() {
    let mu_r = 0.1;
    let dt = 2e-6;
    let run = rolling_run("constant_torque", mu_r, 0.5, dt, 100_000);
    // Fit the speed between 0.02 s and 0.15 s (well inside the roll, after the contact settled).
    let pts: Vec<_> = run
        .iter()
        .filter(|(t, v, _)| *t > 0.02 && *t < 0.15 && *v > 0.05)
        .collect();
    let n = pts.len() as f64;
    let (st, sv) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, mv) = (st / n, sv / n);
    let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - mv)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    let expected = 5.0 / 7.0 * mu_r * 9.81;
    assert!(
        (-slope / expected - 1.0).abs() < 0.03,
        "deceleration {} vs {expected}",
        -slope
    );
}

#[test]
fn epsd2_rolling_comes_to_rest_without_chattering() {
    // From 0.1 m/s the sphere stops after ≈ 0.15 s; the last 0.1 s must be at rest.
    let run = rolling_run("epsd2", 0.1, 0.1, 2e-6, 150_000);
    let last = run.last().unwrap();
    assert!(last.1.abs() < 1e-4, "still rolling at {} m/s", last.1);
    // Once stopped, the spin must not keep flipping sign: count sign changes in the last third.
    let tail = &run[run.len() * 2 / 3..];
    let flips = tail
        .windows(2)
        .filter(|w| w[0].2 * w[1].2 < 0.0 && w[0].2.abs() > 1e-6)
        .count();
    assert!(flips < 5, "spin changed sign {flips} times at rest");
    let peak_tail = tail.iter().map(|p| p.2.abs()).fold(0.0, f64::max);
    assert!(peak_tail < 0.05, "residual spin {peak_tail} rad/s");
}

/// A sphere that cannot rotate, resting on a plane tilted by `angle`; returns how far it slid
/// along the slope between `time / 2` and `time` (after the contact has settled).
fn incline_slide(mu: f64, angle_deg: f64, time: f64) -> f64 {
    let keys = format!("restitution = 0.3\nstatic_friction = {mu}");
    let t = table(&keys);
    let density = t.material(0).density;
    let mass = density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let pe = PairElastic::of(t.material(0), t.material(0));
    let a = angle_deg.to_radians();
    let g = Vec3::new(9.81 * a.sin(), 0.0, -9.81 * a.cos());
    let delta =
        (mass * 9.81 * a.cos() / (4.0 / 3.0 * pe.effective_youngs * R.sqrt())).powf(2.0 / 3.0);
    let mut p = Particles::new();
    p.push(Vec3::new(0.0, 0.0, R - delta), R, 0, density);
    // Pinned from rolling: the incline test of a block, reduced to one sphere.
    p.inv_inertia[0] = 0.0;
    let floor = Wall::plane("slope", 0, Vec3::ZERO, Vec3::Z);
    let dt = 5e-6;
    let mut w = world(t, p, vec![floor], dt, g);
    let steps = (time / dt) as usize;
    let mut half = 0.0;
    for s in 0..steps {
        if s == steps / 2 {
            half = w.particles.position[0].x;
        }
        w.step().unwrap();
    }
    w.particles.position[0].x - half
}

#[test]
fn pinned_sphere_sticks_below_friction_angle_and_slides_above() {
    for mu in [0.3, 0.6, 0.88] {
        let phi = f64::atan(mu).to_degrees();
        let below = incline_slide(mu, phi - 1.0, 0.1);
        let above = incline_slide(mu, phi + 1.0, 0.1);
        // Sticking: only the elastic tangential deflection (micrometres).
        assert!(
            below.abs() < 2e-6,
            "mu {mu}: slid {below} m at {:.1}°",
            phi - 1.0
        );
        // Sliding: ½ g (sin − μ cos) t², at least half of it.
        let a = (phi + 1.0f64).to_radians();
        let expected = 0.5 * 9.81 * (a.sin() - mu * a.cos()) * 0.01;
        assert!(
            above > 0.5 * expected,
            "mu {mu}: slid only {above} m at {:.1}° (free sliding {expected})",
            phi + 1.0
        );
    }
}

/// A sphere spinning about the vertical in a cradle of four fixed spheres, without sliding
/// friction: only the four contacts' constant rolling torques act on its spin. Returns the
/// spin about z after each step, the resisting torque Σ μ_r |F_n| R_lever of the settled
/// contacts and the sphere's moment of inertia.
fn cradle_spin(mu_r: f64, omega0: f64, dt: f64, steps: usize) -> (Vec<f64>, f64, f64) {
    let keys = format!(
        "restitution = 0.5\nstatic_friction = 0.0\nrolling = \"constant_torque\"\nrolling_friction = {mu_r}"
    );
    let t = table(&keys);
    let density = t.material(0).density;
    let mut p = Particles::new();
    let s = 0.9 * R;
    for (x, y) in [(-s, -s), (-s, s), (s, -s), (s, s)] {
        p.push(Vec3::new(x, y, 0.0), R, 0, density);
    }
    let h = (4.0 * R * R - 2.0 * s * s).sqrt();
    let ball = p.push(Vec3::new(0.0, 0.0, h), R, 0, density);
    let mut w = world(t, p, vec![], dt, Vec3::new(0.0, 0.0, -9.81));
    // The cradle is held still: sleepers are a fixed boundary.
    w.put_to_sleep(|p, k| p.id[k] == ball);
    for _ in 0..(0.05 / dt) as usize {
        w.step().unwrap();
    }
    let k = index(&w, ball);
    let loads = w.contact_loads();
    assert_eq!(loads.len(), 4, "the sphere sits on all four");
    let resisting: f64 = loads
        .iter()
        .map(|c| mu_r * c.force_on_i.dot(c.normal).abs() * (R - 0.5 * c.overlap))
        .sum();
    let inertia = w.particles.inertia[k];
    w.particles.omega[k] = Vec3::new(0.0, 0.0, omega0);
    let spins = (0..steps)
        .map(|_| {
            w.step().unwrap();
            w.particles.omega[index(&w, ball)].z
        })
        .collect();
    (spins, resisting, inertia)
}

#[test]
fn constant_torque_stops_a_spin_held_by_several_contacts_and_never_reverses_it() {
    let (mu_r, omega0, dt) = (0.3, 20.0, 1e-5);
    let (_, resisting, inertia) = cradle_spin(mu_r, omega0, dt, 0);
    // ω(t) = ω0 − (M / I) t until it stops at t* = I ω0 / M, then stays at rest.
    let stop = inertia * omega0 / resisting;
    let steps = (2.0 * stop / dt) as usize;
    let (spins, _, _) = cradle_spin(mu_r, omega0, dt, steps);
    let expected = omega0 - resisting / inertia * (0.5 * stop);
    let measured = spins[(0.5 * stop / dt) as usize];
    assert!(
        (measured / expected - 1.0).abs() < 0.01,
        "at t*/2: {measured} rad/s, expected {expected}"
    );
    let after = &spins[(1.1 * stop / dt) as usize..];
    let worst = after.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    assert!(
        worst < 1e-9 * omega0,
        "spin after stopping up to {worst} rad/s: the four contacts reverse it"
    );
}

#[test]
fn velocity_dependent_restitution_follows_its_power_law_within_2_percent() {
    // e(v) = e0 below v0 and e0 (v/v0)^-alpha above it, read from the rebound of head-on
    // impacts on a wall and between spheres, free and clamped normal force.
    let (e0, v0, alpha): (f64, f64, f64) = (0.6, 0.5, 0.25);
    for clamp in ["free", "clamped"] {
        let keys = format!(
            "damping = \"velocity_dependent\"\nrestitution = {e0}\nreference_speed = {v0}\nrestitution_exponent = {alpha}\nnormal_force = \"{clamp}\"\nstatic_friction = 0.0"
        );
        for v in [0.2, 1.0, 2.5, 6.0] {
            let expected = if v <= v0 {
                e0
            } else {
                e0 * (v / v0).powf(-alpha)
            };
            for wall in [false, true] {
                let (_, _, measured) = head_on(&keys, v, wall, 200.0);
                assert!(
                    (measured / expected - 1.0).abs() < 0.02,
                    "{clamp}, wall {wall}, v {v}: expected {expected}, measured {measured}"
                );
            }
        }
    }
}

/// A sphere of radius R hitting the floor at 1 m/s, `angle_deg` from the normal, through the
/// contact law `interaction` (gravity off): the tangential and normal impulses the floor gave
/// it, (J_t, J_n, J_n⁺) with J_n⁺ the impulse of the compressive part of the normal force only.
fn oblique_impulses(interaction: &str, angle_deg: f64) -> (f64, f64, f64) {
    let t = table(interaction);
    let m = t.material(0).clone();
    let pe = PairElastic::of(&m, &m);
    let mass = m.density * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let a = angle_deg.to_radians();
    let v = Vec3::new(a.sin(), 0.0, -a.cos());
    let tc = hertz_contact_time(mass, R, pe.effective_youngs, a.cos());
    let dt = tc / 200.0;
    let mut p = Particles::new();
    p.push(Vec3::new(0.0, 0.0, R + 0.5 * a.cos() * dt), R, 0, m.density);
    p.velocity[0] = v;
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(t, p, vec![floor], dt, Vec3::ZERO);
    let (mut jt, mut jn, mut jn_plus) = (0.0, 0.0, 0.0);
    for _ in 0..2000 {
        w.step().unwrap();
        // The force on the floor is minus the force on the sphere.
        let f = -w.walls[0].force;
        jt += f.x.abs() * dt;
        jn += f.z * dt;
        jn_plus += f.z.max(0.0) * dt;
    }
    assert!(
        w.particles.velocity[0].z > 0.0,
        "{interaction} at {angle_deg}°: the sphere must rebound"
    );
    (jt, jn, jn_plus)
}

/// The Coulomb bound over a whole oblique impact: with `friction_cap = "compressive"` the
/// tangential impulse never exceeds μ_s times the compressive normal impulse, and with the
/// normal force clamped at zero (nothing pulls) μ_s times the normal impulse itself, at
/// glancing angles where the contact slides throughout; the default rule (μ_s |F_n|,
/// "strict") lets the damper's pull late in the contact carry friction and exceeds both.
#[test]
fn an_oblique_impact_takes_no_more_tangential_impulse_than_mu_times_the_normal() {
    let mu = 0.4;
    for angle in [60.0, 70.0, 80.0] {
        let law =
            format!("restitution = 0.45\nstatic_friction = {mu}\nfriction_cap = \"compressive\"");
        let (jt, jn, jn_plus) = oblique_impulses(&law, angle);
        eprintln!(
            "{angle}°: J_t/J_n⁺ {:.4}, J_t/J_n {:.4}",
            jt / jn_plus,
            jt / jn
        );
        assert!(
            jt <= mu * jn_plus * (1.0 + 1e-9),
            "{angle}°: J_t/J_n⁺ = {} > μ {mu} (J_t/J_n = {})",
            jt / jn_plus,
            jt / jn
        );
        let clamped = format!("{law}\nnormal_force = \"clamped\"");
        let (jt, jn, jn_plus) = oblique_impulses(&clamped, angle);
        assert_eq!(jn, jn_plus, "clamped: the normal force never pulls");
        assert!(
            jt <= mu * jn * (1.0 + 1e-9),
            "{angle}°, clamped: J_t/J_n = {} > μ {mu}",
            jt / jn
        );
        // Sliding throughout at these angles: the bound is reached, not merely respected.
        assert!(jt > 0.95 * mu * jn, "{angle}°: J_t/J_n = {}", jt / jn);
    }
    let (jt, _, jn_plus) =
        oblique_impulses(&format!("restitution = 0.45\nstatic_friction = {mu}"), 80.0);
    eprintln!("80°, strict: J_t/J_n⁺ {:.4}", jt / jn_plus);
    assert!(
        jt > mu * jn_plus * 1.01,
        "the |F_n| rule at 80°: J_t/J_n⁺ = {}",
        jt / jn_plus
    );
}

/// With JKR adhesion `friction_cap = "commercial"` counts the load from the pull-off, as the
/// commercial code does: a contact pressed lightly or held at a small gap (net normal force
/// near zero or pulling) carries friction μ_s (F_n − F_att + 3πγR*) while it slides.
#[test]
fn an_adhesive_contact_counts_its_friction_load_from_the_pull_off() {
    use dibble::dem::contact::ContactHistory;
    let (mu, gamma) = (0.5, 0.5);
    let t = table(&format!(
        "law = \"hertz_mindlin_jkr\"\nrestitution = 0.5\nstatic_friction = {mu}\nsurface_energy = {gamma}\nfriction_cap = \"commercial\""
    ));
    let law = t.interaction(0, 0).unwrap().contact.clone();
    let r = 1e-3;
    let pull_off = 3.0 * std::f64::consts::PI * gamma * r;
    // Sliding along x at a small overlap, where the net normal force is about zero.
    for overlap in [-1e-7, 0.0, 2e-7, 1e-6] {
        let mut h = ContactHistory::default();
        h.flags |= ContactHistory::TOUCHED;
        let g = common::contact_geometry(overlap, r, Vec3::new(1.0, 0.0, 0.0));
        let f = law.force(&g, &mut h);
        assert!(f.active, "δ {overlap:e}");
        let tangential = f.force.x.abs();
        let bound = mu * (f.normal_force + pull_off);
        assert!(
            (tangential - bound).abs() <= 1e-9 * bound.max(1e-12),
            "δ {overlap:e}: |F_t| {tangential:e} against μ (F_n + F_po) {bound:e} (F_n {:e})",
            f.normal_force
        );
        assert!(tangential > 0.0);
    }
}
