//! Pictures and tables of a pressure-film record: the pressure map of a frame as an SVG
//! image (one rectangle per sensel, a colour bar and axes in mm, like the study's
//! Figure 10), the force–time plot of the applied force against the recorded frames, and
//! a CSV of the frames. Every file is written atomically.

use super::film::{Frame, FrameSampling, PressureFilm};
use super::sensels::PressureMap;
use crate::io::plot::{line_plot, Curve};
use crate::io::write_atomic;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Most points of the applied-force curve drawn; longer series are reduced to the lowest
/// and highest value of each bucket, so a short impact keeps its peak.
const MAX_PLOTTED_POINTS: usize = 4000;

/// Writes `map` as an SVG image: one `<rect class="sensel">` per sensel (zero-pressure
/// sensels included, in the lowest colour), a jet colour bar from 0 to `scale_max_pa`
/// (the map's peak when `None`), and axes in mm.
pub fn write_pressure_map_svg(
    path: &Path,
    map: &PressureMap,
    title: &str,
    scale_max_pa: Option<f64>,
) -> Result<(), String> {
    write_atomic(path, pressure_map_svg(map, title, scale_max_pa).as_bytes())
}

/// The SVG text of [`write_pressure_map_svg`].
pub fn pressure_map_svg(map: &PressureMap, title: &str, scale_max_pa: Option<f64>) -> String {
    let grid = map.grid;
    let n = grid.sensels_per_side;
    let scale_max = scale_max_pa
        .filter(|p| p.is_finite() && *p > 0.0)
        .unwrap_or_else(|| map.peak_pressure_pa())
        .max(f64::MIN_POSITIVE);
    let (left, top, plot_px) = (80.0, 50.0, 480.0);
    let cell_px = plot_px / n as f64;
    let (bar_left, bar_width) = (left + plot_px + 40.0, 22.0);
    let (width, height) = (bar_left + bar_width + 90.0, top + plot_px + 70.0);

    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif">"#
    );
    let _ = writeln!(
        svg,
        r#"<rect class="background" x="0" y="0" width="{width}" height="{height}" fill="white"/>"#
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="30" font-size="18" text-anchor="middle">{}</text>"#,
        left + 0.5 * plot_px,
        xml_escape(title)
    );
    for iy in 0..n {
        for ix in 0..n {
            let pressure = map.pressure(ix, iy);
            // Row 0 is the lowest y: drawn at the bottom.
            let x = left + ix as f64 * cell_px;
            let y = top + (n - 1 - iy) as f64 * cell_px;
            let _ = writeln!(
                svg,
                r#"<rect class="sensel" x="{x:.3}" y="{y:.3}" width="{w:.3}" height="{w:.3}" fill="{}"><title>{:.4} kPa</title></rect>"#,
                jet(pressure / scale_max),
                pressure / 1e3,
                w = cell_px + 0.05,
            );
        }
    }
    let _ = writeln!(
        svg,
        r#"<rect class="frame" x="{left}" y="{top}" width="{plot_px}" height="{plot_px}" fill="none" stroke="black"/>"#
    );
    write_axes(&mut svg, map, left, top, plot_px);
    write_colour_bar(&mut svg, scale_max, bar_left, bar_width, top, plot_px);
    svg.push_str("</svg>\n");
    svg
}

fn write_axes(svg: &mut String, map: &PressureMap, left: f64, top: f64, plot_px: f64) {
    let grid = map.grid;
    let side_mm = grid.side_m() * 1e3;
    let (x0_mm, y0_mm) = (grid.x_min_m * 1e3, grid.y_min_m * 1e3);
    let step_mm = nice_step(side_mm / 5.0);
    let px_per_mm = plot_px / side_mm;
    let bottom = top + plot_px;
    let mut tick = (x0_mm / step_mm).ceil() * step_mm;
    while tick <= x0_mm + side_mm + 1e-9 {
        let x = left + (tick - x0_mm) * px_per_mm;
        let _ = writeln!(
            svg,
            r#"<line x1="{x:.2}" y1="{bottom}" x2="{x:.2}" y2="{}" stroke="black"/><text x="{x:.2}" y="{}" font-size="12" text-anchor="middle">{}</text>"#,
            bottom + 5.0,
            bottom + 19.0,
            tick_label(tick)
        );
        tick += step_mm;
    }
    let mut tick = (y0_mm / step_mm).ceil() * step_mm;
    while tick <= y0_mm + side_mm + 1e-9 {
        let y = bottom - (tick - y0_mm) * px_per_mm;
        let _ = writeln!(
            svg,
            r#"<line x1="{}" y1="{y:.2}" x2="{left}" y2="{y:.2}" stroke="black"/><text x="{}" y="{:.2}" font-size="12" text-anchor="end">{}</text>"#,
            left - 5.0,
            left - 8.0,
            y + 4.0,
            tick_label(tick)
        );
        tick += step_mm;
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="14" text-anchor="middle">x (mm)</text>"#,
        left + 0.5 * plot_px,
        bottom + 42.0
    );
    let _ = writeln!(
        svg,
        r#"<text x="24" y="{0}" font-size="14" text-anchor="middle" transform="rotate(-90 24 {0})">y (mm)</text>"#,
        top + 0.5 * plot_px
    );
}

fn write_colour_bar(
    svg: &mut String,
    scale_max_pa: f64,
    bar_left: f64,
    bar_width: f64,
    top: f64,
    plot_px: f64,
) {
    const STEPS: usize = 64;
    let step_px = plot_px / STEPS as f64;
    for k in 0..STEPS {
        let y = top + plot_px - (k + 1) as f64 * step_px;
        let _ = writeln!(
            svg,
            r#"<rect class="colour-bar" x="{bar_left}" y="{y:.3}" width="{bar_width}" height="{:.3}" fill="{}"/>"#,
            step_px + 0.05,
            jet((k as f64 + 0.5) / STEPS as f64)
        );
    }
    let _ = writeln!(
        svg,
        r#"<rect x="{bar_left}" y="{top}" width="{bar_width}" height="{plot_px}" fill="none" stroke="black"/>"#
    );
    let scale_kpa = scale_max_pa / 1e3;
    let step_kpa = nice_step(scale_kpa / 5.0);
    let mut tick = 0.0;
    while tick <= scale_kpa * (1.0 + 1e-9) {
        let y = top + plot_px - tick / scale_kpa * plot_px;
        let _ = writeln!(
            svg,
            r#"<line x1="{0}" y1="{y:.2}" x2="{1}" y2="{y:.2}" stroke="black"/><text x="{2}" y="{3:.2}" font-size="12">{4}</text>"#,
            bar_left + bar_width,
            bar_left + bar_width + 5.0,
            bar_left + bar_width + 8.0,
            y + 4.0,
            tick_label(tick)
        );
        tick += step_kpa;
    }
    // The top of the scale is labelled too unless a tick already sits next to it.
    let last_tick = tick - step_kpa;
    if scale_kpa - last_tick > 0.3 * step_kpa {
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}" font-size="12">{}</text>"#,
            bar_left + bar_width + 8.0,
            top + 4.0,
            crate::io::numbers::significant(scale_kpa, 4)
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" font-size="14" text-anchor="middle">kPa</text>"#,
        bar_left + 0.5 * bar_width,
        top - 10.0
    );
}

/// 1, 2 or 5 × a power of ten, the nearest at or above `rough`.
fn nice_step(rough: f64) -> f64 {
    if !(rough.is_finite() && rough > 0.0) {
        return 1.0;
    }
    let power = 10f64.powf(rough.log10().floor());
    let mantissa = rough / power;
    let nice = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .find(|&m| m >= mantissa * (1.0 - 1e-9))
        .unwrap_or(10.0);
    nice * power
}

fn tick_label(value: f64) -> String {
    let rounded = (value * 1e6).round() / 1e6;
    let text = format!("{rounded}");
    if text == "-0" {
        "0".into()
    } else {
        text
    }
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The jet colour map (dark blue → blue → cyan → yellow → red → dark red) at `level` in
/// [0, 1], the palette of the film's acquisition software.
pub fn jet(level: f64) -> String {
    const STOPS: [(f64, [f64; 3]); 6] = [
        (0.0, [0.0, 0.0, 143.0]),
        (0.125, [0.0, 0.0, 255.0]),
        (0.375, [0.0, 255.0, 255.0]),
        (0.625, [255.0, 255.0, 0.0]),
        (0.875, [255.0, 0.0, 0.0]),
        (1.0, [128.0, 0.0, 0.0]),
    ];
    let level = if level.is_finite() {
        level.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let upper = STOPS
        .iter()
        .position(|&(at, _)| at >= level)
        .unwrap_or(STOPS.len() - 1)
        .max(1);
    let (a, ca) = STOPS[upper - 1];
    let (b, cb) = STOPS[upper];
    let w = (level - a) / (b - a);
    let channel = |k: usize| (ca[k] + w * (cb[k] - ca[k])).round() as u8;
    format!("#{:02x}{:02x}{:02x}", channel(0), channel(1), channel(2))
}

/// Writes the force–time plot: the applied total force at every step against the
/// recorded frame forces (scan frames joined point to point, exposures held over their
/// period), time in ms.
pub fn write_force_time_svg(path: &Path, film: &PressureFilm, title: &str) -> Result<(), String> {
    let applied: Vec<(f64, f64)> = reduce_for_plot(film.true_force_series())
        .into_iter()
        .map(|(t, f)| (t * 1e3, f))
        .collect();
    let frames = film.frames();
    let recorded: Vec<(f64, f64)> = match (film.config().sampling, film.config().frame_period_s()) {
        (FrameSampling::Exposure, Some(period)) => frames
            .iter()
            .flat_map(|f| {
                let (start, end) = (f.time_s - 0.5 * period, f.time_s + 0.5 * period);
                [(start * 1e3, f.total_force_n), (end * 1e3, f.total_force_n)]
            })
            .collect(),
        _ => reduce_for_plot(
            &frames
                .iter()
                .map(|f| (f.time_s, f.total_force_n))
                .collect::<Vec<_>>(),
        )
        .into_iter()
        .map(|(t, f)| (t * 1e3, f))
        .collect(),
    };
    let curves = [
        Curve {
            label: "applied (true)",
            points: applied,
        },
        Curve {
            label: "recorded frames",
            points: recorded,
        },
    ];
    line_plot(path, title, "time (ms)", "total force (N)", &curves, false)
}

/// Keeps at most [`MAX_PLOTTED_POINTS`] points: the lowest and highest of each bucket, in
/// time order.
fn reduce_for_plot(series: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if series.len() <= MAX_PLOTTED_POINTS {
        return series.to_vec();
    }
    let bucket = series.len().div_ceil(MAX_PLOTTED_POINTS / 2);
    let mut kept = Vec::with_capacity(MAX_PLOTTED_POINTS);
    for chunk in series.chunks(bucket) {
        let lowest = chunk
            .iter()
            .enumerate()
            .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(k, _)| k);
        let highest = chunk
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(k, _)| k);
        if let (Some(lo), Some(hi)) = (lowest, highest) {
            let (first, second) = (lo.min(hi), lo.max(hi));
            kept.push(chunk[first]);
            if second != first {
                kept.push(chunk[second]);
            }
        }
    }
    kept
}

/// The CSV text of the frames: `frame,time_s,total_force_n,contact_area_m2,peak_stress_pa`.
pub fn frames_csv(frames: &[Frame]) -> String {
    let mut csv = String::from("frame,time_s,total_force_n,contact_area_m2,peak_stress_pa\n");
    for f in frames {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{:e},{:e}",
            f.index, f.time_s, f.total_force_n, f.contact_area_m2, f.peak_stress_pa
        );
    }
    csv
}

/// Writes [`frames_csv`] to `path`.
pub fn write_frames_csv(path: &Path, frames: &[Frame]) -> Result<(), String> {
    write_atomic(path, frames_csv(frames).as_bytes())
}

/// Writes `{stem}_peak_map.svg` (if a frame was recorded), `{stem}_force.svg` and
/// `{stem}_frames.csv` into `dir`, and returns the paths written.
pub fn write_film_outputs(
    film: &PressureFilm,
    dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    if let Some(map) = film.peak_map() {
        let path = dir.join(format!("{stem}_peak_map.svg"));
        let title = format!(
            "{stem}: pressure at the peak frame, t = {:.2} ms",
            map.time_s * 1e3
        );
        write_pressure_map_svg(&path, map, &title, None)?;
        written.push(path);
    }
    let path = dir.join(format!("{stem}_force.svg"));
    write_force_time_svg(&path, film, &format!("{stem}: total force on the film"))?;
    written.push(path);
    let path = dir.join(format!("{stem}_frames.csv"));
    write_frames_csv(&path, film.frames())?;
    written.push(path);
    Ok(written)
}
