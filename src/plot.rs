//! PNG figures (plotters, bitmap backend): histograms and learning curves. Text uses DejaVu Sans
//! from Debian's fonts-dejavu-core (installed by scripts/setup.sh).

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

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

/// Tick label: whole numbers without decimals, small ones with up to 3 significant digits.
fn tick(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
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
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A named line for [`lines_png`]: (x, y, ± band half-width) points.
pub type NamedLine = (String, Vec<(f64, f64, f64)>);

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
    let pts = series.iter().flat_map(|(_, v)| v.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y, b) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y - b);
        y1 = y1.max(y + b);
    }
    if let Some((h, _)) = hline {
        y0 = y0.min(h);
        y1 = y1.max(h);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    let mut chart = new_chart(&root, title, (x_label, y_label), x0..x1, (y0 - pad)..(y1 + pad))?;
    for (k, (name, v)) in series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        if v.iter().any(|p| p.2 > 0.0) {
            let mut band: Vec<(f64, f64)> = v.iter().map(|&(x, y, b)| (x, y + b)).collect();
            band.extend(v.iter().rev().map(|&(x, y, b)| (x, y - b)));
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled()))).map_err(plot_err)?;
        }
        chart
            .draw_series(LineSeries::new(v.iter().map(|&(x, y, _)| (x, y)), color.stroke_width(2)))
            .map_err(plot_err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
    }
    if let Some((h, label)) = hline {
        chart
            .draw_series(LineSeries::new(vec![(x0, h), (x1, h)], BLACK.mix(0.5)))
            .map_err(plot_err)?
            .label(label.to_string())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.5)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A heatmap of `values` (row-major, `ny` rows over `y_range`, `nx` columns over `x_range`;
/// NaN cells drawn grey) coloured blue (0) → red (1), with a colour bar.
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
        bar.draw(&Text::new(format!("{v:.1}"), (55, y - 6), ("sans-serif", 14))).map_err(plot_err)?;
    }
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
