//! Static plots (PNG and SVG) with plotters: panels of line series on linear or logarithmic
//! axes. Text uses the DejaVu Sans font embedded from `assets/fonts` (no system fonts needed).

use anyhow::{Result, anyhow};
use plotters::coord::combinators::IntoLogRange;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The embedded font.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line (and markers) of a panel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// sRGB colour.
    pub colour: (u8, u8, u8),
    /// Draw markers at the points.
    pub markers: bool,
    /// Hollow markers (the paper's open symbols) instead of filled ones.
    pub open: bool,
    /// Error bars: the standard error of each y (empty: none; NaN: none for that point).
    pub y_err: Vec<f64>,
    /// Each point is a lower bound ("at least"): drawn as an upward triangle, without a line.
    pub lower_bound: bool,
}

/// A panel: axes with series.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The lines.
    pub series: Vec<Series>,
    /// Prefer the upper right corner for the legend (default: lower left); it goes to another
    /// corner where it hides fewer of the drawn points.
    pub legend_upper_right: bool,
}

/// A qualitative palette (Okabe–Ito), distinguishable with colour-vision deficiencies.
pub const PALETTE: [(u8, u8, u8); 7] = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (230, 159, 0),
    (86, 180, 233),
    (0, 0, 0),
];

fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1.0) };
        (lo - pad, hi + pad)
    }
}

/// A tick label with four significant digits and no trailing zeros (a log axis's ticks are
/// sums like 0.1 + 0.1, which print as 0.20000000000000001 otherwise). A tick within 10⁻⁹ of
/// the axis span `span` of zero is zero (a linear axis's ticks are sums of steps too, and the
/// one at zero comes out as 5.6×10⁻¹⁷).
fn tick_label(v: f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span {
        return "0".into();
    }
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

fn draw_panel<DB, X, Y>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
    x: X,
    y: Y,
    spans: (f64, f64),
) -> Result<()>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let err = |e: String| anyhow!("drawing a plot: {e}");
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(x, y)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&|v| tick_label(*v, spans.0))
        .y_label_formatter(&|v| tick_label(*v, spans.1))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for s in &panel.series {
        let colour = RGBColor(s.colour.0, s.colour.1, s.colour.2);
        let points = plotted_points(panel, s);
        let style = ShapeStyle::from(&colour).stroke_width(if s.markers { 2 } else { 1 });
        if s.lower_bound {
            let (_, radius) = marker_style(colour, true);
            let marker = ShapeStyle::from(&colour).stroke_width(2);
            let size = radius + 2;
            let drawn = chart
                .draw_series(points.iter().map(|&p| TriangleMarker::new(p, size, marker)))
                .map_err(|e| err(e.to_string()))?;
            if !s.label.is_empty() {
                drawn.label(&s.label).legend(move |(x, y)| {
                    EmptyElement::at((x + 11, y)) + TriangleMarker::new((0, 0), size, marker)
                });
            }
            continue;
        }
        let drawn = chart
            .draw_series(LineSeries::new(points.clone(), style))
            .map_err(|e| err(e.to_string()))?;
        if !s.label.is_empty() {
            // The legend shows the series' marker too, so that open (pre-sheared) and filled
            // (random) symbols of one colour are told apart.
            // A line-only series gets a zero-radius (invisible) marker, so that every legend
            // entry has the same element type.
            let (marker, radius) = marker_style(colour, s.open);
            let radius = if s.markers { radius } else { 0 };
            drawn.label(&s.label).legend(move |(x, y)| {
                EmptyElement::at((x + 11, y))
                    + PathElement::new(vec![(-11, 0), (11, 0)], style)
                    + Circle::new((0, 0), radius, marker)
            });
        }
        if !s.y_err.is_empty() {
            let bars: Vec<(f64, f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .zip(&s.y_err)
                    .filter(|((a, b), e)| a.is_finite() && b.is_finite() && e.is_finite())
                    .filter(|((a, b), e)| {
                        (!panel.log_x || **a > 0.0) && (!panel.log_y || **b - **e > 0.0)
                    })
                    .map(|((a, b), e)| (*a, *b - *e, *b + *e))
                    .collect();
            chart
                .draw_series(
                    bars.iter().map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], style)),
                )
                .map_err(|e| err(e.to_string()))?;
        }
        if s.markers {
            let (marker, radius) = marker_style(colour, s.open);
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, radius, marker)))
                .map_err(|e| err(e.to_string()))?;
        }
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        let pixels: Vec<(i32, i32, u32)> = panel
            .series
            .iter()
            .flat_map(|s| drawn_points(panel, s))
            .map(|(p, weight)| {
                let (px, py) = chart.backend_coord(&p);
                (px, py, weight)
            })
            .collect();
        let (xs, ys) = chart.plotting_area().get_pixel_range();
        let position = legend_corner(panel, (xs.start, xs.end, ys.start, ys.end), &pixels);
        chart
            .configure_series_labels()
            .position(position)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

/// The points of a series that can be drawn: finite, and positive on a log axis.
fn plotted_points(panel: &Panel, s: &Series) -> Vec<(f64, f64)> {
    s.x.iter()
        .zip(&s.y)
        .map(|(a, b)| (*a, *b))
        .filter(|&(a, b)| {
            a.is_finite() && b.is_finite() && (!panel.log_x || a > 0.0) && (!panel.log_y || b > 0.0)
        })
        .collect()
}

/// The points of a series as drawn (with the line's course sampled between them), each with a
/// weight for the legend's placement: a marker hides a data point, a line only its course (error
/// bars are not counted).
fn drawn_points(panel: &Panel, s: &Series) -> Vec<((f64, f64), u32)> {
    let points = plotted_points(panel, s);
    let marked = if s.markers || s.lower_bound { LEGEND_MARKER_WEIGHT } else { 1 };
    let mut out: Vec<((f64, f64), u32)> = points.iter().map(|&p| (p, marked)).collect();
    if !s.lower_bound {
        // Between points, in the axes' own scale (geometric on a log axis).
        let mix = |a: f64, b: f64, t: f64, log: bool| {
            if log { a * (b / a).powf(t) } else { a + (b - a) * t }
        };
        for w in points.windows(2) {
            for k in 1..LEGEND_LINE_SAMPLES {
                let t = k as f64 / LEGEND_LINE_SAMPLES as f64;
                let p = (mix(w[0].0, w[1].0, t, panel.log_x), mix(w[0].1, w[1].1, t, panel.log_y));
                out.push((p, 1));
            }
        }
    }
    out
}

/// Weight of a marker against a sample of a line when the legend is placed.
const LEGEND_MARKER_WEIGHT: u32 = 5;
/// Samples per line segment when the legend is placed.
const LEGEND_LINE_SAMPLES: usize = 8;

/// The corner whose legend box hides the fewest drawn points (`pixels`: backend pixels with
/// weights; `area`: the plotting area's x0, x1, y0, y1), the panel's preferred corner first
/// ([`Panel::legend_upper_right`]) so that it wins ties. The box size is estimated from the
/// labels at the legend's 14 px font.
fn legend_corner(
    panel: &Panel,
    (x0, x1, y0, y1): (i32, i32, i32, i32),
    pixels: &[(i32, i32, u32)],
) -> SeriesLabelPosition {
    let labels: Vec<&str> =
        panel.series.iter().map(|s| s.label.as_str()).filter(|l| !l.is_empty()).collect();
    let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as i32;
    // About 8 px per character at 14 px, the sample line and margins; 19 px per row.
    let (w, h) = (longest * 8 + 50, labels.len() as i32 * 19 + 14);
    let inside = |(bx0, by0): (i32, i32)| {
        pixels
            .iter()
            .filter(|(x, y, _)| *x >= bx0 && *x <= bx0 + w && *y >= by0 && *y <= by0 + h)
            .map(|p| p.2)
            .sum::<u32>()
    };
    let (left, right, top, bottom) = (x0, x1 - w, y0, y1 - h);
    let mut corners = vec![
        (SeriesLabelPosition::UpperRight, (right, top)),
        (SeriesLabelPosition::LowerLeft, (left, bottom)),
        (SeriesLabelPosition::UpperLeft, (left, top)),
        (SeriesLabelPosition::LowerRight, (right, bottom)),
    ];
    if !panel.legend_upper_right {
        corners.swap(0, 1);
    }
    // `min_by_key` keeps the first of equal keys: the preference.
    corners
        .into_iter()
        .min_by_key(|(_, at)| inside(*at))
        .map_or(SeriesLabelPosition::LowerLeft, |(p, _)| p)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[Panel],
    grid: (usize, usize),
) -> Result<()> {
    register_font();
    root.fill(&WHITE).map_err(|e| anyhow!("drawing a plot: {e}"))?;
    let areas = root.split_evenly(grid);
    for (area, panel) in areas.iter().zip(panels) {
        let xr = range(panel.series.iter().flat_map(|s| s.x.iter().cloned()), panel.log_x);
        let yr = range(panel.series.iter().flat_map(|s| s.y.iter().cloned()), panel.log_y);
        let lin = |r: (f64, f64)| -> RangedCoordf64 { (r.0..r.1).into() };
        let spans = ((xr.1 - xr.0).abs(), (yr.1 - yr.0).abs());
        match (panel.log_x, panel.log_y) {
            (false, false) => draw_panel(area, panel, lin(xr), lin(yr), spans)?,
            (true, false) => draw_panel(area, panel, (xr.0..xr.1).log_scale(), lin(yr), spans)?,
            (false, true) => draw_panel(area, panel, lin(xr), (yr.0..yr.1).log_scale(), spans)?,
            (true, true) => {
                let (x, y) = ((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale());
                draw_panel(area, panel, x, y, spans)?
            }
        }
    }
    root.present().map_err(|e| anyhow!("drawing a plot: {e}"))?;
    Ok(())
}

/// Draw `panels` on a `grid` = (rows, columns) into a PNG of `size` pixels.
pub fn plot_png(
    path: &Path,
    size: (u32, u32),
    panels: &[Panel],
    grid: (usize, usize),
) -> Result<()> {
    let mut rgb = vec![255u8; (3 * size.0 * size.1) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(root, panels, grid)?;
    }
    image::save_buffer(path, &rgb, size.0, size.1, image::ExtendedColorType::Rgb8)
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))
}

/// The same as an SVG file.
pub fn plot_svg(
    path: &Path,
    size: (u32, u32),
    panels: &[Panel],
    grid: (usize, usize),
) -> Result<()> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    draw(root, panels, grid)
}

/// The marker of a series: a hollow circle (the paper's open symbols) or a filled one, and its
/// radius in pixels.
fn marker_style(colour: RGBColor, open: bool) -> (ShapeStyle, i32) {
    if open {
        (ShapeStyle::from(&colour).stroke_width(2), 4)
    } else {
        (ShapeStyle::from(&colour).filled(), 3)
    }
}

#[cfg(test)]
mod tests {
    use super::{Panel, Series, SeriesLabelPosition, legend_corner, tick_label};

    #[test]
    fn the_legend_goes_where_it_hides_the_fewest_points() {
        let series = |label: &str| Series { label: label.into(), ..Default::default() };
        let panel = Panel {
            series: vec![series("γ0 = 0.01 (pre-sheared)"), series("steady shear")],
            legend_upper_right: true,
            ..Default::default()
        };
        let area = (0, 600, 0, 400);
        // Nothing drawn: the preferred corner.
        assert!(matches!(legend_corner(&panel, area, &[]), SeriesLabelPosition::UpperRight));
        let lower_left = Panel { legend_upper_right: false, ..panel.clone() };
        assert!(matches!(legend_corner(&lower_left, area, &[]), SeriesLabelPosition::LowerLeft));
        // Markers in the upper right (pixel y grows downwards): the legend leaves it, to the
        // first free corner in the order of preference.
        let upper_right: Vec<(i32, i32, u32)> = (0..10).map(|k| (560 - k, 20 + k, 5)).collect();
        assert!(matches!(
            legend_corner(&panel, area, &upper_right),
            SeriesLabelPosition::LowerLeft
        ));
        // Points everywhere but the lower right.
        let mut spread = upper_right.clone();
        spread.extend([(20, 380, 1), (20, 20, 1)]);
        assert!(matches!(legend_corner(&panel, area, &spread), SeriesLabelPosition::LowerRight));
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.1 + 0.1, 1.0), "0.2");
        assert_eq!(tick_label(0.30000000000000004, 1.0), "0.3");
        assert_eq!(tick_label(1.0, 1.0), "1");
        assert_eq!(tick_label(0.001, 1.0), "0.001");
        assert_eq!(tick_label(2.5e-5, 1.0), "0.000025");
        assert_eq!(tick_label(1234.6, 1.0), "1235");
        assert_eq!(tick_label(-0.75, 1.0), "-0.75");
        assert_eq!(tick_label(0.0, 1.0), "0");
        // A linear axis's tick at zero, summed from steps of 0.2 over a span of 2.
        assert_eq!(tick_label(-5.551115123125783e-17, 2.0), "0");
        assert_eq!(tick_label(1e-12, 1e-9), "0.000000000001");
    }
}
