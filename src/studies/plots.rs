//! SVG plots of a study (plotters' SVG backend, the project's shared axes and colours): a
//! response against a numeric factor, one line per value of another factor, each point the
//! mean with error bars of ± one standard deviation; and a heat map of the mean over two
//! factors, one cell per pair of their values, the mean written in each cell.

use super::tables::Stats;
use crate::io::numbers::significant;
use crate::io::plot::{
    colour_bar_px, colour_scale, draw_colour_bar, framed_chart, legend_position, value_range, Axis,
    Frame, CURVE_COLOURS, TICK_FONT_PX,
};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One line of a response plot: its legend label (empty: no legend) and, per x value, the
/// statistics of the response there.
#[derive(Debug, Clone)]
pub struct StatsCurve {
    /// Legend label.
    pub label: String,
    /// (x, statistics), ascending in x.
    pub points: Vec<(f64, Stats)>,
}

/// Lines of means with ± SD error bars.
pub fn response_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[StatsCurve],
) -> Result<(), String> {
    let fail = |e: String| format!("{}: plot failed: {e}", path.display());
    let xs = curves.iter().flat_map(|c| c.points.iter().map(|p| p.0));
    let (x0, x1) = value_range(xs);
    let ys = curves.iter().flat_map(|c| {
        c.points.iter().flat_map(|(_, s)| {
            let sd = s.sd.unwrap_or(0.0);
            [s.mean - sd, s.mean + sd]
        })
    });
    let (y0, y1) = value_range(ys);
    // Padding keeps the end points' error bars and markers off the frame.
    let (x_pad, y_pad) = (0.05 * (x1 - x0), 0.08 * (y1 - y0));
    let x_axis = Axis::linear(x0 - x_pad, x1 + x_pad, 10);
    let y_axis = Axis::linear(y0 - y_pad, y1 + y_pad, 10);
    let cap = 0.012 * (x1 - x0 + 2.0 * x_pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let frame = Frame::lines(title, x_label, y_label);
        let mut chart = framed_chart(&root, &frame, &x_axis, &y_axis).map_err(&fail)?;
        for (k, c) in curves.iter().enumerate() {
            let colour = CURVE_COLOURS[k % CURVE_COLOURS.len()];
            let means: Vec<(f64, f64)> = c.points.iter().map(|(x, s)| (*x, s.mean)).collect();
            let series = chart
                .draw_series(LineSeries::new(means.clone(), colour.stroke_width(2)))
                .map_err(|e| fail(e.to_string()))?;
            if !c.label.is_empty() {
                series.label(c.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            }
            chart
                .draw_series(means.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| fail(e.to_string()))?;
            let bars = c
                .points
                .iter()
                .filter_map(|(x, s)| s.sd.map(|sd| (*x, s.mean - sd, s.mean + sd)));
            let mut segments = Vec::new();
            for (x, lo, hi) in bars {
                segments.push(vec![(x, lo), (x, hi)]);
                segments.push(vec![(x - cap, lo), (x + cap, lo)]);
                segments.push(vec![(x - cap, hi), (x + cap, hi)]);
            }
            chart
                .draw_series(
                    segments
                        .into_iter()
                        .map(|s| PathElement::new(s, colour.stroke_width(1))),
                )
                .map_err(|e| fail(e.to_string()))?;
        }
        if curves.iter().any(|c| !c.label.is_empty()) {
            let means: Vec<Vec<(f64, f64)>> = curves
                .iter()
                .map(|c| c.points.iter().map(|(x, s)| (*x, s.mean)).collect())
                .collect();
            let labels: Vec<&str> = curves.iter().map(|c| c.label.as_str()).collect();
            let area = chart.plotting_area().dim_in_pixel();
            chart
                .configure_series_labels()
                .position(legend_position(
                    means.iter().map(Vec::as_slice),
                    &labels,
                    x_axis.range,
                    y_axis.range,
                    area,
                ))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| fail(e.to_string()))?;
        }
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::io::write_atomic(path, svg.as_bytes())
}

/// What a heat map shows.
#[derive(Debug, Clone)]
pub struct HeatMap<'a> {
    /// Title.
    pub title: &'a str,
    /// Axis titles.
    pub x_label: &'a str,
    /// Axis titles.
    pub y_label: &'a str,
    /// The x factor's values, left to right.
    pub x_values: Vec<String>,
    /// The y factor's values, bottom to top.
    pub y_values: Vec<String>,
    /// `cells[i][j]`: the mean at x value i and y value j, `None` where no run is.
    pub cells: Vec<Vec<Option<f64>>>,
}

/// A heat map: one coloured cell per pair of values, its mean written in it, and a colour bar.
pub fn heat_map(path: &Path, map: &HeatMap<'_>) -> Result<(), String> {
    let fail = |e: String| format!("{}: plot failed: {e}", path.display());
    let (lo, hi) = value_range(map.cells.iter().flatten().filter_map(|v| *v));
    let x_axis = Axis::categories(map.x_values.clone());
    let y_axis = Axis::categories(map.y_values.clone());
    let bar_axis = Axis::linear(lo, hi, 6);
    let bar_px = colour_bar_px(&bar_axis);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (660 + bar_px, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let (main, bar) = root.split_horizontally(660);
        let frame = Frame::map(map.title, map.x_label, map.y_label);
        let mut chart = framed_chart(&main, &frame, &x_axis, &y_axis).map_err(&fail)?;
        let mut cells = Vec::new();
        let mut labels = Vec::new();
        for (i, column) in map.cells.iter().enumerate() {
            for (j, cell) in column.iter().enumerate() {
                let Some(value) = cell else { continue };
                let t = (value - lo) / (hi - lo);
                let (x, y) = (i as f64, j as f64);
                cells.push(Rectangle::new(
                    [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                    colour_scale(t).filled(),
                ));
                // Dark text on the light end of the scale, light text on the dark end.
                let ink = if t > 0.6 { BLACK } else { WHITE };
                labels.push(Text::new(
                    significant(*value, 3),
                    (x, y),
                    ("sans-serif", TICK_FONT_PX)
                        .into_font()
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| fail(e.to_string()))?;
        chart.draw_series(labels).map_err(|e| fail(e.to_string()))?;
        draw_colour_bar(&bar, &bar_axis, lo, hi, None).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::io::write_atomic(path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("dibble-study-plot-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("plot.svg")
    }

    #[test]
    fn response_lines_draw_bars_and_a_legend() {
        let path = scratch("lines");
        let stats = |mean: f64, sd: f64| Stats {
            mean,
            sd: Some(sd),
            n: 3,
        };
        let curves = [
            StatsCurve {
                label: "e = 0.3".into(),
                points: vec![(0.2, stats(5.0, 0.5)), (0.35, stats(7.0, 0.4))],
            },
            StatsCurve {
                label: "e = 0.4".into(),
                points: vec![(0.2, stats(5.5, 0.2)), (0.35, stats(7.9, 0.1))],
            },
        ];
        response_lines(
            &path,
            "force against height",
            "height (m)",
            "force (N)",
            &curves,
        )
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("e = 0.3") && svg.contains("e = 0.4"), "legend");
        // Two curves × two points × (bar + two caps).
        assert!(svg.matches("<polyline").count() >= 2 + 12, "{svg}");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn heat_map_writes_each_mean_in_its_cell() {
        let path = scratch("heat");
        let map = HeatMap {
            title: "force",
            x_label: "height",
            y_label: "law",
            x_values: vec!["0.2".into(), "0.35".into()],
            y_values: vec!["hertz".into(), "hysteretic".into()],
            cells: vec![vec![Some(5.0), Some(5.5)], vec![Some(7.25), None]],
        };
        heat_map(&path, &map).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let texts: Vec<String> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| t.split_once('>'))
            .map(|(_, body)| {
                body.split("</text>")
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_string()
            })
            .collect();
        for text in ["5", "5.5", "7.25", "hertz", "hysteretic", "0.35"] {
            assert!(
                texts.iter().any(|t| t == text),
                "{text} missing from {texts:?}"
            );
        }
        let _ = std::fs::remove_file(&path);
    }
}
