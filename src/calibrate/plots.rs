//! SVG plots of the calibration report (plotters' SVG backend): predicted against actual
//! responses, response-surface contour maps over two factors, and the direct optimiser's
//! objective per run.

use crate::io::plot::{
    colour_bar_px, colour_scale, draw_colour_bar, framed_chart, value_range, Axis, Frame,
};
use plotters::prelude::*;
use std::path::Path;

fn fail(path: &Path) -> impl Fn(String) -> String + '_ {
    move |e| format!("{}: plot failed: {e}", path.display())
}

/// Predicted (y) against actual (x) with the line y = x.
pub fn predicted_vs_actual(
    path: &Path,
    title: &str,
    actual: &[f64],
    predicted: &[f64],
) -> Result<(), String> {
    let f = fail(path);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (620, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| f(e.to_string()))?;
        let (lo, hi) = value_range(actual.iter().chain(predicted).copied());
        let pad = 0.06 * (hi - lo);
        let (lo, hi) = (lo - pad, hi + pad);
        let axis = Axis::linear(lo, hi, 8);
        let frame = Frame {
            margin: 14,
            ..Frame::lines(title, "actual (DEM)", "predicted (response surface)")
        };
        let mut chart = framed_chart(&root, &frame, &axis, &axis).map_err(&f)?;
        chart
            .draw_series(LineSeries::new(
                vec![(lo, lo), (hi, hi)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| f(e.to_string()))?;
        chart
            .draw_series(
                actual
                    .iter()
                    .zip(predicted)
                    .map(|(&a, &p)| Circle::new((a, p), 4, BLUE.filled())),
            )
            .map_err(|e| f(e.to_string()))?;
        root.present().map_err(|e| f(e.to_string()))?;
    }
    crate::io::write_atomic(path, svg.as_bytes())
}

/// Segments of the level-`level` line of `grid` (values at nodes (x_i, y_j)), by marching
/// squares.
fn contour_segments(xs: &[f64], ys: &[f64], grid: &[Vec<f64>], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    let cross = |p: (f64, f64, f64), q: (f64, f64, f64)| -> Option<(f64, f64)> {
        let (a, b) = (p.2 - level, q.2 - level);
        if (a < 0.0) == (b < 0.0) || a == b {
            return None;
        }
        let t = a / (a - b);
        Some((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)))
    };
    for i in 0..xs.len() - 1 {
        for j in 0..ys.len() - 1 {
            let c = [
                (xs[i], ys[j], grid[i][j]),
                (xs[i + 1], ys[j], grid[i + 1][j]),
                (xs[i + 1], ys[j + 1], grid[i + 1][j + 1]),
                (xs[i], ys[j + 1], grid[i][j + 1]),
            ];
            let hits: Vec<(f64, f64)> =
                (0..4).filter_map(|e| cross(c[e], c[(e + 1) % 4])).collect();
            match hits.len() {
                2 => out.push([hits[0], hits[1]]),
                4 => {
                    out.push([hits[0], hits[1]]);
                    out.push([hits[2], hits[3]]);
                }
                _ => {}
            }
        }
    }
    out
}

/// What a contour map shows.
pub struct ContourPlot<'a> {
    /// Title.
    pub title: &'a str,
    /// Axis labels.
    pub x_label: &'a str,
    /// Axis labels.
    pub y_label: &'a str,
    /// Axis ranges (actual units).
    pub x_range: (f64, f64),
    /// Axis ranges (actual units).
    pub y_range: (f64, f64),
    /// The level drawn thick (the target), if any.
    pub target: Option<f64>,
    /// Design points (actual units).
    pub points: Vec<(f64, f64)>,
    /// The optimum (actual units), if any.
    pub optimum: Option<(f64, f64)>,
}

/// A filled contour map of `value(x, y)` with ten level lines, the target line, the design
/// points and the optimum.
pub fn contour(
    path: &Path,
    plot: &ContourPlot<'_>,
    value: &dyn Fn(f64, f64) -> f64,
) -> Result<(), String> {
    let f = fail(path);
    let n = 41;
    let (x0, x1) = plot.x_range;
    let (y0, y1) = plot.y_range;
    let xs: Vec<f64> = (0..n)
        .map(|i| x0 + (x1 - x0) * i as f64 / (n - 1) as f64)
        .collect();
    let ys: Vec<f64> = (0..n)
        .map(|j| y0 + (y1 - y0) * j as f64 / (n - 1) as f64)
        .collect();
    let grid: Vec<Vec<f64>> = xs
        .iter()
        .map(|&x| ys.iter().map(|&y| value(x, y)).collect())
        .collect();
    let (lo, hi) = value_range(grid.iter().flatten().copied());
    let (x_axis, y_axis) = (Axis::linear(x0, x1, 8), Axis::linear(y0, y1, 8));
    let bar_axis = Axis::linear(lo, hi, 6);
    let bar_px = colour_bar_px(&bar_axis);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (660 + bar_px, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| f(e.to_string()))?;
        let (main, bar) = root.split_horizontally(660);
        let frame = Frame::map(plot.title, plot.x_label, plot.y_label);
        let mut chart = framed_chart(&main, &frame, &x_axis, &y_axis).map_err(&f)?;
        let (dx, dy) = ((x1 - x0) / (n - 1) as f64, (y1 - y0) / (n - 1) as f64);
        let mut cells = Vec::new();
        for (i, &x) in xs.iter().enumerate() {
            for (j, &y) in ys.iter().enumerate() {
                let t = (grid[i][j] - lo) / (hi - lo);
                let (cx0, cx1) = ((x - 0.5 * dx).max(x0), (x + 0.5 * dx).min(x1));
                let (cy0, cy1) = ((y - 0.5 * dy).max(y0), (y + 0.5 * dy).min(y1));
                cells.push(Rectangle::new(
                    [(cx0, cy0), (cx1, cy1)],
                    colour_scale(t).filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| f(e.to_string()))?;
        for k in 1..10 {
            let level = lo + (hi - lo) * k as f64 / 10.0;
            let lines = contour_segments(&xs, &ys, &grid, level);
            chart
                .draw_series(
                    lines
                        .into_iter()
                        .map(|s| PathElement::new(s.to_vec(), WHITE.mix(0.7).stroke_width(1))),
                )
                .map_err(|e| f(e.to_string()))?;
        }
        if let Some(target) = plot.target {
            let lines = contour_segments(&xs, &ys, &grid, target);
            chart
                .draw_series(
                    lines
                        .into_iter()
                        .map(|s| PathElement::new(s.to_vec(), RED.stroke_width(3))),
                )
                .map_err(|e| f(e.to_string()))?;
        }
        chart
            .draw_series(
                plot.points
                    .iter()
                    .map(|&p| Circle::new(p, 4, BLACK.filled())),
            )
            .map_err(|e| f(e.to_string()))?;
        if let Some(p) = plot.optimum {
            chart
                .draw_series(std::iter::once(Cross::new(p, 9, RED.stroke_width(3))))
                .map_err(|e| f(e.to_string()))?;
        }
        draw_colour_bar(&bar, &bar_axis, lo, hi, plot.target).map_err(&f)?;
        root.present().map_err(|e| f(e.to_string()))?;
    }
    crate::io::write_atomic(path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_of_a_plane_is_a_straight_line() {
        let xs: Vec<f64> = (0..5).map(|i| i as f64).collect();
        let ys = xs.clone();
        let grid: Vec<Vec<f64>> = xs
            .iter()
            .map(|&x| ys.iter().map(|&y| x + y).collect())
            .collect();
        let segments = contour_segments(&xs, &ys, &grid, 3.5);
        assert!(!segments.is_empty());
        for s in segments {
            for (x, y) in s {
                assert!((x + y - 3.5).abs() < 1e-12);
            }
        }
    }
}
