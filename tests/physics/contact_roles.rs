//! Contact laws composed by role: the presets against the single-piece laws of their names (bit for
//! bit, on random load–unload sequences and in a world), JKR on the plastic curves (γ = 0 identity,
//! pull-off after a sub-yield loading, energy bookkeeping of impacts above yield), and the model
//! file: role names, presets, several pairs per `[[interaction]]`, a pair given twice, and a pair
//! given none.

use crate::common;
use crate::reference;

use common::{index, world};
use dibble::dem::contact::{ContactForce, ContactGeometry, ContactHistory, ContactLaw, RollingLaw};
use dibble::dem::material::{Interaction, MaterialTable, PairElastic};
use dibble::dem::particles::Particles;
use dibble::dem::walls::Wall;
use dibble::dem::world::{World, WorldConfig};
use dibble::dem::Vec3;
use dibble::model::ModelSpec;
use std::f64::consts::PI;
use std::sync::Arc;

/// SplitMix64: a seeded stream of numbers for the random cases.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Log-uniform in [lo, hi).
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[(self.next() % items.len() as u64) as usize]
    }
    fn vector(&mut self, scale: f64) -> Vec3 {
        Vec3::new(
            self.range(-scale, scale),
            self.range(-scale, scale),
            self.range(-scale, scale),
        )
    }
    fn unit_vector(&mut self) -> Vec3 {
        loop {
            let v = self.vector(1.0);
            let l = v.length();
            if l > 0.1 && l < 1.0 {
                return v / l;
            }
        }
    }
}

/// A two-material model ("a", "b") with one interaction a–b of the given keys.
fn two_materials(e_a: f64, nu_a: f64, e_b: f64, nu_b: f64, interaction: &str) -> String {
    format!(
        "[[material]]\nname = \"a\"\ndensity = 1000.0\nyoungs_modulus = {e_a:e}\npoisson_ratio = {nu_a}\n\n\
         [[material]]\nname = \"b\"\ndensity = 1500.0\nyoungs_modulus = {e_b:e}\npoisson_ratio = {nu_b}\n\n\
         [[interaction]]\nmaterials = [\"a\", \"b\"]\n{interaction}\n"
    )
}

fn build(text: &str, origin: &str) -> Result<MaterialTable, String> {
    let spec: ModelSpec = toml::from_str(text).map_err(|e| e.to_string())?;
    spec.build(origin)
}

/// One random interaction: its model-file keys and the single-piece law they stand for.
struct Case {
    keys: String,
    old: Box<dyn ContactLaw>,
    scale: f64,
}

/// A random preset with random parameters between materials of effective moduli `pe`, for
/// contacts of effective radius about `r`.
fn random_case(rng: &mut Rng, pe: PairElastic, r: f64) -> Case {
    use reference::{
        ElastoPlastic, FrictionCap, HertzMindlin, HertzMindlinJkr, Hysteretic, TangentialSpring,
    };
    let (e_star, g_star) = (pe.effective_youngs, pe.effective_shear);
    let restitution = if rng.chance(0.1) {
        1.0
    } else {
        rng.range(0.05, 0.99)
    };
    let mu = if rng.chance(0.1) {
        0.0
    } else {
        rng.range(0.05, 1.5)
    };
    let clamped = rng.chance(0.4);
    let commercial = rng.chance(0.5);
    let spring_cap = rng.chance(0.4);
    let displacement = rng.chance(0.4);
    let mut keys = format!("restitution = {restitution:e}\nstatic_friction = {mu:e}\n");
    let mut hertz = HertzMindlin::new(e_star, g_star, restitution, mu);
    if clamped {
        keys += "normal_force = \"clamped\"\n";
        if commercial {
            keys += "restitution_mapping = \"commercial\"\n";
        }
        hertz = hertz.with_clamped_normal(!commercial);
    } else if commercial {
        // Read but without effect on a free normal force.
        keys += "restitution_mapping = \"commercial\"\n";
    }
    if spring_cap {
        keys += "friction_cap = \"spring\"\n";
        hertz = hertz.with_friction_cap(FrictionCap::SpringOnly);
    }
    if displacement {
        keys += "tangential_spring = \"displacement\"\n";
        hertz = hertz.with_tangential_spring(TangentialSpring::Displacement);
    }
    // Overlaps of the order of those of a soft contact: up to a few 1e-3 R*.
    let scale = r * rng.log_range(1e-4, 5e-3);
    let law = *rng.pick(&[
        "hertz_mindlin",
        "hertz_mindlin_jkr",
        "hertz_mindlin_plastic",
        "hertz_mindlin_hysteretic",
    ]);
    if law != "hertz_mindlin" || rng.chance(0.5) {
        keys += &format!("law = \"{law}\"\n");
    }
    let old: Box<dyn ContactLaw> = match law {
        "hertz_mindlin" => Box::new(hertz),
        "hertz_mindlin_jkr" => {
            // γ such that the attractive range is a sizeable part of the overlaps, or 0.
            let gamma = if rng.chance(0.1) {
                0.0
            } else {
                // |δ_c| ≈ 0.8 (π²γ²R*/E*²)^{1/3}: γ ≈ E* (scale³/R*)^{1/2} / π, varied.
                e_star * (scale.powi(3) / r).sqrt() / PI * rng.log_range(0.05, 3.0)
            };
            keys += &format!("surface_energy = {gamma:e}\n");
            Box::new(HertzMindlinJkr::new(hertz, e_star, gamma))
        }
        "hertz_mindlin_plastic" => {
            // Yield at δ_y = R* (π p_y / 2E*)², somewhere among the overlaps, or never.
            let yield_pressure = if rng.chance(0.1) {
                // Never reached (a model file takes no infinite yield pressure).
                keys += "yield_pressure = 1e300\n";
                1e300
            } else {
                let dy = scale * rng.log_range(0.01, 3.0);
                let p = 2.0 * e_star / PI * (dy / r).sqrt();
                keys += &format!("yield_pressure = {p:e}\n");
                p
            };
            Box::new(ElastoPlastic::new(hertz, e_star, yield_pressure))
        }
        _ => {
            let e_p = if rng.chance(0.1) {
                1.0
            } else {
                rng.range(0.05, 0.999)
            };
            keys += &format!("plastic_restitution = {e_p:e}\n");
            Box::new(Hysteretic::new(hertz, e_star, e_p))
        }
    };
    Case { keys, old, scale }
}

fn same_force(a: &ContactForce, b: &ContactForce) -> bool {
    a.force.to_array().map(f64::to_bits) == b.force.to_array().map(f64::to_bits)
        && a.normal_force.to_bits() == b.normal_force.to_bits()
        && a.tangential_stiffness.to_bits() == b.tangential_stiffness.to_bits()
        && a.active == b.active
}

fn same_history(a: &ContactHistory, b: &ContactHistory) -> bool {
    a.tangential.to_array().map(f64::to_bits) == b.tangential.to_array().map(f64::to_bits)
        && a.rolling.to_array().map(f64::to_bits) == b.rolling.to_array().map(f64::to_bits)
        && a.flags == b.flags
        && a.max_overlap.to_bits() == b.max_overlap.to_bits()
}

/// Cases × steps compared, and how many steps were pressed, parted or attracting.
const CASES: usize = 3000;
const STEPS: usize = 300;

/// Every preset, as loaded from a model file, against the single-piece law of the same name:
/// 3000 random interactions (moduli, restitution, friction, clamp, mapping, cap, spring form,
/// γ, p_y, e_p), each over 300 steps of a random load–unload–reload sequence (overlap
/// wandering across the attractive gap, the yield overlap and the plastic overlap; normal,
/// relative velocity, spins and time step changing every step; sometimes a random starting
/// history), with a rolling law run on both to evolve the rolling history. Force, normal
/// force, tangential stiffness, the active flag and the whole history must be bitwise equal
/// at every step, and so must max_gap, restitution and the adhesion energy bound.
#[test]
fn presets_are_bitwise_the_single_piece_laws() {
    let mut rng = Rng(0x00C0_FFEE);
    let (mut pressed, mut attracting, mut parted, mut resets) = (0usize, 0usize, 0usize, 0usize);
    let mut seen_laws = std::collections::BTreeSet::new();
    for case_index in 0..CASES {
        let (e_a, e_b) = (rng.log_range(1e5, 1e9), rng.log_range(1e5, 1e9));
        let (nu_a, nu_b) = (rng.range(0.0, 0.49), rng.range(0.0, 0.49));
        let r = rng.log_range(2e-4, 5e-3);
        // The model text's numbers are parsed back to the same bits as these.
        let text0 = two_materials(
            e_a,
            nu_a,
            e_b,
            nu_b,
            "restitution = 0.5\nstatic_friction = 0.5",
        );
        let t0 = build(&text0, "random model").expect("model builds");
        let pe = PairElastic::of(t0.material(0), t0.material(1));
        let case = random_case(&mut rng, pe, r);
        let rolling_keys = *rng.pick(&[
            "",
            "rolling = \"epsd2\"\nrolling_friction = 0.3\n",
            "rolling = \"epsd\"\nrolling_friction = 0.2\nrolling_damping = 0.4\n",
            "rolling = \"constant_torque\"\nrolling_friction = 0.3\n",
        ]);
        let text = two_materials(
            e_a,
            nu_a,
            e_b,
            nu_b,
            &format!("{}{rolling_keys}", case.keys),
        );
        let table = build(&text, "random model")
            .unwrap_or_else(|e| panic!("case {case_index}: {e}\n{text}"));
        let ix = table.interaction(0, 1).expect("interaction a–b");
        let new = &ix.contact;
        let rolling: Option<&Arc<dyn RollingLaw>> = ix.rolling.as_ref();
        assert_eq!(new.name(), case.old.name(), "case {case_index}");
        seen_laws.insert(new.name());
        for radius in [r, 2.0 * r, 0.5 * r] {
            assert_eq!(
                new.max_gap(radius).to_bits(),
                case.old.max_gap(radius).to_bits()
            );
            assert_eq!(
                new.adhesion_energy_bound(radius).to_bits(),
                case.old.adhesion_energy_bound(radius).to_bits(),
                "case {case_index}"
            );
        }
        assert_eq!(
            new.restitution().map(f64::to_bits),
            case.old.restitution().map(f64::to_bits)
        );
        // The sequence.
        let gap = case.old.max_gap(r).max(0.05 * case.scale);
        let mut history = if rng.chance(0.2) {
            ContactHistory {
                tangential: rng.vector(1e-3 * case.scale * pe.effective_shear.sqrt()),
                rolling: rng.vector(1e-9),
                flags: if rng.chance(0.5) {
                    ContactHistory::TOUCHED
                } else {
                    0
                },
                max_overlap: if rng.chance(0.5) {
                    rng.range(0.0, 2.0 * case.scale)
                } else {
                    0.0
                },
                ..ContactHistory::default()
            }
        } else {
            ContactHistory::default()
        };
        let mut old_history = history;
        let mut overlap = rng.range(-gap, case.scale);
        let mut normal = rng.unit_vector();
        let mass = rng.log_range(1e-7, 1e-3);
        let speed = rng.log_range(1e-4, 3.0);
        for _ in 0..STEPS {
            // Drift, with now and then a jump: loading, unloading, parting, reloading.
            overlap += rng.range(-0.12, 0.1) * case.scale;
            if rng.chance(0.03) {
                overlap = rng.range(-1.5 * gap, 2.0 * case.scale);
            }
            if rng.chance(0.01) {
                overlap = 0.0;
            }
            normal = (normal + rng.vector(0.05)).normalize();
            let wall = rng.chance(0.2);
            let g = ContactGeometry {
                normal,
                overlap,
                effective_radius: r,
                effective_mass: mass,
                lever_i: r,
                lever_j: if wall { 0.0 } else { 1.5 * r },
                relative_velocity: rng.vector(speed),
                omega_i: rng.vector(speed / r),
                omega_j: if wall {
                    Vec3::ZERO
                } else {
                    rng.vector(speed / r)
                },
                mass_i: 2.0 * mass,
                mass_j: if wall { f64::INFINITY } else { 2.0 * mass },
                inertia_i: 0.8 * mass * r * r,
                inertia_j: if wall {
                    f64::INFINITY
                } else {
                    0.8 * mass * r * r
                },
                dt: rng.log_range(1e-7, 1e-5),
            };
            let (a, b) = (
                new.force(&g, &mut history),
                case.old.force(&g, &mut old_history),
            );
            assert!(
                same_force(&a, &b) && same_history(&history, &old_history),
                "case {case_index} ({}), overlap {overlap:e}:\nnew {a:?} {history:?}\nold {b:?} {old_history:?}\n{}",
                new.name(),
                case.keys
            );
            if a.active {
                if let Some(rolling) = rolling {
                    let (ta, tb) = (
                        rolling.torques(&g, &a, &mut history),
                        rolling.torques(&g, &b, &mut old_history),
                    );
                    let bits = |t: dibble::dem::contact::RollingTorques| {
                        let [a, b, c] = t.on_i.to_array();
                        let [d, e, f] = t.on_j.to_array();
                        [a, b, c, d, e, f, t.resisting_i, t.resisting_j].map(f64::to_bits)
                    };
                    assert_eq!(bits(ta), bits(tb));
                    assert!(same_history(&history, &old_history));
                }
                pressed += 1;
                attracting += (a.normal_force < 0.0) as usize;
            } else if history.max_overlap > 0.0 {
                parted += 1;
            } else {
                resets += 1;
            }
        }
    }
    eprintln!(
        "{} evaluations: {pressed} active ({attracting} attracting), {parted} parted, {resets} apart; laws {seen_laws:?}",
        CASES * STEPS
    );
    assert_eq!(seen_laws.len(), 4);
    // The sequences must exercise every branch.
    assert!(pressed > CASES * STEPS / 4 && attracting > 1000 && parted > 1000 && resets > 1000);
}

/// A small heap settling on a floor, as loaded from `keys` (hertz_mindlin family), and with
/// the same interaction's contact law replaced by `old`: positions and velocities after 6000
/// steps must agree bit for bit.
fn heap(table: MaterialTable) -> Vec<[u64; 6]> {
    const R: f64 = 0.002;
    let density = table.material(0).density;
    let mut p = Particles::new();
    for k in 0..10 {
        let x = 0.4 * R * (k as f64 * 1.7).sin();
        let y = 0.4 * R * (k as f64 * 2.3).cos();
        let id = p.push(Vec3::new(x, y, R + k as f64 * 2.05 * R), R, 0, density);
        p.velocity[id as usize] = Vec3::new(0.05 * (k as f64).cos(), 0.02, -0.3);
        p.omega[id as usize] = Vec3::new(3.0, -2.0, 1.0 * k as f64);
    }
    let floor = Wall::plane("floor", 0, Vec3::ZERO, Vec3::Z);
    let mut w = world(table, p, vec![floor], 2e-6, Vec3::new(0.0, 0.0, -9.81));
    let mut most_contacts = 0;
    for step in 0..6000 {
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
fn worlds_with_presets_run_bitwise_as_with_the_single_piece_laws() {
    use reference::{ElastoPlastic, HertzMindlin, HertzMindlinJkr, Hysteretic};
    let one = |keys: &str| {
        common::table(&format!(
            "restitution = 0.4\nstatic_friction = 0.5\nrolling = \"epsd\"\nrolling_friction = 0.2\n{keys}"
        ))
    };
    let t = one("");
    let pe = PairElastic::of(t.material(0), t.material(0));
    let (e, g) = (pe.effective_youngs, pe.effective_shear);
    let hertz = || HertzMindlin::new(e, g, 0.4, 0.5);
    let cases: Vec<(&str, Arc<dyn ContactLaw>)> = vec![
        ("", Arc::new(hertz())),
        (
            "law = \"hertz_mindlin_jkr\"\nsurface_energy = 0.2",
            Arc::new(HertzMindlinJkr::new(hertz(), e, 0.2)),
        ),
        (
            "law = \"hertz_mindlin_plastic\"\nyield_pressure = 3e4",
            Arc::new(ElastoPlastic::new(hertz(), e, 3e4)),
        ),
        (
            "law = \"hertz_mindlin_hysteretic\"\nplastic_restitution = 0.6",
            Arc::new(Hysteretic::new(hertz(), e, 0.6)),
        ),
    ];
    for (keys, old) in cases {
        let new_table = one(keys);
        let mut old_table = new_table.clone();
        let rolling = new_table.interaction(0, 0).unwrap().rolling.clone();
        old_table.set_interaction(
            0,
            0,
            Interaction {
                contact: old,
                rolling,
            },
        );
        assert_eq!(heap(new_table), heap(old_table), "[{keys}]");
    }
}

// ---- JKR on the plastic curves ----

/// A static contact of effective radius `r` at overlap `delta`, at rest.
fn at(delta: f64, r: f64) -> ContactGeometry {
    let mut g = common::contact_geometry(delta, r, Vec3::ZERO);
    g.effective_mass = 1e-5;
    g
}

/// The contact law of the given keys on the one-material test model, and its E*.
fn law(keys: &str) -> (Arc<dyn ContactLaw>, f64) {
    let t = common::table(keys);
    let pe = PairElastic::of(t.material(0), t.material(0));
    (
        t.interaction(0, 0).unwrap().contact.clone(),
        pe.effective_youngs,
    )
}

fn yield_overlap(e_star: f64, p_y: f64, r: f64) -> f64 {
    r * (PI * p_y / (2.0 * e_star)).powi(2)
}

#[test]
fn jkr_with_zero_surface_energy_is_bitwise_the_plastic_curves() {
    let mut rng = Rng(7);
    for (normal, key) in [
        ("plastic", "yield_pressure = 2e4"),
        ("hysteretic", "plastic_restitution = 0.5"),
    ] {
        let base =
            format!("restitution = 0.3\nstatic_friction = 0.6\nnormal = \"{normal}\"\n{key}");
        let (alone, _) = law(&base);
        let (jkr, _) = law(&format!("{base}\nadhesion = \"jkr\"\nsurface_energy = 0.0"));
        assert_eq!(jkr.name(), "composed");
        let (mut h1, mut h2) = (ContactHistory::default(), ContactHistory::default());
        let mut overlap = 0.0;
        for _ in 0..20_000 {
            overlap += rng.range(-1.1e-6, 1e-6);
            if rng.chance(0.01) {
                overlap = rng.range(-2e-6, 2e-5);
            }
            let mut g = at(overlap, 1e-3);
            g.relative_velocity = rng.vector(0.1);
            let (a, b) = (alone.force(&g, &mut h1), jkr.force(&g, &mut h2));
            assert!(
                same_force(&a, &b) && same_history(&h1, &h2),
                "{normal} at {overlap:e}"
            );
        }
        assert_eq!(alone.max_gap(1e-3), jkr.max_gap(1e-3));
    }
}

/// The most attractive normal force met while a contact loaded to `load` (from touch, in
/// 2000 steps) is pulled apart in 40 000 steps down to past the critical gap, and the overlap
/// at which it let go.
fn pull_off(law: &dyn ContactLaw, load: f64, r: f64) -> (f64, f64) {
    let mut h = ContactHistory::default();
    for k in 0..=2000 {
        law.force(&at(load * k as f64 / 2000.0, r), &mut h);
    }
    let end = -2.0 * law.max_gap(r);
    let (mut most, mut released) = (0.0f64, f64::NAN);
    for k in 0..=40_000 {
        let delta = load + (end - load) * k as f64 / 40_000.0;
        let f = law.force(&at(delta, r), &mut h);
        if !f.active && released.is_nan() {
            released = delta;
        }
        most = most.min(f.normal_force);
    }
    (most, released)
}

/// Pull-off after a sub-yield loading: the plastic curve is Hertz's there, so the contact is
/// JKR's and lets go at −3πγR* (within 1 %: the sampling of the separation), for sphere–sphere
/// and sphere–wall radii, loaded to half the yield overlap.
#[test]
fn jkr_on_the_plastic_curve_pulls_off_at_three_pi_gamma_r_after_an_elastic_loading() {
    let gamma = 0.1;
    for r in [1e-3, 5e-4] {
        // Yield at 20 |δ_c|: a loading to half of it stays elastic.
        let (probe, e_star) = law(&format!(
            "restitution = 1.0\nstatic_friction = 0.5\nadhesion = \"jkr\"\nsurface_energy = {gamma}"
        ));
        let dy = 20.0 * probe.max_gap(r);
        let p_y = 2.0 * e_star / PI * (dy / r).sqrt();
        assert!((yield_overlap(e_star, p_y, r) / dy - 1.0).abs() < 1e-12);
        let (jkr_plastic, _) = law(&format!(
            "restitution = 1.0\nstatic_friction = 0.5\nnormal = \"plastic\"\nyield_pressure = {p_y:e}\nadhesion = \"jkr\"\nsurface_energy = {gamma}"
        ));
        let (most, released) = pull_off(jkr_plastic.as_ref(), 0.5 * dy, r);
        let expected = -3.0 * PI * gamma * r;
        eprintln!(
            "R* {r}: pull-off {most:.6e} N vs {expected:.6e} N, released at {released:.3e} m"
        );
        assert!(
            (most / expected - 1.0).abs() < 0.01,
            "R* {r}: {most} vs {expected}"
        );
        // It lets go at the critical gap, within the sampling.
        assert!(released < 0.0 && (released / -probe.max_gap(r) - 1.0).abs() < 0.01);
        // Unloaded from above yield, the repulsion parts early and the attraction acts alone:
        // the pull-off is larger.
        let (most_yielded, _) = pull_off(jkr_plastic.as_ref(), 5.0 * dy, r);
        assert!(most_yielded < most * 1.01, "{most_yielded} vs {most}");
    }
}

/// The hysteretic curve unloads along its stiffer branch after any loading: its repulsion
/// falls faster, so the pull-off is at least 3πγR*, and equals the minimum of the documented
/// curve F = F_unload(δ_H) − 4√(πγE*) a^{3/2}, written out here, within 1e-4.
#[test]
fn jkr_on_the_hysteretic_curve_pulls_off_on_its_unloading_branch() {
    let (gamma, r, e_p) = (0.1, 1e-3, 0.8);
    let (l, e_star) = law(&format!(
        "restitution = 1.0\nstatic_friction = 0.5\nnormal = \"hysteretic\"\nplastic_restitution = {e_p}\nadhesion = \"jkr\"\nsurface_energy = {gamma}"
    ));
    let load = 5.0 * l.max_gap(r);
    let (most, _) = pull_off(l.as_ref(), load, r);
    let expected_jkr = -3.0 * PI * gamma * r;
    assert!(most <= expected_jkr, "{most} vs {expected_jkr}");
    // The curve written out: a from δ on the stable JKR branch (bisection), δ_H = a²/R*.
    let c = (4.0 * PI * gamma / e_star).sqrt();
    let radius = |delta: f64| {
        let (mut lo, mut hi) = ((PI * gamma * r * r / (4.0 * e_star)).cbrt(), 1e-2);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid * mid / r - c * mid.sqrt() < delta {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let a_max = radius(load);
    let dh_max = a_max * a_max / r;
    let lambda = 1.0 - e_p * e_p;
    let f_max = 4.0 / 3.0 * e_star * r.sqrt() * dh_max.powf(1.5);
    let mut curve_min = 0.0f64;
    let end = -l.max_gap(r);
    for k in 0..=40_000 {
        let delta = load + (end - load) * k as f64 / 40_000.0;
        let a = radius(delta);
        let dh = a * a / r;
        let h = ((dh - lambda * dh_max) / (dh_max - lambda * dh_max)).max(0.0);
        let f = f_max * h.powf(1.5) - 4.0 * (PI * gamma * e_star).sqrt() * a.powf(1.5);
        curve_min = curve_min.min(f);
    }
    eprintln!("hysteretic + JKR: pull-off {most:.6e} N, curve {curve_min:.6e} N, JKR {expected_jkr:.6e} N");
    assert!(
        (most / curve_min - 1.0).abs() < 1e-4,
        "{most} vs {curve_min}"
    );
}

/// A head-on impact at `speed` on `law` (restitution 1: no viscous loss), integrated with
/// velocity Verlet at 1e5 steps per unit of the Hertz contact time: the kinetic energy lost,
/// and the deepest overlap.
fn impact(law: &dyn ContactLaw, speed: f64, r: f64, mass: f64, e_star: f64) -> (f64, f64) {
    let t_c = 2.87 * (mass * mass / (r * e_star * e_star * speed)).powf(0.2);
    let dt = t_c / 20_000.0;
    let mut h = ContactHistory::default();
    let geometry = |delta: f64, v: f64| {
        let mut g = at(delta, r);
        g.effective_mass = mass;
        g.relative_velocity = Vec3::Z * v;
        g.dt = dt;
        g
    };
    let (mut delta, mut v) = (0.0, speed);
    let mut accel = -law.force(&geometry(delta, v), &mut h).normal_force / mass;
    let mut deepest = 0.0f64;
    let mut ended = false;
    for _ in 0..2_000_000 {
        let half = v + 0.5 * dt * accel;
        delta += dt * half;
        let f = law.force(&geometry(delta, half), &mut h);
        accel = -f.normal_force / mass;
        v = half + 0.5 * dt * accel;
        deepest = deepest.max(delta);
        if !f.active && delta < 0.0 && h == ContactHistory::default() {
            ended = true;
            break;
        }
    }
    assert!(
        ended && v < 0.0,
        "the pair must separate: δ {delta:e}, v {v:e}, {h:?}"
    );
    (0.5 * mass * (speed * speed - v * v), deepest)
}

/// The loss of the quasi-static cycle 0 → `deepest` → apart along `law`'s own curves, by
/// trapezoids on 200 000 intervals each way: work of loading minus work returned.
fn cycle_loss(law: &dyn ContactLaw, deepest: f64, r: f64) -> f64 {
    let n = 200_000;
    let mut h = ContactHistory::default();
    let force = |delta: f64, h: &mut ContactHistory| law.force(&at(delta, r), h).normal_force;
    let (mut work_in, mut previous) = (0.0, force(0.0, &mut h));
    for k in 1..=n {
        let delta = deepest * k as f64 / n as f64;
        let f = force(delta, &mut h);
        work_in += 0.5 * (f + previous) * deepest / n as f64;
        previous = f;
    }
    let end = -1.5 * law.max_gap(r);
    let step = (deepest - end) / n as f64;
    let mut work_out = 0.0;
    for k in 1..=n {
        let delta = deepest - step * k as f64;
        let f = force(delta, &mut h);
        work_out += 0.5 * (f + previous) * step;
        previous = f;
    }
    work_in - work_out
}

/// Impacts above yield on JKR + plastic and JKR + hysteretic: the kinetic energy lost equals
/// the area of the quasi-static cycle of the law's curves to the overlap reached (within 1 %:
/// the contact is rate-independent with restitution 1, so only the integration differs), and
/// exceeds what the same curve loses without adhesion (which lacks JKR's gap hysteresis and
/// is not drawn in as deep).
#[test]
fn impacts_on_jkr_with_plastic_curves_lose_their_cycle_area() {
    let (gamma, r, mass) = (0.02, 1e-3, 4e-6);
    for (normal, key) in [
        ("plastic", "yield_pressure = 1e5"),
        ("hysteretic", "plastic_restitution = 0.7"),
    ] {
        let base =
            format!("restitution = 1.0\nstatic_friction = 0.5\nnormal = \"{normal}\"\n{key}");
        let (alone, e_star) = law(&base);
        let (sticky, _) = law(&format!(
            "{base}\nadhesion = \"jkr\"\nsurface_energy = {gamma}"
        ));
        for speed in [0.5, 1.0, 2.0] {
            let (lost, deepest) = impact(sticky.as_ref(), speed, r, mass, e_star);
            let area = cycle_loss(sticky.as_ref(), deepest, r);
            let (lost_alone, _) = impact(alone.as_ref(), speed, r, mass, e_star);
            let kinetic = 0.5 * mass * speed * speed;
            eprintln!(
                "{normal} + JKR at {speed} m/s: lost {:.4} of the kinetic energy, cycle area {:.4}; without adhesion {:.4}",
                lost / kinetic,
                area / kinetic,
                lost_alone / kinetic
            );
            if normal == "plastic" {
                assert!(
                    deepest > 2.0 * yield_overlap(e_star, 1e5, r),
                    "the impact must yield"
                );
            }
            assert!(
                (lost / area - 1.0).abs() < 0.01,
                "{normal}, {speed} m/s: lost {lost} vs area {area}"
            );
            assert!(
                lost > lost_alone,
                "{normal}, {speed} m/s: {lost} vs {lost_alone}"
            );
            assert!(lost < kinetic);
        }
    }
}

// ---- The model file ----

fn one_material(keys: &str) -> Result<MaterialTable, String> {
    build(
        &format!(
            "[[material]]\nname = \"m\"\ndensity = 1000.0\nshear_modulus = 1.0e6\npoisson_ratio = 0.3\n\n[[interaction]]\nmaterials = [\"m\", \"m\"]\nrestitution = 0.5\nstatic_friction = 0.5\n{keys}\n"
        ),
        "roles.toml",
    )
}

#[test]
fn role_keys_choose_sub_models_and_errors_list_the_registered_names() {
    let name = |keys: &str| {
        one_material(keys)
            .unwrap()
            .interaction(0, 0)
            .unwrap()
            .contact
            .name()
    };
    assert_eq!(name(""), "hertz_mindlin");
    assert_eq!(name("normal = \"hertz\"\nadhesion = \"none\"\ndamping = \"viscoelastic\"\ntangential = \"mindlin\""), "hertz_mindlin");
    assert_eq!(
        name("adhesion = \"jkr\"\nsurface_energy = 0.1"),
        "hertz_mindlin_jkr"
    );
    assert_eq!(
        name("normal = \"plastic\"\nyield_pressure = 1e5"),
        "hertz_mindlin_plastic"
    );
    assert_eq!(
        name(
            "normal = \"plastic\"\nyield_pressure = 1e5\nadhesion = \"jkr\"\nsurface_energy = 0.1"
        ),
        "composed"
    );
    for (keys, needles) in [
        ("normal = \"plastik\"", vec!["roles.toml: [[interaction]] #1 (m–m): key 'normal': found \"plastik\", expected one of [\"hertz\", \"hysteretic\", \"plastic\"]"]),
        ("adhesion = \"dmt\"", vec!["key 'adhesion'", "[\"none\", \"jkr\"]"]),
        ("damping = \"hertzian\"", vec!["key 'damping'", "[\"velocity_dependent\", \"viscoelastic\"]"]),
        ("tangential = \"coulomb\"", vec!["key 'tangential'", "[\"mindlin\"]"]),
        ("rolling = \"sds\"", vec!["key 'rolling'", "[\"none\", \"constant_torque\", \"epsd\", \"epsd2\"]"]),
        ("law = \"hertz\"", vec!["key 'law'", "[\"hertz_mindlin\", \"hertz_mindlin_hysteretic\", \"hertz_mindlin_jkr\", \"hertz_mindlin_plastic\"]"]),
        ("normal = 3", vec!["key 'normal': expected a string, found integer"]),
        (
            "law = \"hertz_mindlin_jkr\"\nsurface_energy = 0.1\nnormal = \"plastic\"\nyield_pressure = 1e5",
            vec!["key 'normal': given together with 'law'", "\"hertz_mindlin_jkr\" is normal = \"hertz\", adhesion = \"jkr\""],
        ),
        ("normal = \"plastic\"", vec!["key 'yield_pressure': missing"]),
        ("normal = \"plastic\"\nyield_pressure = 1e5\nyield_presure = 1e5", vec!["roles.toml", "unknown key 'yield_presure'"]),
        // A key of a sub-model that was not chosen is unknown.
        ("surface_energy = 0.1", vec!["unknown key 'surface_energy'"]),
        ("adhesion = \"jkr\"\nsurface_energy = -0.1", vec!["key 'surface_energy': found -0.1"]),
    ] {
        let err = one_material(keys).map(|_| ()).expect_err(keys);
        for needle in needles {
            assert!(err.contains(needle), "[{keys}]: {err}\nlacks: {needle}");
        }
    }
}

const THREE: &str = "[[material]]\nname = \"pot\"\ndensity = 627.0\nyoungs_modulus = 1.25e6\npoisson_ratio = 0.43\n\n\
                     [[material]]\nname = \"soil\"\ndensity = 1452.0\nshear_modulus = 1.0e6\npoisson_ratio = 0.42\n\n\
                     [[material]]\nname = \"steel\"\ndensity = 7800.0\nyoungs_modulus = 2.0e11\npoisson_ratio = 0.3\n";

#[test]
fn one_interaction_may_name_several_pairs() {
    let keys = "law = \"hertz_mindlin_jkr\"\nrestitution = 0.31\nstatic_friction = 0.88\nsurface_energy = 1.07\nrolling = \"constant_torque\"\nrolling_friction = 0.35";
    let both = build(
        &format!("{THREE}\n[[interaction]]\nmaterials = [[\"pot\", \"soil\"], [\"steel\", \"pot\"]]\n{keys}\n"),
        "pairs.toml",
    )
    .expect("two pairs in one entry");
    for (a, b) in [(0, 1), (0, 2)] {
        let names = [both.material(a).name.clone(), both.material(b).name.clone()];
        let single = build(
            &format!(
                "{THREE}\n[[interaction]]\nmaterials = [\"{}\", \"{}\"]\n{keys}\n",
                names[0], names[1]
            ),
            "pair.toml",
        )
        .unwrap();
        // Each pair's law has its own effective moduli, as if given alone.
        let g = at(1e-5, 1e-3);
        let (x, y) = (
            both.interaction(a, b)
                .unwrap()
                .contact
                .force(&g, &mut ContactHistory::default()),
            single
                .interaction(a, b)
                .unwrap()
                .contact
                .force(&g, &mut ContactHistory::default()),
        );
        assert!(same_force(&x, &y), "{names:?}");
        assert!(both.interaction(b, a).unwrap().rolling.is_some());
    }
    assert!(both.interaction(1, 2).is_none() && both.interaction(0, 0).is_none());
    // Different moduli, different forces.
    let g = at(1e-5, 1e-3);
    let pot_soil = both
        .interaction(0, 1)
        .unwrap()
        .contact
        .force(&g, &mut ContactHistory::default());
    let pot_steel = both
        .interaction(0, 2)
        .unwrap()
        .contact
        .force(&g, &mut ContactHistory::default());
    assert!(pot_steel.normal_force > pot_soil.normal_force);
    // A parameter error names the pair it was building.
    let err = build(
        &format!("{THREE}\n[[interaction]]\nmaterials = [[\"pot\", \"soil\"], [\"pot\", \"steel\"]]\nrestitution = 0.3\n"),
        "pairs.toml",
    )
    .map(|_| ())
    .unwrap_err();
    assert!(
        err.contains("pairs.toml: [[interaction]] #1 (pot–soil): key 'static_friction': missing"),
        "{err}"
    );
}

#[test]
fn a_pair_given_twice_is_an_error_naming_both_entries() {
    let keys = "restitution = 0.5\nstatic_friction = 0.5";
    for (entries, needles) in [
        (
            format!("[[interaction]]\nmaterials = [\"pot\", \"soil\"]\n{keys}\n\n[[interaction]]\nmaterials = [\"soil\", \"soil\"]\n{keys}\n\n[[interaction]]\nmaterials = [[\"pot\", \"steel\"], [\"soil\", \"pot\"]]\n{keys}\n"),
            vec!["dup.toml: [[interaction]] #3 (soil–pot): key 'materials': the pair soil–pot is given already by [[interaction]] #1; expected each pair of materials in one [[interaction]] only"],
        ),
        (
            format!("[[interaction]]\nmaterials = [[\"pot\", \"steel\"], [\"steel\", \"pot\"]]\n{keys}\n"),
            vec!["dup.toml: [[interaction]] #1 (steel–pot)", "given twice in this entry"],
        ),
    ] {
        let err = build(&format!("{THREE}\n{entries}"), "dup.toml").map(|_| ()).unwrap_err();
        for needle in needles {
            assert!(err.contains(needle), "{err}\nlacks: {needle}");
        }
    }
    for (materials, found) in [
        ("[\"pot\"]", "found [\"pot\"]"),
        (
            "[[\"pot\", \"soil\"], \"steel\"]",
            "found [[\"pot\", \"soil\"], \"steel\"]",
        ),
        (
            "[[\"pot\", \"soil\", \"steel\"]]",
            "found [[\"pot\", \"soil\", \"steel\"]]",
        ),
        ("3", "found 3"),
    ] {
        let err = build(
            &format!("{THREE}\n[[interaction]]\nmaterials = {materials}\n{keys}\n"),
            "shape.toml",
        )
        .map(|_| ())
        .unwrap_err();
        assert!(
            err.contains(&format!("shape.toml: [[interaction]] #1: key 'materials': {found}, expected two material names, e.g. [\"pot\", \"soil\"], or a list of such pairs")),
            "{materials}: {err}"
        );
    }
    let err = build(
        &format!("{THREE}\n[[interaction]]\nmaterials = [[\"pot\", \"sand\"]]\n{keys}\n"),
        "names.toml",
    )
    .map(|_| ())
    .unwrap_err();
    assert!(err.contains("names.toml: [[interaction]] #1: key 'materials': unknown material \"sand\", expected one of [\"pot\", \"soil\", \"steel\"]"), "{err}");
}

/// Pot and steel have no interaction: a world of both runs while they stay apart, and stops
/// with an error naming the pair, the step and the particle once they touch.
fn pot_and_steel(towards: f64, wall: bool) -> (World, Result<u64, String>) {
    let keys = "restitution = 0.5\nstatic_friction = 0.5";
    let t = build(
        &format!("{THREE}\n[[interaction]]\nmaterials = [[\"pot\", \"pot\"], [\"steel\", \"steel\"], [\"pot\", \"soil\"]]\n{keys}\n"),
        "missing.toml",
    )
    .unwrap();
    let (pot, steel) = (t.index_of("pot").unwrap(), t.index_of("steel").unwrap());
    let mut p = Particles::new();
    let r = 0.001;
    let a = p.push(Vec3::new(0.0, 0.0, 0.01), r, pot, 627.0);
    p.velocity[a as usize] = Vec3::new(0.0, 0.0, -towards);
    let walls = if wall {
        vec![Wall::plane("plate", steel, Vec3::ZERO, Vec3::Z)]
    } else {
        let b = p.push(Vec3::new(0.0, 0.0, 0.0), r, steel, 7800.0);
        p.velocity[b as usize] = Vec3::new(0.0, 0.0, towards);
        vec![Wall::plane(
            "floor",
            pot,
            Vec3::new(0.0, 0.0, -0.05),
            Vec3::Z,
        )]
    };
    let config = WorldConfig {
        dt: 1e-6,
        gravity: Vec3::ZERO,
        ..WorldConfig::default()
    };
    let mut w = World::new(p, t, walls, config).expect("a world with an unused pair builds");
    let mut result = Ok(0);
    for _ in 0..20_000 {
        if let Err(e) = w.step() {
            result = Err(e.to_string());
            break;
        }
        result = Ok(w.step_count);
    }
    (w, result)
}

#[test]
fn a_pair_without_interaction_may_exist_but_must_not_touch() {
    // Apart, moving away: no error.
    for wall in [false, true] {
        let (_, r) = pot_and_steel(-0.5, wall);
        assert_eq!(r, Ok(20_000));
    }
    // Towards each other at 0.5 m/s each (1 m/s closing), 8 mm apart: they touch after
    // 8 ms = 8000 steps; a sphere falling on the plate at 0.5 m/s from 9 mm after 18 000.
    let (w, r) = pot_and_steel(0.5, false);
    let err = r.unwrap_err();
    eprintln!("{err}");
    let step = w.step_count;
    assert!((7990..=8010).contains(&step), "stopped at step {step}");
    // Named in the order of the pair list, which reordering may turn.
    let p = &w.particles;
    let first = if p.material[0] == 0 {
        ("pot", "steel")
    } else {
        ("steel", "pot")
    };
    let (i, j) = (p.id[0], p.id[1]);
    assert!(
        err.contains(&format!(
            "at step {step}, particle {i}: particle {i} ({}) touches particle {j} ({}), but the model has no [[interaction]] between materials '{}' and '{}': add an [[interaction]] with materials = [\"{}\", \"{}\"]",
            first.0, first.1, first.0, first.1, first.0, first.1
        )),
        "{err}"
    );
    let p = &w.particles;
    let gap = (p.position[1] - p.position[0]).length() - 0.002;
    assert!(
        gap < 0.0 && gap > -2e-6,
        "stopped on the step of the touch: gap {gap}"
    );
    let (w, r) = pot_and_steel(0.5, true);
    let err = r.unwrap_err();
    eprintln!("{err}");
    assert!(
        (17_990..=18_010).contains(&w.step_count),
        "stopped at step {}",
        w.step_count
    );
    assert!(err.contains("particle 0 (pot) touches wall 'plate' (steel), but the model has no [[interaction]] between materials 'pot' and 'steel'"), "{err}");
}

#[test]
fn every_model_file_loads() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let spec = ModelSpec::load(&path).unwrap();
            let table = spec
                .build(&path.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"));
            assert!(!table.materials().is_empty());
            count += 1;
        }
    }
    assert!(count >= 3);
}

/// A normal curve that is not built in: the linear spring F = k δ, contact radius √(R*δ).
#[derive(Debug)]
struct Linear(f64);

impl dibble::dem::contact::normal::NormalCurve for Linear {
    fn name(&self) -> &'static str {
        "linear"
    }
    fn state(
        &self,
        overlap: f64,
        r: f64,
        _: &mut ContactHistory,
    ) -> dibble::dem::contact::normal::NormalState {
        use dibble::dem::contact::normal::NormalState;
        if overlap <= 0.0 {
            return NormalState::Apart;
        }
        NormalState::Pressed {
            elastic: self.0 * overlap,
            contact_radius: (r * overlap).sqrt(),
        }
    }
    fn loading_force(&self, overlap: f64, _: f64) -> f64 {
        self.0 * overlap
    }
}

/// A sub-model from outside the built-ins goes through the roles' trait objects: the Hertz
/// curve wrapped as such evaluates bitwise as the built-in one, and a linear spring acts as
/// itself, with JKR on top too.
#[test]
fn sub_models_that_are_not_built_in_evaluate_through_their_trait_objects() {
    use dibble::dem::contact::adhesion::jkr::Jkr;
    use dibble::dem::contact::normal::hertz::Hertz;
    use dibble::dem::contact::normal::NormalModel;
    use dibble::dem::contact::Composed;
    let (e, g_star) = (1.0e6, 4.0e5);
    let built_in = Composed::hertz_mindlin(e, g_star, 0.4, 0.5).into_law();
    let outside = Composed::hertz_mindlin(e, g_star, 0.4, 0.5)
        .with_normal(NormalModel::other(Hertz::new(e)))
        .into_law();
    assert_eq!(outside.name(), "hertz_mindlin");
    let mut rng = Rng(11);
    let (mut h1, mut h2) = (ContactHistory::default(), ContactHistory::default());
    for _ in 0..5000 {
        let mut g = at(rng.range(-2e-6, 2e-5), 1e-3);
        g.relative_velocity = rng.vector(0.1);
        let (a, b) = (built_in.force(&g, &mut h1), outside.force(&g, &mut h2));
        assert!(same_force(&a, &b) && same_history(&h1, &h2));
    }
    let linear =
        Composed::hertz_mindlin(e, g_star, 1.0, 0.5).with_normal(NormalModel::other(Linear(500.0)));
    assert_eq!(linear.name(), "composed");
    let f = linear
        .into_law()
        .force(&at(1e-5, 1e-3), &mut ContactHistory::default());
    assert!(f.active && (f.normal_force - 500.0 * 1e-5).abs() < 1e-15);
    let sticky = Composed::hertz_mindlin(e, g_star, 1.0, 0.5)
        .with_normal(NormalModel::other(Linear(500.0)))
        .with_adhesion(Jkr::new(e, 0.1))
        .into_law();
    assert!(sticky.max_gap(1e-3) > 0.0);
    // At touch: the spring at the Hertz-equivalent overlap a²/R*, less the JKR attraction.
    let f = sticky.force(&at(0.0, 1e-3), &mut ContactHistory::default());
    let a = Jkr::new(e, 0.1).contact_radius(0.0, 1e-3);
    let expected = 500.0 * a * a / 1e-3 - 4.0 * (PI * 0.1 * e).sqrt() * a.powf(1.5);
    assert!(
        f.active && (f.normal_force / expected - 1.0).abs() < 1e-9,
        "{f:?} vs {expected}"
    );
}
