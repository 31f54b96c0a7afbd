//! The virtual pressure film against loads given by hand: force conservation over the
//! sensel grid, the under-reading of a short impact by a 100 frames/s scan, the exposure
//! average, saturation, loads off the sensing area, determinism and the pictures; the
//! ceiling a body's momentum puts on what a sampled film can read.

use dibble::instruments::film::{
    sampled_reading_ceiling_n, FilmConfig, FrameSampling, PointLoad, PressureFilm,
    TEKSCAN_5250_SATURATION_PA,
};
use dibble::instruments::film_output::{pressure_map_svg, write_film_outputs};
use dibble::probes::film_feed::scan_reading_over_phases;
use std::f64::consts::PI;
use std::path::PathBuf;

/// Uniform numbers for the test loads, fixed by a seed.
struct TestRng(u64);

impl TestRng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dibble-film-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The observables of the coarse drop of scenarios/loop/ read every step, with `film_keys`
/// added to its film table; outputs under `out`.
fn coarse_drop_with_film(
    film_keys: &str,
    out: &std::path::Path,
) -> serde_json::Map<String, serde_json::Value> {
    let base =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/loop/drop-coarse.toml");
    let text = std::fs::read_to_string(&base).unwrap();
    let tag: String = film_keys
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect();
    let path = base.with_file_name(format!("film-{}-{tag}.toml", std::process::id()));
    let edited = text.replacen(
        "frame_rate_hz = 0.0",
        &format!("frame_rate_hz = 0.0\n{film_keys}"),
        1,
    );
    std::fs::write(&path, edited).unwrap();
    let scenario = dibble::scenario::Scenario::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    dibble::experiments::run(
        &scenario,
        out,
        &dibble::experiments::RunOptions { progress: false },
    )
    .unwrap()
    .observables
}

const IMPULSE_PEAK_N: f64 = 8.0;
const IMPULSE_START_S: f64 = 0.010;
const IMPULSE_DURATION_S: f64 = 0.010;
const STEP_S: f64 = 1e-5;
const RUN_STEPS: usize = 4000;

/// A 10 ms half-sine impact of 8 N peak on a 10 mm patch at the film centre, stepped at
/// 10 µs over 40 ms.
fn record_impulse(config: FilmConfig) -> PressureFilm {
    let mut film = PressureFilm::new(config).unwrap();
    for step in 0..=RUN_STEPS {
        let t = step as f64 * STEP_S;
        let u = (t - IMPULSE_START_S) / IMPULSE_DURATION_S;
        let force = if (0.0..=1.0).contains(&u) {
            IMPULSE_PEAK_N * (PI * u).sin()
        } else {
            0.0
        };
        film.record_step(t, &[PointLoad::new(0.0, 0.0, force, 0.010)])
            .unwrap();
    }
    film
}

#[test]
fn every_step_without_saturation_conserves_the_applied_force() {
    let (x0, y0) = (0.13, -0.07);
    let config = FilmConfig::tekscan_5250()
        .centred_at(x0, y0)
        .saturation(None)
        .every_step();
    let grid = config.grid();
    assert_eq!(grid.sensels_per_side, 44);
    assert!((grid.pitch_m - 0.2459 / 44.0).abs() < 1e-15);
    let pitch = grid.pitch_m;
    let mut film = PressureFilm::new(config).unwrap();
    let mut rng = TestRng(11);
    let mut applied_per_step = Vec::new();
    for step in 0..400 {
        let mut loads = Vec::new();
        for _ in 0..12 {
            let radius = rng.between(0.0, 3.0 * pitch);
            let x = rng.between(grid.x_min_m + radius, grid.x_min_m + grid.side_m() - radius);
            let y = rng.between(grid.y_min_m + radius, grid.y_min_m + grid.side_m() - radius);
            loads.push(PointLoad::new(x, y, rng.between(0.01, 20.0), radius));
        }
        // Patches centred on a sensel corner and on a sensel edge.
        let corner_x = grid.x_min_m + 20.0 * pitch;
        let corner_y = grid.y_min_m + 7.0 * pitch;
        loads.push(PointLoad::new(corner_x, corner_y, 3.0, 0.3 * pitch));
        loads.push(PointLoad::new(
            corner_x,
            corner_y + 0.5 * pitch,
            2.0,
            1.7 * pitch,
        ));
        loads.push(PointLoad::new(corner_x, corner_y, 5.0, 0.0));
        applied_per_step.push(loads.iter().map(|l| l.normal_force_n).sum::<f64>());
        film.record_step(step as f64 * 1e-5, &loads).unwrap();
    }
    assert_eq!(film.frames().len(), applied_per_step.len());
    for (frame, applied) in film.frames().iter().zip(&applied_per_step) {
        let relative = (frame.total_force_n - applied).abs() / applied;
        assert!(
            relative < 1e-9,
            "frame {}: recorded {} N, applied {applied} N",
            frame.index,
            frame.total_force_n
        );
    }
    let summary = film.summary();
    assert_eq!(summary.loads_outside + summary.loads_across_edge, 0);
    assert_eq!(summary.lost_impulse_ns, 0.0);
}

#[test]
fn patches_are_shared_by_the_sensels_they_overlap() {
    let config = FilmConfig::tekscan_5250().saturation(None).every_step();
    let grid = config.grid();
    let pitch = grid.pitch_m;
    let corner = (grid.x_min_m + 22.0 * pitch, grid.y_min_m + 22.0 * pitch);

    // A patch well inside one sensel lands in that sensel only.
    let mut film = PressureFilm::new(config.clone()).unwrap();
    let centre = (corner.0 + 0.5 * pitch, corner.1 + 0.5 * pitch);
    film.record_step(0.0, &[PointLoad::new(centre.0, centre.1, 1.0, 0.4 * pitch)])
        .unwrap();
    let map = film.peak_map().unwrap();
    let loaded: Vec<usize> = (0..map.pressure_pa.len())
        .filter(|&i| map.pressure_pa[i] > 0.0)
        .collect();
    assert_eq!(loaded, vec![22 * 44 + 22]);

    // A patch centred on a sensel corner splits into four near-equal quarters.
    let mut film = PressureFilm::new(config).unwrap();
    film.record_step(0.0, &[PointLoad::new(corner.0, corner.1, 1.0, 0.4 * pitch)])
        .unwrap();
    let map = film.peak_map().unwrap();
    let area = grid.sensel_area_m2();
    for (ix, iy) in [(21, 21), (22, 21), (21, 22), (22, 22)] {
        let share = map.pressure(ix, iy) * area;
        assert!(
            (share - 0.25).abs() < 0.02,
            "sensel ({ix}, {iy}) holds {share} N"
        );
    }
}

#[test]
fn a_short_impact_scanned_at_100_hz_reads_low() {
    let impulse_ns = IMPULSE_PEAK_N * IMPULSE_DURATION_S * 2.0 / PI;
    let seeds = 200u64;
    let mut recorded_peaks = Vec::new();
    for seed in 0..seeds {
        let film = record_impulse(
            FilmConfig::tekscan_5250()
                .sampling(FrameSampling::Scan)
                .phase_seed(seed),
        );
        let summary = film.summary();
        assert!((summary.true_peak_force_n - IMPULSE_PEAK_N).abs() < 1e-9);
        assert!((summary.applied_impulse_ns - impulse_ns).abs() / impulse_ns < 1e-6);
        // A 10 ms impact at 10 ms per frame is seen by one frame, whatever the phase.
        let seeing = film
            .frames()
            .iter()
            .filter(|f| f.total_force_n > 1e-12)
            .count();
        assert!(seeing <= 2, "seed {seed}: {seeing} frames see the impact");
        assert!(summary.recorded_peak_force_n <= summary.true_peak_force_n * (1.0 + 1e-9));
        recorded_peaks.push(summary.recorded_peak_force_n);
    }
    let mean = recorded_peaks.iter().sum::<f64>() / seeds as f64;
    let worst = recorded_peaks.iter().copied().fold(f64::INFINITY, f64::min);
    let best = recorded_peaks.iter().copied().fold(0.0, f64::max);
    println!(
        "scan 100 Hz, {seeds} phases: mean recorded peak {mean:.3} N ({:.1} % of {IMPULSE_PEAK_N} N), \
         worst {worst:.3} N ({:.1} %), best {best:.3} N",
        100.0 * mean / IMPULSE_PEAK_N,
        100.0 * worst / IMPULSE_PEAK_N
    );
    // A uniform phase reads 8 sin(πu): mean 16/π ≈ 5.09 N.
    assert!(mean < 0.75 * IMPULSE_PEAK_N, "mean recorded peak {mean} N");
    assert!(
        (mean - 2.0 * IMPULSE_PEAK_N / PI).abs() < 0.4,
        "mean {mean} N"
    );
    assert!(
        worst < 0.25 * IMPULSE_PEAK_N,
        "worst recorded peak {worst} N"
    );
}

#[test]
fn an_exposure_frame_reads_the_impulse_over_the_frame_period() {
    let impulse_ns = IMPULSE_PEAK_N * IMPULSE_DURATION_S * 2.0 / PI;
    let period = 0.01;
    // Frame clock aligned with the impact: one frame holds it whole.
    let film = record_impulse(
        FilmConfig::tekscan_5250()
            .sampling(FrameSampling::Exposure)
            .phase_offset(0.0),
    );
    let summary = film.summary();
    let expected = impulse_ns / period;
    println!(
        "exposure 100 Hz, aligned: recorded peak {:.4} N, impulse / period {expected:.4} N",
        summary.recorded_peak_force_n
    );
    assert!((summary.recorded_peak_force_n - expected).abs() / expected < 1e-4);
    assert!((summary.recorded_peak_time_s - 0.015).abs() < 1e-12);

    // Any phase: the frames hold the whole impulse, at most two of them share it.
    for seed in 0..50 {
        let film = record_impulse(
            FilmConfig::tekscan_5250()
                .sampling(FrameSampling::Exposure)
                .phase_seed(seed),
        );
        let summary = film.summary();
        assert!(
            (summary.recorded_impulse_ns - impulse_ns).abs() / impulse_ns < 1e-6,
            "seed {seed}: recorded impulse {} N s",
            summary.recorded_impulse_ns
        );
        let peak = summary.recorded_peak_force_n;
        assert!(peak >= 0.5 * expected * (1.0 - 1e-9) && peak <= expected * (1.0 + 1e-9));
    }
}

#[test]
fn a_concentrated_load_reads_the_clipped_value() {
    let config = FilmConfig::tekscan_5250().every_step();
    let grid = config.grid();
    let clipped_force = TEKSCAN_5250_SATURATION_PA * grid.sensel_area_m2();
    let x = grid.x_min_m + 10.5 * grid.pitch_m;
    let y = grid.y_min_m + 30.5 * grid.pitch_m;
    let mut film = PressureFilm::new(config).unwrap();
    film.record_step(0.0, &[PointLoad::new(x, y, 3.0 * clipped_force, 0.0)])
        .unwrap();
    film.record_step(1e-5, &[PointLoad::new(x, y, 0.5 * clipped_force, 0.0)])
        .unwrap();
    let frames = film.frames();
    assert!((frames[0].total_force_n - clipped_force).abs() <= 1e-12 * clipped_force);
    assert!((frames[0].peak_stress_pa - TEKSCAN_5250_SATURATION_PA).abs() < 1e-6);
    assert!((frames[1].total_force_n - 0.5 * clipped_force).abs() <= 1e-12 * clipped_force);
    let summary = film.summary();
    assert!((summary.true_peak_force_n - 3.0 * clipped_force).abs() < 1e-12);
    assert!((summary.peak_ratio.unwrap() - 1.0 / 3.0).abs() < 1e-9);
}

#[test]
fn loads_off_the_sensing_area_are_lost_and_counted() {
    let config = FilmConfig::tekscan_5250().saturation(None).every_step();
    let grid = config.grid();
    let x_max = grid.x_min_m + grid.side_m();
    let mut film = PressureFilm::new(config).unwrap();
    let steps = 100;
    for step in 0..steps {
        let loads = [
            // Wholly outside, beyond each side.
            PointLoad::new(x_max + 0.01, 0.0, 2.0, 0.002),
            PointLoad::new(0.0, grid.y_min_m - 0.001, 1.0, 0.0),
            // Centred on the edge: half of it is off the film.
            PointLoad::new(x_max, 0.0, 4.0, 0.004),
        ];
        film.record_step(step as f64 * 1e-4, &loads).unwrap();
    }
    let summary = film.summary();
    assert_eq!(summary.loads_outside, 2 * steps);
    assert_eq!(summary.loads_across_edge, steps);
    for frame in film.frames() {
        assert!(
            (frame.total_force_n - 2.0).abs() < 0.1,
            "frame reads {}",
            frame.total_force_n
        );
    }
    let recorded = film.frames()[0].total_force_n;
    assert!((recorded + summary.peak_lost_force_n - 7.0).abs() < 1e-9);
    let duration = (steps - 1) as f64 * 1e-4;
    assert!((summary.applied_impulse_ns - 7.0 * duration).abs() < 1e-12);
    assert!((summary.lost_impulse_ns - (7.0 - recorded) * duration).abs() < 1e-9);
}

#[test]
fn the_phase_is_fixed_by_the_seed() {
    let run = |seed: u64| {
        record_impulse(
            FilmConfig::tekscan_5250()
                .sampling(FrameSampling::Scan)
                .phase_seed(seed),
        )
    };
    let (a, b) = (run(42), run(42));
    assert_eq!(a.phase_s(), b.phase_s());
    assert_eq!(a.frames(), b.frames());
    assert_eq!(a.peak_map(), b.peak_map());

    let mut phases: Vec<f64> = (0..20)
        .map(|seed| FilmConfig::tekscan_5250().phase_seed(seed).phase_s())
        .collect();
    assert!(phases.iter().all(|&p| (0.0..0.01).contains(&p)));
    phases.sort_by(f64::total_cmp);
    assert!(
        phases.windows(2).all(|w| w[1] - w[0] > 1e-9),
        "repeated phase: {phases:?}"
    );
    let c = run(43);
    assert_ne!(a.frames()[0].time_s, c.frames()[0].time_s);
}

#[test]
fn the_pressure_map_picture_has_one_rect_per_sensel() {
    let film = record_impulse(FilmConfig::tekscan_5250().phase_offset(0.005));
    let summary = film.summary();
    assert!((summary.recorded_peak_time_s - 0.015).abs() < 1e-12);
    let map = film.peak_map().unwrap();
    let svg = pressure_map_svg(map, "impact <peak>", None);
    assert_eq!(svg.matches(r#"class="sensel""#).count(), 44 * 44);
    assert!(svg.contains("impact &lt;peak&gt;"));
    assert!(svg.contains("x (mm)") && svg.contains("kPa"));

    let dir = scratch_dir("outputs");
    let written = write_film_outputs(&film, &dir, "drop").unwrap();
    assert_eq!(written.len(), 3);
    let on_disk = std::fs::read_to_string(dir.join("drop_peak_map.svg")).unwrap();
    assert_eq!(on_disk.matches(r#"class="sensel""#).count(), 44 * 44);
    assert!(std::fs::read_to_string(dir.join("drop_force.svg"))
        .unwrap()
        .contains("<svg"));
    let csv = std::fs::read_to_string(dir.join("drop_frames.csv")).unwrap();
    assert_eq!(csv.lines().count(), film.frames().len() + 1);
    assert!(csv.starts_with("frame,time_s,total_force_n,contact_area_m2,peak_stress_pa"));
    let json = serde_json::to_string(&film.into_record()).unwrap();
    assert!(json.contains("\"recorded_peak_force_n\""));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_scan_reading_between_steps_interpolates_them() {
    // Steps 1 ms apart, frames every 10 ms from 0.25 ms: each instant falls a quarter of the
    // way through a step interval.
    let config = FilmConfig::tekscan_5250()
        .saturation(None)
        .phase_offset(0.00025);
    let mut film = PressureFilm::new(config).unwrap();
    for step in 0..=40 {
        let t = step as f64 * 1e-3;
        film.record_step(t, &[PointLoad::new(0.0, 0.0, 1000.0 * t, 0.0)])
            .unwrap();
    }
    let frames = film.frames();
    assert_eq!(frames.len(), 4);
    for (k, frame) in frames.iter().enumerate() {
        let t = 0.00025 + 0.01 * k as f64;
        assert!((frame.time_s - t).abs() < 1e-15);
        assert!(
            (frame.total_force_n - 1000.0 * t).abs() < 1e-9,
            "frame {k} reads {} N",
            frame.total_force_n
        );
    }
}

#[test]
fn a_soil_layer_over_the_film_spreads_the_pot_s_load() {
    // The coarse drop of scenarios/loop/ read every step, bare and under a 6 mm layer: the
    // same pot lands the same way; the film sees its load over a larger area at a lower
    // pressure, and the same total (nothing saturates or leaves the film here).
    let dir = scratch_dir("film-layer");
    let read = |layer: &str| {
        let o = coarse_drop_with_film(&format!("layer_thickness = {layer}"), &dir.join(layer));
        let get = |k: &str| o[k].as_f64().unwrap();
        (
            get("impact_force_sensor_n"),
            get("sensor_peak_stress_pa"),
            get("sensor_contact_area_m2"),
            get("impact_force_peak_n"),
        )
    };
    let bare = read("0.0");
    let covered = read("0.006");
    assert_eq!(bare.3, covered.3, "the pot feels no layer");
    assert!(
        covered.1 < 0.9 * bare.1,
        "peak pressure {covered:?} vs {bare:?}"
    );
    assert!(
        covered.2 > 1.5 * bare.2,
        "contact area {covered:?} vs {bare:?}"
    );
    assert!(
        (covered.0 - bare.0).abs() < 0.02 * bare.0,
        "force {covered:?} vs {bare:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sensels_average_over_their_area_and_below_the_sensitivity_read_nothing() {
    // One point load on one sensel: its pressure is the force over the sensel's area, so
    // the same load on sensels four times larger averages to a quarter of the pressure.
    let load_n = 0.5;
    let read = |density: f64, sensitivity_pa: f64| {
        let config = FilmConfig::tekscan_5250()
            .every_step()
            .sensel_density(density)
            .sensitivity(sensitivity_pa);
        let grid = config.grid();
        let (x, y) = (
            grid.x_min_m + 7.5 * grid.pitch_m,
            grid.y_min_m + 9.5 * grid.pitch_m,
        );
        let mut film = PressureFilm::new(config).unwrap();
        film.record_step(0.0, &[PointLoad::new(x, y, load_n, 0.0)])
            .unwrap();
        (
            film.frames()[0].total_force_n,
            film.unsensed_force_n(),
            load_n / grid.sensel_area_m2(),
        )
    };
    let (fine, _, fine_pressure) = read(3.2, 0.0);
    let (coarse, _, coarse_pressure) = read(0.8, 0.0);
    assert!((fine - load_n).abs() < 1e-12 && (coarse - load_n).abs() < 1e-12);
    assert!((fine_pressure / coarse_pressure - 4.0).abs() < 0.05);
    // A sensitivity between the two averages: the fine sensel reads it, the coarse one not.
    let between = (fine_pressure * coarse_pressure).sqrt();
    let (fine, fine_lost, _) = read(3.2, between);
    let (coarse, coarse_lost, _) = read(0.8, between);
    assert!((fine - load_n).abs() < 1e-12 && fine_lost == 0.0);
    assert!(coarse == 0.0 && (coarse_lost - load_n).abs() < 1e-12);
}

#[test]
fn a_film_sensitivity_lowers_the_reading_of_a_drop_not_its_force() {
    // The coarse drop of scenarios/loop/ read every step by an ideal film and by one whose
    // sensels read nothing below half the peak sensel pressure: the same impact, a lower
    // reading.
    let dir = scratch_dir("film-sensitivity");
    let read = |sensitivity: f64| {
        let o = coarse_drop_with_film(
            &format!("sensitivity_pa = {sensitivity}"),
            &dir.join(sensitivity.to_string()),
        );
        let get = |k: &str| o[k].as_f64().unwrap();
        (
            get("impact_force_sensor_n"),
            get("impact_force_peak_n"),
            get("sensor_peak_stress_pa"),
        )
    };
    let ideal = read(0.0);
    let dull = read(0.5 * ideal.2);
    assert_eq!(ideal.1, dull.1, "the pot lands the same way");
    assert!(
        dull.0 < 0.97 * ideal.0 && dull.0 > 0.0,
        "reading {dull:?} vs {ideal:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The force a body of `mass` puts on the film when it hits at `speed`, pressed for
/// `contact` seconds (a half-sine carrying the momentum change and the weight over it),
/// flies up at `restitution` times the speed and rests on the film from its return on; one
/// value per step of `dt` over `duration`.
fn drop_history(
    mass: f64,
    speed: f64,
    restitution: f64,
    contact: f64,
    dt: f64,
    duration: f64,
) -> Vec<f64> {
    let g = 9.81;
    let start = 0.013;
    let impulse = mass * speed * (1.0 + restitution) + mass * g * contact;
    let peak = impulse * PI / (2.0 * contact);
    let back = start + contact + 2.0 * restitution * speed / g;
    (0..(duration / dt) as usize)
        .map(|k| {
            let t = k as f64 * dt;
            let u = (t - start) / contact;
            if (0.0..1.0).contains(&u) {
                peak * (PI * u).sin()
            } else if t >= back {
                mass * g
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn no_sampled_reading_exceeds_what_the_body_s_momentum_allows() {
    // The study's pot from 350 mm: 15 g at 2.62 m/s, read at 100 frames per second.
    let (mass, speed, rate, dt) = (0.015, (2.0 * 9.81 * 0.35f64).sqrt(), 100.0, 1e-5);
    for restitution in [0.0, 0.3, 0.6, 1.0] {
        let ceiling = sampled_reading_ceiling_n(rate, mass, speed, restitution, 9.81);
        for contact in [0.0005, 0.002, 0.005, 0.010] {
            let history = drop_history(mass, speed, restitution, contact, dt, 0.6);
            let (mean, _, _) = scan_reading_over_phases(&history, dt, rate);
            let true_peak = history.iter().copied().fold(0.0, f64::max);
            println!(
                "e {restitution}, contact {:.1} ms: true peak {true_peak:.2} N, reading {mean:.3} N, ceiling {ceiling:.3} N",
                contact * 1e3
            );
            assert!(
                mean <= ceiling,
                "e {restitution}, contact {contact} s: {mean} N above {ceiling} N"
            );
            // A short impact is seen by one frame at most: the ceiling is then nearly what
            // the film reads, whatever the true peak (16 times the reading at 0.5 ms).
            if contact <= 0.002 {
                let momentum_reading = rate * mass * speed * (1.0 + restitution);
                assert!(
                    mean >= 0.97 * momentum_reading,
                    "e {restitution}, contact {contact} s: {mean} N against {momentum_reading} N"
                );
            }
        }
    }
    // The study's pot would need a restitution of 1 to read its 7.87 N; at the measured
    // 0.36 the ceiling is 5.64 N.
    let at_measured = sampled_reading_ceiling_n(rate, mass, speed, 0.36, 9.81);
    assert!((at_measured - 5.64).abs() < 0.01, "{at_measured}");
}
