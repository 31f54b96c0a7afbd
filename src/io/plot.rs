//! SVG line plots of time series (plotters' SVG backend: no fonts or system libraries), and
//! the axes every plot of the project shares: ticks at round values (1, 2 or 5 × a power of
//! ten on linear axes, whole decades on log axes), labelled short ([`super::numbers`]), with
//! label areas sized to the longest label so no label is cut off or run over by the axis
//! title.

use super::numbers::axis_labels;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// Font size of tick labels, px.
pub const TICK_FONT_PX: u32 = 14;
/// Font size of axis titles, px.
pub const TITLE_FONT_PX: u32 = 16;
/// Gap plotters leaves between an axis and its tick labels (twice its 5 px tick), px.
const LABEL_GAP_PX: u32 = 10;

/// The ticks of one plot axis and their labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The range drawn (a log axis is widened to whole decades).
    pub range: (f64, f64),
    /// Labelled ticks, ascending.
    pub ticks: Vec<f64>,
    /// Unlabelled grid lines between the ticks.
    pub minor: Vec<f64>,
    /// The label of each tick.
    pub labels: Vec<String>,
}

/// 1, 2 or 5 × a power of ten: the smallest such step that puts at most `max_ticks` ticks on
/// `[lo, hi]`.
fn nice_step(lo: f64, hi: f64, max_ticks: usize) -> f64 {
    let rough = (hi - lo) / max_ticks.max(2) as f64;
    let mut power = 10f64.powf(rough.log10().floor());
    loop {
        for m in [1.0, 2.0, 5.0] {
            let step = m * power;
            let count = (hi / step).floor() - (lo / step).ceil() + 1.0;
            if count <= max_ticks as f64 {
                return step;
            }
        }
        power *= 10.0;
    }
}

impl Axis {
    /// A linear axis over `[lo, hi]` with at most `max_ticks` labelled ticks.
    pub fn linear(lo: f64, hi: f64, max_ticks: usize) -> Self {
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        let step = nice_step(lo, hi, max_ticks);
        // Tick k sits at k × step: integer multiples keep the noise at one rounding.
        let first = (lo / step - 1e-9).ceil() as i64;
        let last = (hi / step + 1e-9).floor() as i64;
        let ticks: Vec<f64> = (first..=last).map(|k| k as f64 * step).collect();
        let parts = if (step / 10f64.powf(step.log10().floor()) - 2.0).abs() < 1e-9 {
            4
        } else {
            5
        };
        let minor_step = step / parts as f64;
        let minor = ((lo / minor_step).ceil() as i64..=(hi / minor_step).floor() as i64)
            .filter(|k| k % parts != 0)
            .map(|k| k as f64 * minor_step)
            .collect();
        let labels = axis_labels(&ticks, 1e-6 * step);
        Self {
            range: (lo, hi),
            ticks,
            minor,
            labels,
        }
    }

    /// A log axis over `[lo, hi]` (both > 0), widened to whole decades, labelled at decades
    /// (every second or more when there are over `max_ticks` of them).
    pub fn log(lo: f64, hi: f64, max_ticks: usize) -> Self {
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo {
            (lo, hi)
        } else {
            (0.1, 1.0)
        };
        // The tolerance keeps a noisy decade (9.999999999998e-5) from adding one; the bounds
        // keep every decade drawn a finite positive number.
        let mut e0 = ((lo.log10() + 1e-9).floor() as i32).clamp(-307, 307);
        let mut e1 = ((hi.log10() - 1e-9).ceil() as i32).clamp(-307, 308);
        if e1 <= e0 {
            e1 = e0 + 1;
        }
        let stride = ((e1 - e0) as usize).div_ceil(max_ticks.max(2) - 1).max(1) as i32;
        e0 = e0.div_euclid(stride) * stride;
        e1 = (e1 + stride - 1).div_euclid(stride) * stride;
        while e0 < -307 {
            e0 += stride;
        }
        while e1 > 308 {
            e1 -= stride;
        }
        // Parsed from text, so each decade is the double nearest to it.
        let decade = |e: i32| -> f64 { format!("1e{e}").parse().unwrap_or(0.0) };
        let ticks: Vec<f64> = (e0..=e1).step_by(stride as usize).map(decade).collect();
        let minor = if stride == 1 {
            (e0..e1)
                .flat_map(|e| (2..10).map(move |m| m as f64 * decade(e)))
                .collect()
        } else {
            (e0..e1).filter(|e| e % stride != 0).map(decade).collect()
        };
        let labels = axis_labels(&ticks, 0.0);
        Self {
            range: (decade(e0), decade(e1)),
            ticks,
            minor,
            labels,
        }
    }

    /// An axis of categories: `labels[k]` at k = 0, 1, …, each given the unit interval about
    /// it (the rows or columns of a map).
    pub fn categories(labels: Vec<String>) -> Self {
        let n = labels.len().max(1);
        Self {
            range: (-0.5, n as f64 - 0.5),
            ticks: (0..labels.len()).map(|k| k as f64).collect(),
            minor: Vec::new(),
            labels,
        }
    }

    /// The label of the tick nearest to `value` (plotters hands back the tick values).
    pub fn label(&self, value: f64) -> String {
        self.ticks
            .iter()
            .zip(&self.labels)
            .min_by(|a, b| (a.0 - value).abs().total_cmp(&(b.0 - value).abs()))
            .map(|(_, label)| label.clone())
            .unwrap_or_else(|| super::numbers::tick_label(value))
    }

    /// Width of the longest label at `font_px`, px (a generous estimate: an SVG viewer picks
    /// its own font).
    pub fn label_width_px(&self, font_px: u32) -> u32 {
        self.labels
            .iter()
            .map(|l| text_width_px(l, font_px))
            .max()
            .unwrap_or(0)
    }

    /// Width of a y label area holding these tick labels and, with `titled`, an axis title
    /// beside them, px.
    pub fn y_area_px(&self, titled: bool) -> u32 {
        let title = if titled { TITLE_FONT_PX + 10 } else { 0 };
        LABEL_GAP_PX + self.label_width_px(TICK_FONT_PX) + 6 + title
    }

    /// Margin needed beyond the plot's right edge for the half of a centred x label that
    /// sticks out, px.
    pub fn x_overhang_px(&self) -> u32 {
        self.label_width_px(TICK_FONT_PX) / 2 + 6
    }
}

/// A plotters axis with the ticks of an [`Axis`]: `inner` maps values to pixels (linear or
/// log), the ticks and grid lines are the axis's own.
pub struct Ticked<R> {
    inner: R,
    ticks: Vec<f64>,
    minor: Vec<f64>,
}

impl<R: Ranged<ValueType = f64>> Ranged for Ticked<R> {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.inner.range()
    }

    fn axis_pixel_range(&self, limit: (i32, i32)) -> Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

impl Axis {
    /// The axis for plotters' `build_cartesian_2d`, linear.
    pub fn coord(&self) -> Ticked<RangedCoordf64> {
        Ticked {
            inner: (self.range.0..self.range.1).into(),
            ticks: self.ticks.clone(),
            minor: self.minor.clone(),
        }
    }

    /// The axis for plotters' `build_cartesian_2d`, logarithmic.
    pub fn log_coord(&self) -> Ticked<LogCoord<f64>> {
        Ticked {
            inner: (self.range.0..self.range.1).log_scale().into(),
            ticks: self.ticks.clone(),
            minor: self.minor.clone(),
        }
    }
}

/// Estimated width of `text` in a sans-serif font of `font_px`, px: DejaVu Sans's advance
/// widths, rounded up, for the characters labels use.
pub fn text_width_px(text: &str, font_px: u32) -> u32 {
    let em: f64 = text
        .chars()
        .map(|c| match c {
            '0'..='9' | 'e' => 0.64,
            '.' | ',' => 0.32,
            '-' | '−' => 0.42,
            ' ' => 0.32,
            _ => 0.72,
        })
        .sum();
    (em * font_px as f64).ceil() as u32
}

/// The finite range of `values`, widened about a single value so that an axis over it is
/// never empty; (0, 1) when there is no finite value.
pub fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(1.0) {
        let pad = 0.5 * lo.abs().max(1.0);
        return (lo - pad, hi + pad);
    }
    (lo, hi)
}

/// A colour for t ∈ [0, 1] on a blue → green → yellow scale (the colours of maps).
pub fn colour_scale(t: f64) -> RGBColor {
    let stops = [
        (0.0, (68.0, 1.0, 84.0)),
        (0.25, (59.0, 82.0, 139.0)),
        (0.5, (33.0, 145.0, 140.0)),
        (0.75, (94.0, 201.0, 98.0)),
        (1.0, (253.0, 231.0, 37.0)),
    ];
    let t = t.clamp(0.0, 1.0);
    let i = stops
        .windows(2)
        .position(|w| t <= w[1].0)
        .unwrap_or(stops.len() - 2);
    let (t0, a) = stops[i];
    let (t1, b) = stops[i + 1];
    let s = (t - t0) / (t1 - t0);
    let mix = |x: f64, y: f64| (x + s * (y - x)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Width of the colour bar of a map with the labels of `axis`: its labels, 30 px of colour
/// and a right margin, px.
pub fn colour_bar_px(axis: &Axis) -> u32 {
    axis.y_area_px(false) + 30 + 8
}

/// Draws on `area` the colour bar of a map whose colours span `lo` … `hi` (see
/// [`colour_scale`]), labelled by `axis`, with `mark` (a target level) as a red line across.
pub fn draw_colour_bar(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    axis: &Axis,
    lo: f64,
    hi: f64,
    mark: Option<f64>,
) -> Result<(), String> {
    let mut scale = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(54)
        .margin_right(8)
        .y_label_area_size(axis.y_area_px(false))
        .build_cartesian_2d(0.0..1.0, axis.coord())
        .map_err(|e| e.to_string())?;
    scale
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&|v| axis.label(*v))
        .y_label_style(("sans-serif", TICK_FONT_PX))
        .draw()
        .map_err(|e| e.to_string())?;
    let steps = 60;
    scale
        .draw_series((0..steps).map(|s| {
            let a = lo + (hi - lo) * s as f64 / steps as f64;
            let b = lo + (hi - lo) * (s + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                colour_scale((s as f64 + 0.5) / steps as f64).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    if let Some(mark) = mark.filter(|t| *t >= lo && *t <= hi) {
        scale
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, mark), (1.0, mark)],
                RED.stroke_width(3),
            )))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// `name` as part of a file name: ASCII letters, digits, `-` and `_` kept, anything else
/// (dots and slashes of paths, spaces) written `_`.
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The colours of the curves of a plot, in turn.
pub const CURVE_COLOURS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// Where a line plot's legend of `labels` hides the least of its `curves` (drawn over the
/// axis ranges `x` and `y` on a plotting area of `area_px` pixels): of the places on a 5 × 5
/// grid over the area, the four corners first, the one whose box, as large as the legend,
/// holds the fewest points sampled along the curves.
pub fn legend_position<'a>(
    curves: impl IntoIterator<Item = &'a [(f64, f64)]>,
    labels: &[&str],
    x: (f64, f64),
    y: (f64, f64),
    area_px: (u32, u32),
) -> SeriesLabelPosition {
    // Samples per segment, so that a line crossing the box counts, not only its points.
    const SAMPLES: usize = 24;
    const GRID: usize = 5;
    let (area_w, area_h) = (area_px.0.max(1) as f64, area_px.1.max(1) as f64);
    // plotters' legend: a 30 px swatch, 10 px margins, a line of text a label (with slack).
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    let width = ((7.0 * longest + 60.0) / area_w).min(1.0);
    let height = ((18.0 * labels.len() as f64 + 24.0) / area_h).min(1.0);
    let edge = (5.0 / area_w, 5.0 / area_h);
    let lefts: Vec<f64> = (0..GRID)
        .map(|k| edge.0 + (1.0 - width - 2.0 * edge.0) * k as f64 / (GRID - 1) as f64)
        .collect();
    let tops: Vec<f64> = (0..GRID)
        .map(|k| 1.0 - edge.1 - (1.0 - height - 2.0 * edge.1) * k as f64 / (GRID - 1) as f64)
        .collect();
    let last = GRID - 1;
    let corners = [(last, 0), (0, 0), (last, last), (0, last)];
    let places: Vec<(f64, f64)> = corners
        .iter()
        .copied()
        .chain((0..GRID).flat_map(|r| (0..GRID).map(move |c| (c, r))))
        .map(|(c, r)| (lefts[c], tops[r]))
        .collect();
    let unit = |(px, py): (f64, f64)| ((px - x.0) / (x.1 - x.0), (py - y.0) / (y.1 - y.0));
    let mut samples = Vec::new();
    for curve in curves {
        samples.extend(curve.windows(2).flat_map(|w| {
            (0..SAMPLES).map(move |k| {
                let t = k as f64 / SAMPLES as f64;
                (
                    w[0].0 + t * (w[1].0 - w[0].0),
                    w[0].1 + t * (w[1].1 - w[0].1),
                )
            })
        }));
        samples.extend(curve.last().copied());
    }
    let samples: Vec<(f64, f64)> = samples.into_iter().map(unit).collect();
    let covered = |&(left, top): &(f64, f64)| {
        samples
            .iter()
            .filter(|&&(u, v)| u >= left && u <= left + width && v <= top && v >= top - height)
            .count()
    };
    let (left, top) = places
        .iter()
        .min_by_key(|p| covered(p))
        .copied()
        .unwrap_or((lefts[last], tops[0]));
    SeriesLabelPosition::Coordinate(
        (left * area_w).round() as i32,
        ((1.0 - top) * area_h).round() as i32,
    )
}

/// One curve of a plot.
pub struct Curve<'a> {
    /// Legend label.
    pub label: &'a str,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

/// Writes an SVG plot of `curves` to `path` (atomically).
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
    log_y: bool,
) -> Result<(), String> {
    let (x0, x1, y0, y1) = extent(curves, log_y);
    let x_axis = Axis::linear(x0, x1, 10);
    let y_axis = if log_y {
        Axis::log(y0, y1, 12)
    } else {
        let pad = 0.05 * (y1 - y0);
        Axis::linear(y0 - pad, y1 + pad, 10)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 560)).into_drawing_area();
        let fail = |e: String| format!("{}: plot failed: {e}", path.display());
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let colours = CURVE_COLOURS;
        // On a log axis the legend's corner is judged where the points are drawn.
        let shown = |y: f64| {
            if log_y {
                y.max(f64::MIN_POSITIVE).log10()
            } else {
                y
            }
        };
        let drawn: Vec<Vec<(f64, f64)>> = curves
            .iter()
            .map(|c| c.points.iter().map(|&(x, y)| (x, shown(y))).collect())
            .collect();
        let labels: Vec<&str> = curves.iter().map(|c| c.label).collect();
        let y_shown = (shown(y_axis.range.0), shown(y_axis.range.1));
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .margin_right(x_axis.x_overhang_px().max(12))
            .x_label_area_size(x_area_px())
            .y_label_area_size(y_axis.y_area_px(true));
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(x_label)
                    .y_desc(y_label)
                    .x_label_formatter(&|v| x_axis.label(*v))
                    .y_label_formatter(&|v| y_axis.label(*v))
                    .label_style(("sans-serif", TICK_FONT_PX))
                    .axis_desc_style(("sans-serif", TITLE_FONT_PX))
                    .draw()
                    .map_err(|e| fail(e.to_string()))?;
                for (k, c) in curves.iter().enumerate() {
                    let colour = colours[k % colours.len()];
                    let pts: Vec<(f64, f64)> = c
                        .points
                        .iter()
                        .copied()
                        .filter(|&(_, y)| !log_y || y > 0.0)
                        .collect();
                    chart
                        .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                        .map_err(|e| fail(e.to_string()))?
                        .label(c.label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                        });
                }
                let area = chart.plotting_area().dim_in_pixel();
                chart
                    .configure_series_labels()
                    .position(legend_position(
                        drawn.iter().map(Vec::as_slice),
                        &labels,
                        x_axis.range,
                        y_shown,
                        area,
                    ))
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| fail(e.to_string()))?;
            }};
        }
        if log_y {
            draw!(builder
                .build_cartesian_2d(x_axis.coord(), y_axis.log_coord())
                .map_err(|e| fail(e.to_string()))?);
        } else {
            draw!(builder
                .build_cartesian_2d(x_axis.coord(), y_axis.coord())
                .map_err(|e| fail(e.to_string()))?);
        }
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    super::write_atomic(path, svg.as_bytes())
}

/// Height of an x label area holding tick labels and the axis title below them, px.
pub fn x_area_px() -> u32 {
    LABEL_GAP_PX + TICK_FONT_PX + 8 + TITLE_FONT_PX + 8
}

/// The finite range of the points (positive y only on a log axis), never empty.
fn extent(curves: &[Curve], log_y: bool) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in curves.iter().flat_map(|c| c.points.iter()) {
        if !x.is_finite() || !y.is_finite() || (log_y && y <= 0.0) {
            continue;
        }
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.1, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + y0.abs().max(1e-12);
    }
    (x0, x1, y0, y1)
}

/// How [`framed_chart`] frames a chart.
pub struct Frame<'a> {
    /// The caption above the chart.
    pub title: &'a str,
    /// Its font size, px.
    pub title_px: u32,
    /// The margin round the chart, px (on the right at least the x labels' overhang).
    pub margin: u32,
    /// The axes' titles.
    pub x_label: &'a str,
    pub y_label: &'a str,
    /// Grid lines at the ticks (off: only the axes, for maps that fill the area).
    pub grid: bool,
}

impl<'a> Frame<'a> {
    /// A chart of lines or points: a 20 px caption, 12 px margins, grid lines.
    pub fn lines(title: &'a str, x_label: &'a str, y_label: &'a str) -> Self {
        Self {
            title,
            title_px: 20,
            margin: 12,
            x_label,
            y_label,
            grid: true,
        }
    }

    /// A map that fills its area with cells (a colour bar beside it): an 18 px caption,
    /// 12 px margins, no grid lines.
    pub fn map(title: &'a str, x_label: &'a str, y_label: &'a str) -> Self {
        Self {
            title_px: 18,
            grid: false,
            ..Self::lines(title, x_label, y_label)
        }
    }
}

/// The chart [`framed_chart`] makes: linear x and y axes with an [`Axis`]'s ticks.
pub type FramedChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<Ticked<RangedCoordf64>, Ticked<RangedCoordf64>>>;

/// An x–y chart on `area` framed as every chart of the project is: the caption, margins and
/// label areas that fit the axes' labels, the axes' own ticks in the house fonts, the mesh
/// drawn.
pub fn framed_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    frame: &Frame<'_>,
    x_axis: &Axis,
    y_axis: &Axis,
) -> Result<FramedChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(frame.title, ("sans-serif", frame.title_px))
        .margin(frame.margin)
        .margin_right(x_axis.x_overhang_px().max(frame.margin))
        .x_label_area_size(x_area_px())
        .y_label_area_size(y_axis.y_area_px(true))
        .build_cartesian_2d(x_axis.coord(), y_axis.coord())
        .map_err(|e| e.to_string())?;
    let mut mesh = chart.configure_mesh();
    if !frame.grid {
        mesh.disable_mesh();
    }
    mesh.x_desc(frame.x_label)
        .y_desc(frame.y_label)
        .x_label_formatter(&|v| x_axis.label(*v))
        .y_label_formatter(&|v| y_axis.label(*v))
        .label_style(("sans-serif", TICK_FONT_PX))
        .axis_desc_style(("sans-serif", TITLE_FONT_PX))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_goes_where_the_curves_leave_room() {
        // A 800 × 400 px area over the unit square; a 20-character label's box is 200 × 42 px.
        let at = |curves: &[&[(f64, f64)]]| {
            legend_position(
                curves.iter().copied(),
                &["a label of 20 chars."],
                (0.0, 1.0),
                (0.0, 1.0),
                (800, 400),
            )
        };
        let (right, left, top, bottom) = (595, 5, 5, 353);
        // Nothing to avoid: the upper right.
        assert_eq!(at(&[]), SeriesLabelPosition::Coordinate(right, top));
        // Along the diagonal: the upper left is free.
        let rising: &[(f64, f64)] = &[(0.0, 0.0), (1.0, 1.0)];
        assert_eq!(at(&[rising]), SeriesLabelPosition::Coordinate(left, top));
        // A line along the top and one crossing the lower corners between far points: the
        // legend goes between them, clear of both.
        let top_line: &[(f64, f64)] = &[(0.0, 0.98), (1.0, 0.98)];
        let low_line: &[(f64, f64)] = &[(-1.0, 0.05), (2.0, 0.05)];
        let place = at(&[top_line, low_line]);
        let SeriesLabelPosition::Coordinate(_, y) = place else {
            panic!("{place:?}")
        };
        assert!(y > top && y < bottom, "{place:?}");
    }

    /// A `<text>` element of a plotters SVG: x, anchor, font size, rotated or not, content.
    struct Text {
        x: f64,
        anchor: String,
        size: f64,
        rotated: bool,
        content: String,
    }

    fn attribute(tag: &str, name: &str) -> Option<String> {
        let start = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        let end = start + tag[start..].find('"')?;
        Some(tag[start..end].to_string())
    }

    fn texts(svg: &str) -> Vec<Text> {
        svg.split("<text ")
            .skip(1)
            .map(|rest| {
                let (tag, body) = rest.split_once('>').unwrap();
                let tag = &format!(" {tag}");
                let content = body.split("</text>").next().unwrap().trim().to_string();
                Text {
                    x: attribute(tag, "x").unwrap().parse().unwrap(),
                    anchor: attribute(tag, "text-anchor").unwrap_or_else(|| "start".into()),
                    size: attribute(tag, "font-size").unwrap().parse().unwrap(),
                    rotated: tag.contains("rotate("),
                    content,
                }
            })
            .collect()
    }

    /// Left and right edges of a horizontal text, px (wide-font estimate).
    fn span(t: &Text) -> (f64, f64) {
        let w = t.content.chars().count() as f64 * 0.64 * t.size;
        match t.anchor.as_str() {
            "end" => (t.x - w, t.x),
            "middle" => (t.x - 0.5 * w, t.x + 0.5 * w),
            _ => (t.x, t.x + w),
        }
    }

    fn plot(log_y: bool, points: Vec<(f64, f64)>) -> String {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("dibble-plot-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("plot.svg");
        let curves = [Curve {
            label: "energy",
            points,
        }];
        line_plot(
            &path,
            "a title",
            "time (s)",
            "kinetic energy (J)",
            &curves,
            log_y,
        )
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        svg
    }

    /// The settle run's kinetic energy: from 0.04 J down to 1e-12 J, with noisy decades.
    fn decaying() -> Vec<(f64, f64)> {
        (0..=400)
            .map(|k| {
                let t = k as f64 * 0.002;
                (t, 0.0099999999999998 * 4.0 * 10f64.powf(-13.0 * t))
            })
            .collect()
    }

    /// The tick labels (horizontal texts other than the title), the y title and the picture.
    fn check_layout(svg: &str, y_labels_expected: &[&str]) {
        let width: f64 = attribute(svg, "width").unwrap().parse().unwrap();
        let all = texts(svg);
        let y_title = all.iter().find(|t| t.rotated).expect("a y axis title");
        let y_labels: Vec<&Text> = all.iter().filter(|t| t.anchor == "end").collect();
        let labels: Vec<&str> = y_labels.iter().map(|t| t.content.as_str()).collect();
        assert_eq!(labels, y_labels_expected);
        for t in all.iter().filter(|t| !t.rotated) {
            let (left, right) = span(t);
            assert!(
                left >= 0.0 && right <= width,
                "label {:?} spans {left}..{right} px of {width}",
                t.content
            );
        }
        // The rotated title's glyphs lie within a font size right of its anchor.
        let title_right = y_title.x + y_title.size;
        for t in &y_labels {
            assert!(
                span(t).0 > title_right,
                "label {:?} runs into the axis title",
                t.content
            );
        }
    }

    #[test]
    fn log_axis_ticks_are_short_decades_inside_the_picture() {
        let svg = plot(true, decaying());
        let decades: Vec<String> = (-12..=-1).map(|e| format!("1e{e}")).collect();
        let decades: Vec<&str> = decades.iter().map(String::as_str).collect();
        check_layout(&svg, &decades);
        assert!(!svg.contains("9999"), "float noise in a label");
    }

    #[test]
    fn linear_axis_ticks_are_short_and_inside_the_picture() {
        let points: Vec<(f64, f64)> = (0..=100)
            .map(|k| (k as f64 * 1e-3, 0.1 + 0.2 * k as f64 / 100.0))
            .collect();
        let svg = plot(false, points);
        // 0.09 … 0.31 padded: steps of 0.05 (3 × 0.05 is 0.15000000000000002).
        let expected = ["0.1", "0.15", "0.2", "0.25", "0.3"];
        check_layout(&svg, &expected);
        let long = (0..=10).map(|k| (k as f64, -123456.0 * k as f64)).collect();
        let svg = plot(false, long);
        assert!(svg.contains("-1200000") || svg.contains("-1.2e6"), "{svg}");
        let all = texts(&svg);
        for t in all.iter().filter(|t| !t.rotated) {
            assert!(span(t).0 >= 0.0, "label {:?} cut off", t.content);
        }
    }

    #[test]
    fn colour_scale_ends() {
        assert_eq!(colour_scale(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour_scale(1.0), RGBColor(253, 231, 37));
    }

    #[test]
    fn category_axis_labels_each_index() {
        let axis = Axis::categories(vec!["hertz".into(), "hysteretic".into()]);
        assert_eq!(axis.range, (-0.5, 1.5));
        assert_eq!(axis.label(0.1), "hertz");
        assert_eq!(axis.label(1.0), "hysteretic");
    }

    #[test]
    fn axes_choose_round_ticks() {
        let axis = Axis::linear(0.0, 0.9, 10);
        assert_eq!(
            axis.labels,
            ["0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9"]
        );
        let axis = Axis::log(9.999999999998e-5, 0.0099999999999998, 12);
        assert_eq!(axis.range, (1e-4, 1e-2));
        // One notation on an axis: 1e-2 beside 1e-4 rather than 0.01.
        assert_eq!(axis.labels, ["1e-4", "1e-3", "1e-2"]);
        assert_eq!(axis.label(9.999999999998e-4), "1e-3");
        let axis = Axis::log(0.02, 9.0, 12);
        assert_eq!(axis.labels, ["0.01", "0.1", "1", "10"]);
        // Thirty decades: every third one labelled.
        let axis = Axis::log(1e-30, 1.0, 12);
        assert_eq!(axis.labels.len(), 11);
        assert_eq!(axis.labels[0], "1e-30");
        // Subnormal data still give a drawable axis.
        let axis = Axis::log(5e-324, 1.0, 12);
        assert!(axis.range.0 > 0.0 && axis.ticks.iter().all(|&t| t > 0.0));
    }
}
