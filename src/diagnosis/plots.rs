//! The pictures of a comparison (plotters' SVG backend, the project's axes and colours):
//! points with error bars in both directions, optionally joined, optionally with the 1:1
//! diagonal or horizontal guide lines (z = ±2), and the ledger's error against revision.

use crate::io::plot::{framed_chart, legend_position, value_range, Axis, Frame, CURVE_COLOURS};
use plotters::prelude::*;
use std::path::Path;

/// One point: x, y and their error bars (half-widths, 0 for none).
#[derive(Debug, Clone, Copy)]
pub struct Marked {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Half-width of the x bar.
    pub x_err: f64,
    /// Half-height of the y bar.
    pub y_err: f64,
}

/// A series of points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// The points (joined in this order when `joined`).
    pub points: Vec<Marked>,
    /// Join the points by a line.
    pub joined: bool,
}

/// What else a plot draws.
#[derive(Debug, Clone, Default)]
pub struct Guides {
    /// The y = x diagonal.
    pub diagonal: bool,
    /// Horizontal dashed lines at these y.
    pub levels: Vec<f64>,
    /// Named x ticks in place of the numbered ones (a true/false condition drawn at 0 and
    /// 1 as "false" and "true"); none: numbered.
    pub x_names: Vec<(f64, String)>,
}

/// Writes an SVG plot of `series` to `path` (atomically).
pub fn points_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    guides: &Guides,
) -> Result<(), String> {
    let fail = |e: String| format!("{}: plot failed: {e}", path.display());
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1) = value_range(all().flat_map(|p| [p.x - p.x_err, p.x + p.x_err]));
    let (mut y0, mut y1) = value_range(
        all()
            .flat_map(|p| [p.y - p.y_err, p.y + p.y_err])
            .chain(guides.levels.iter().copied()),
    );
    if guides.diagonal {
        let (lo, hi) = (x0.min(y0), x1.max(y1));
        (x0, x1, y0, y1) = (lo, hi, lo, hi);
    }
    let (xp, yp) = (0.06 * (x1 - x0).max(1e-12), 0.08 * (y1 - y0).max(1e-12));
    let mut x_axis = Axis::linear(x0 - xp, x1 + xp, 10);
    if !guides.x_names.is_empty() {
        // Named cases: one tick each, and no grid between them (nothing lies there).
        x_axis.ticks = guides.x_names.iter().map(|n| n.0).collect();
        x_axis.labels = guides.x_names.iter().map(|n| n.1.clone()).collect();
        x_axis.minor.clear();
    }
    let y_axis = Axis::linear(y0 - yp, y1 + yp, 10);
    let cap = 0.01 * (x1 - x0 + 2.0 * xp);
    let cap_y = 0.01 * (y1 - y0 + 2.0 * yp);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let frame = Frame::lines(title, x_label, y_label);
        let mut chart = framed_chart(&root, &frame, &x_axis, &y_axis).map_err(&fail)?;
        let grey = RGBColor(120, 120, 120);
        if guides.diagonal {
            let (lo, hi) = (x0 - xp, x1 + xp);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(lo, lo), (hi, hi)],
                    grey.stroke_width(1),
                )))
                .map_err(|e| fail(e.to_string()))?;
        }
        for &level in &guides.levels {
            let mut dashes = Vec::new();
            let (lo, hi) = (x0 - xp, x1 + xp);
            let step = (hi - lo) / 60.0;
            let mut x = lo;
            while x < hi {
                dashes.push(PathElement::new(
                    vec![(x, level), ((x + 0.5 * step).min(hi), level)],
                    grey.stroke_width(1),
                ));
                x += step;
            }
            chart.draw_series(dashes).map_err(|e| fail(e.to_string()))?;
        }
        for (k, s) in series.iter().enumerate() {
            let colour = CURVE_COLOURS[k % CURVE_COLOURS.len()];
            let centres: Vec<(f64, f64)> = s.points.iter().map(|p| (p.x, p.y)).collect();
            if s.joined {
                chart
                    .draw_series(LineSeries::new(centres.clone(), colour.stroke_width(2)))
                    .map_err(|e| fail(e.to_string()))?;
            }
            chart
                .draw_series(centres.iter().map(|&c| Circle::new(c, 4, colour.filled())))
                .map_err(|e| fail(e.to_string()))?
                .label(s.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, colour.filled()));
            let mut bars = Vec::new();
            for p in &s.points {
                if p.y_err > 0.0 {
                    let (lo, hi) = (p.y - p.y_err, p.y + p.y_err);
                    bars.push(vec![(p.x, lo), (p.x, hi)]);
                    bars.push(vec![(p.x - cap, lo), (p.x + cap, lo)]);
                    bars.push(vec![(p.x - cap, hi), (p.x + cap, hi)]);
                }
                if p.x_err > 0.0 {
                    let (lo, hi) = (p.x - p.x_err, p.x + p.x_err);
                    bars.push(vec![(lo, p.y), (hi, p.y)]);
                    bars.push(vec![(lo, p.y - cap_y), (lo, p.y + cap_y)]);
                    bars.push(vec![(hi, p.y - cap_y), (hi, p.y + cap_y)]);
                }
            }
            chart
                .draw_series(
                    bars.into_iter()
                        .map(|b| PathElement::new(b, colour.stroke_width(1))),
                )
                .map_err(|e| fail(e.to_string()))?;
        }
        // The legend goes where it hides the fewest marks: a joined series is its line, an
        // unjoined one each point and the ends of its bars on their own.
        let mut shown: Vec<Vec<(f64, f64)>> = Vec::new();
        for s in series {
            if s.joined {
                shown.push(s.points.iter().map(|p| (p.x, p.y)).collect());
            }
            for p in &s.points {
                for mark in [
                    (p.x, p.y),
                    (p.x, p.y - p.y_err),
                    (p.x, p.y + p.y_err),
                    (p.x - p.x_err, p.y),
                    (p.x + p.x_err, p.y),
                ] {
                    shown.push(vec![mark]);
                }
            }
        }
        let labels: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
        let area = chart.plotting_area().dim_in_pixel();
        chart
            .configure_series_labels()
            .position(legend_position(
                shown.iter().map(Vec::as_slice),
                &labels,
                x_axis.range,
                y_axis.range,
                area,
            ))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::io::write_atomic(path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_points_bars_diagonal_and_levels() {
        let dir = std::env::temp_dir().join(format!("dibble-points-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.svg");
        let series = [Series {
            label: "impact force".into(),
            points: vec![
                Marked {
                    x: 4.4,
                    y: 2.5,
                    x_err: 0.2,
                    y_err: 0.1,
                },
                Marked {
                    x: 7.9,
                    y: 6.2,
                    x_err: 0.4,
                    y_err: 0.0,
                },
            ],
            joined: false,
        }];
        let guides = Guides {
            diagonal: true,
            levels: vec![2.0, -2.0],
            x_names: Vec::new(),
        };
        points_plot(&path, "t", "measured", "predicted", &series, &guides).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("impact force") && svg.matches("<circle").count() >= 2);
        // A true/false condition: its two cases named, no decimal ticks between them.
        let cases = [Series {
            label: "matrix loss".into(),
            points: [(0.0, 13.9), (1.0, 14.9)]
                .map(|(x, y)| Marked {
                    x,
                    y,
                    x_err: 0.0,
                    y_err: 1.0,
                })
                .to_vec(),
            joined: false,
        }];
        let named = Guides {
            x_names: vec![(0.0, "false".into()), (1.0, "true".into())],
            ..Guides::default()
        };
        points_plot(&path, "t", "enters", "loss", &cases, &named).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let label = |text: &str| svg.contains(&format!(">\n{text}\n</text>"));
        assert!(label("false") && label("true"), "{svg}");
        assert!(!label("0.2"), "no decimal tick between the cases");
        std::fs::remove_dir_all(&dir).ok();
    }
}
