//! PNG figures (plotters, bitmap backend): histograms and learning curves. Text uses DejaVu Sans
//! from Debian's fonts-dejavu-core (installed by scripts/setup.sh).

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{Error, Result};

const FONT_PATHS: &[&str] =
    &["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf"];

static FONT: Once = Once::new();

fn register_font() -> Result<()> {
    let mut result = Ok(());
    FONT.call_once(|| {
        let Some(bytes) = FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()) else {
            result = Err(Error::AssetMissing(
                "DejaVu Sans not found (install Debian's fonts-dejavu-core; scripts/setup.sh does)".into(),
            ));
            return;
        };
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            result = Err(Error::Internal("could not register the plot font".into()));
        }
    });
    result
}

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Internal(format!("plotting failed: {e}"))
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Tick label: 10^4 and above in k or M (so that step axes do not run together), whole numbers
/// without decimals, small ones with up to 3 significant digits.
fn tick(v: f64) -> String {
    let trim = |s: String| s.trim_end_matches('0').trim_end_matches('.').to_string();
    if v.abs() >= 1e6 {
        format!("{}M", trim(format!("{:.2}", v / 1e6)))
    } else if v.abs() >= 1e4 {
        format!("{}k", trim(format!("{:.1}", v / 1e3)))
    } else if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.3}").trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A white 900×520 chart with title, axis labels and a mesh over `x` × `y`.
fn new_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
    (x_label, y_label): (&str, &str),
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<Chart<'a, 'b>> {
    root.fill(&WHITE).map_err(plot_err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .margin_right(40)
        .x_label_area_size(45)
        .y_label_area_size(95)
        .build_cartesian_2d(x, y)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

/// Series colours: matplotlib's ten-colour "tab10" cycle, so that up to ten series (e.g. the
/// seven learners of one comparison) never share a colour.
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A histogram of each series over shared bins on `[0, max]`, series overlaid (translucent).
///
/// # Errors
/// No font, or the PNG cannot be written.
pub fn histogram_png(
    path: &Path,
    title: &str,
    x_label: &str,
    series: &[(String, Vec<f64>)],
    bins: usize,
    max: f64,
) -> Result<()> {
    register_font()?;
    let bins = bins.max(1);
    let width = max / bins as f64;
    let counts: Vec<Vec<usize>> = series
        .iter()
        .map(|(_, v)| {
            let mut c = vec![0usize; bins];
            for x in v {
                let b = ((x / width).floor() as isize).clamp(0, bins as isize - 1) as usize;
                c[b] += 1;
            }
            c
        })
        .collect();
    let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    let mut chart = new_chart(&root, title, (x_label, "episodes"), 0.0..max, 0.0..top)?;
    for (k, ((name, _), c)) in series.iter().zip(&counts).enumerate() {
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(c.iter().enumerate().map(|(b, &n)| {
                let x0 = b as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, n as f64)], color.mix(0.45).filled())
            }))
            .map_err(plot_err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
    }
    draw_legend(&mut chart, None)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// The legend every chart here draws: a translucent white box with a black border, 15 px text,
/// at `position` (plotters' default corner when None).
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, position: Option<SeriesLabelPosition>) -> Result<()> {
    let mut labels = chart.configure_series_labels();
    if let Some(p) = position {
        labels.position(p);
    }
    labels.background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 15)).draw().map_err(plot_err)
}

/// A named line for [`lines_png`]: (x, y, ± band half-width) points.
pub type NamedLine = (String, Vec<(f64, f64, f64)>);

/// How a [`Panel`]'s series are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A line through the points, each point's ± half-width as a translucent band.
    Lines,
    /// A dot per point with a vertical bar from y − half-width to y + half-width; series k of m
    /// is shifted right by 0.15·(k − (m−1)/2) x units so that bars at the same x stay visible
    /// (a ranking, as paper 002's Fig. 3).
    ErrorBars,
}

/// One chart: a title, axis labels, the series, an optional labelled horizontal line.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Chart title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// The series, coloured in order (tab10).
    pub series: Vec<NamedLine>,
    /// A horizontal reference line (y, legend label), e.g. the maximum reward.
    pub hline: Option<(f64, String)>,
    /// How the series are drawn.
    pub style: SeriesStyle,
}

/// The x shift of series `k` of `m` in [`SeriesStyle::ErrorBars`].
fn bar_shift(style: SeriesStyle, k: usize, m: usize) -> f64 {
    match style {
        SeriesStyle::Lines => 0.0,
        SeriesStyle::ErrorBars => 0.15 * (k as f64 - (m as f64 - 1.0) / 2.0),
    }
}

/// Draws `panel` into `area` (axes spanning every point, its band and the reference line).
fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, panel: &Panel) -> Result<()> {
    let m = panel.series.len();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (k, (_, v)) in panel.series.iter().enumerate() {
        let dx = bar_shift(panel.style, k, m);
        for &(x, y, b) in v.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
            x0 = x0.min(x + dx);
            x1 = x1.max(x + dx);
            y0 = y0.min(y - b);
            y1 = y1.max(y + b);
        }
    }
    if let Some((h, _)) = &panel.hline {
        y0 = y0.min(*h);
        y1 = y1.max(*h);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if panel.style == SeriesStyle::ErrorBars {
        (x0, x1) = (x0 - 0.5, x1 + 0.5);
    }
    // A series whose x goes back is a path in the plane (e.g. `track`'s square), whose sides at
    // the x range's ends would lie on the frame: give x the same margin as y.
    let path_like = panel.series.iter().any(|(_, v)| v.windows(2).any(|w| w[1].0 < w[0].0));
    if path_like && x1 > x0 {
        let pad = 0.05 * (x1 - x0);
        (x0, x1) = (x0 - pad, x1 + pad);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    let labels = (panel.x_label.as_str(), panel.y_label.as_str());
    let mut chart = new_chart(area, &panel.title, labels, x0..x1, (y0 - pad)..(y1 + pad))?;
    for (k, (name, v)) in panel.series.iter().enumerate() {
        // An empty series keeps its colour slot, so a series has one colour in every panel.
        if v.is_empty() {
            continue;
        }
        let color = COLORS[k % COLORS.len()];
        let dx = bar_shift(panel.style, k, m);
        let v: Vec<(f64, f64, f64)> =
            v.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|&(x, y, b)| (x + dx, y, b)).collect();
        match panel.style {
            SeriesStyle::Lines => {
                if v.iter().any(|p| p.2 > 0.0) {
                    let mut band: Vec<(f64, f64)> = v.iter().map(|&(x, y, b)| (x, y + b)).collect();
                    band.extend(v.iter().rev().map(|&(x, y, b)| (x, y - b)));
                    chart
                        .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                        .map_err(plot_err)?;
                }
                chart
                    .draw_series(LineSeries::new(v.iter().map(|&(x, y, _)| (x, y)), color.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
            }
            SeriesStyle::ErrorBars => {
                chart
                    .draw_series(
                        v.iter()
                            .map(|&(x, y, b)| PathElement::new(vec![(x, y - b), (x, y + b)], color.stroke_width(2))),
                    )
                    .map_err(plot_err)?;
                chart
                    .draw_series(v.iter().map(|&(x, y, _)| Circle::new((x, y), 3, color.filled())))
                    .map_err(plot_err)?
                    .label(name.clone())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
            }
        }
    }
    if let Some((h, label)) = &panel.hline {
        chart
            .draw_series(LineSeries::new(vec![(x0, *h), (x1, *h)], BLACK.mix(0.5)))
            .map_err(plot_err)?
            .label(label.clone())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.5)));
    }
    if panel.series.iter().all(|(_, v)| v.is_empty()) {
        let at = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let style = TextStyle::from(("sans-serif", 18)).pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(std::iter::once(Text::new("no data yet", at, style))).map_err(plot_err)?;
        return Ok(());
    }
    let corner = match panel.style {
        SeriesStyle::Lines => SeriesLabelPosition::LowerRight,
        SeriesStyle::ErrorBars => SeriesLabelPosition::UpperLeft,
    };
    draw_legend(&mut chart, Some(corner))
}

/// One line per series (x, y), optionally with a ±band (x, y, half-width) per series.
///
/// # Errors
/// No font, or the PNG cannot be written.
pub fn lines_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[NamedLine],
    hline: Option<(f64, &str)>,
) -> Result<()> {
    register_font()?;
    let panel = Panel {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: y_label.to_string(),
        series: series.to_vec(),
        hline: hline.map(|(h, l)| (h, l.to_string())),
        style: SeriesStyle::Lines,
    };
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    draw_panel(&root, &panel)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A figure of `panels` in a grid of `cols` columns (rows as needed, 640×420 px each) under one
/// title, e.g. paper 002's Fig. 4: a row per task, a column per learner.
///
/// # Errors
/// No panels, no font, or the PNG cannot be written.
pub fn panels_png(path: &Path, title: &str, cols: usize, panels: &[Panel]) -> Result<()> {
    if panels.is_empty() {
        return Err(Error::InvalidArgument(format!("{}: a figure needs at least one panel", path.display())));
    }
    register_font()?;
    let cols = cols.clamp(1, panels.len());
    let rows = panels.len().div_ceil(cols);
    let size = (640 * cols as u32, 420 * rows as u32 + 50);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let body = root.titled(title, ("sans-serif", 26)).map_err(plot_err)?;
    for (area, panel) in body.split_evenly((rows, cols)).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A heatmap of `values` in [0, 1] (row-major, `ny` rows over `y_range`, `nx` columns over
/// `x_range`; NaN cells drawn grey) coloured blue (0) → red (1), with a colour bar labelled from
/// `bar_lo` (0) to `bar_hi` (1).
///
/// # Errors
/// No font, or the PNG cannot be written.
pub fn heatmap_png(
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    (nx, ny): (usize, usize),
    (x_range, y_range): ((f64, f64), (f64, f64)),
    values: &[f64],
    (bar_lo, bar_hi): (f64, f64),
) -> Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, (900, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let (main, bar) = root.split_horizontally(800);
    let mut chart = new_chart(&main, title, (x_label, y_label), x_range.0..x_range.1, y_range.0..y_range.1)?;
    let (dx, dy) = ((x_range.1 - x_range.0) / nx as f64, (y_range.1 - y_range.0) / ny as f64);
    let colour = |v: f64| -> RGBColor {
        if !v.is_finite() {
            return RGBColor(200, 200, 200);
        }
        let v = v.clamp(0.0, 1.0);
        // blue → cyan → yellow → red
        let (r, g, b) = if v < 1.0 / 3.0 {
            (0.0, 3.0 * v, 1.0)
        } else if v < 2.0 / 3.0 {
            (3.0 * v - 1.0, 1.0, 2.0 - 3.0 * v)
        } else {
            (1.0, 3.0 - 3.0 * v, 0.0)
        };
        RGBColor((255.0 * r) as u8, (255.0 * g) as u8, (255.0 * b) as u8)
    };
    chart
        .draw_series((0..ny).flat_map(|r| (0..nx).map(move |c| (r, c))).map(|(r, c)| {
            let (x0, y0) = (x_range.0 + c as f64 * dx, y_range.0 + r as f64 * dy);
            Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], colour(values[r * nx + c]).filled())
        }))
        .map_err(plot_err)?;
    let steps: i32 = 50;
    let h = 520 / steps;
    for k in 0..steps {
        let v = 1.0 - f64::from(k) / f64::from(steps - 1);
        let y = 50 + k * h;
        bar.draw(&Rectangle::new([(20, y), (50, y + h)], colour(v).filled())).map_err(plot_err)?;
    }
    for (v, y) in [(1.0, 50), (0.5, 50 + 260), (0.0, 50 + 520)] {
        let label = tick(bar_lo + v * (bar_hi - bar_lo));
        bar.draw(&Text::new(label, (55, y - 6), ("sans-serif", 14))).map_err(plot_err)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A square scatter plot: one colour per group of (x, y) points, equal axes over ±`half_range`,
/// and optionally a circle of radius `outline` about the origin (e.g. the servicer target's
/// face in paper 001's Fig. 5, with grasp points coloured by success).
///
/// # Errors
/// No font, or the PNG cannot be written.
pub fn scatter_png(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    groups: &[(String, Vec<(f64, f64)>)],
    half_range: f64,
    outline: Option<f64>,
) -> Result<()> {
    register_font()?;
    let h = if half_range > 0.0 && half_range.is_finite() { half_range } else { 1.0 };
    let root = BitMapBackend::new(path, (760, 760)).into_drawing_area();
    let mut chart = new_chart(&root, title, labels, -h..h, -h..h)?;
    if let Some(r) = outline {
        let circle: Vec<(f64, f64)> = (0..=180)
            .map(|k| {
                let a = k as f64 / 180.0 * std::f64::consts::TAU;
                (r * a.cos(), r * a.sin())
            })
            .collect();
        chart.draw_series(LineSeries::new(circle, BLACK.mix(0.6).stroke_width(2))).map_err(plot_err)?;
    }
    // Success green, failure red when there are two groups; tab10 otherwise.
    let palette: Vec<RGBColor> = if groups.len() == 2 { vec![COLORS[2], COLORS[3]] } else { COLORS.to_vec() };
    for (k, (name, points)) in groups.iter().enumerate() {
        let color = palette[k % palette.len()];
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, color.mix(0.8).filled())))
            .map_err(plot_err)?
            .label(format!("{name} ({})", points.len()))
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
    }
    draw_legend(&mut chart, Some(SeriesLabelPosition::UpperRight))?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// One panel of [`histogram_panels_png`]: its title, the samples, and the x positions of vertical
/// marker lines (e.g. a joint's range or an actuator's limits).
#[derive(Clone, Debug, Default)]
pub struct HistogramPanel {
    /// Panel title.
    pub title: String,
    /// Samples to bin.
    pub values: Vec<f64>,
    /// x positions of vertical lines drawn over the bars.
    pub markers: Vec<f64>,
}

/// A grid of histograms, one panel per entry of `panels`, `columns` panels a row (row-major),
/// each over `bins` equal bins spanning its own samples and markers (padded 5 %), the markers
/// drawn as red vertical lines, under one figure title.
///
/// # Errors
/// No font, or the PNG cannot be written.
pub fn histogram_panels_png(
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    panels: &[HistogramPanel],
    columns: usize,
    bins: usize,
) -> Result<()> {
    register_font()?;
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let bins = bins.max(1);
    let (w, h) = (360 * columns as u32, 300 * rows as u32 + 50);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let grid = root.titled(title, ("sans-serif", 24)).map_err(plot_err)?;
    for (panel, area) in panels.iter().zip(grid.split_evenly((rows, columns))) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &v in panel.values.iter().chain(&panel.markers).filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if hi - lo < 1e-9 {
            (lo, hi) = (lo - 0.5, hi + 0.5);
        }
        let pad = 0.05 * (hi - lo);
        let (x0, x1) = (lo - pad, hi + pad);
        let width = (x1 - x0) / bins as f64;
        let mut counts = vec![0usize; bins];
        for v in panel.values.iter().filter(|v| v.is_finite()) {
            counts[(((v - x0) / width).floor() as isize).clamp(0, bins as isize - 1) as usize] += 1;
        }
        let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 17))
            .margin(8)
            .x_label_area_size(38)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, 0.0..top)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 13))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(b, &n)| {
                let left = x0 + b as f64 * width;
                Rectangle::new([(left, 0.0), (left + width, n as f64)], COLORS[0].mix(0.7).filled())
            }))
            .map_err(plot_err)?;
        for &m in panel.markers.iter().filter(|m| m.is_finite()) {
            chart
                .draw_series(LineSeries::new(vec![(m, 0.0), (m, top)], COLORS[3].stroke_width(2)))
                .map_err(plot_err)?;
        }
    }
    root.present().map_err(plot_err)?;
    Ok(())
}
