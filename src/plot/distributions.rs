//! Histograms ([`histogram_png`], [`histogram_panels_png`]), the [`heatmap_png`] of values over a
//! grid, and the [`scatter_png`] of point groups.

use std::path::Path;

use plotters::prelude::*;

use super::{draw_legend, new_chart, plot_err, register_font, save_png, tick, COLORS};
use crate::Result;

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
    save_png(path, (900, 520), |root| {
        let mut chart = new_chart(root, title, (x_label, "episodes"), 0.0..max, 0.0..top)?;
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
        Ok(())
    })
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
    save_png(path, (900, 620), |root| {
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
        Ok(())
    })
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
    save_png(path, (760, 760), |root| {
        let mut chart = new_chart(root, title, labels, -h..h, -h..h)?;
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
        Ok(())
    })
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
    save_png(path, (w, h), |root| {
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
        Ok(())
    })
}
