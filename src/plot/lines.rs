//! Line figures: one chart of lines with ± bands (and inner bands, e.g. a confidence band) ([`lines_png`]) and grids of [`Panel`]s, each
//! drawn as lines or as dots with error bars ([`panels_png`]).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{draw_legend, new_chart, plot_err, register_font, save_png, COLORS};
use crate::figure::{NamedLine, Panel, SeriesStyle};
use crate::{Error, Result};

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
    for &(_, lo, hi) in panel.bands.iter().flatten().filter(|p| p.1.is_finite() && p.2.is_finite()) {
        y0 = y0.min(lo);
        y1 = y1.max(hi);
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
                let inner: Vec<(f64, f64, f64)> = panel.bands.get(k).map_or(Vec::new(), |b| {
                    b.iter().filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite()).copied().collect()
                });
                if inner.len() > 1 {
                    let mut band: Vec<(f64, f64)> = inner.iter().map(|&(x, _, hi)| (x + dx, hi)).collect();
                    band.extend(inner.iter().rev().map(|&(x, lo, _)| (x + dx, lo)));
                    chart
                        .draw_series(std::iter::once(Polygon::new(band, color.mix(0.45).filled())))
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
        bands: Vec::new(),
        hline: hline.map(|(h, l)| (h, l.to_string())),
        style: SeriesStyle::Lines,
    };
    save_png(path, (900, 520), |root| {
        draw_panel(root, &panel)?;
        Ok(())
    })
}

/// `title` as one line, or as two split where the longer half is shortest (at "; ", ": " or
/// ", " where one fits, else at a space) when one line would not fit `width` px at 22 px; with
/// the font size (px, 14 to 26) that fits the longer line.
fn fit_title(title: &str, width: u32) -> (Vec<String>, u32) {
    // A sans-serif character is about half its font size wide on average.
    let fits = |chars: usize, font: u32| chars as f64 * 0.5 * f64::from(font) <= 0.95 * f64::from(width);
    let font_for = |chars: usize| (14..=26).rev().find(|&f| fits(chars, f)).unwrap_or(14);
    let n = title.chars().count();
    if fits(n, 22) {
        return (vec![title.to_string()], font_for(n));
    }
    // (line 1 keeps the punctuation, line 2 starts after the separator)
    let halves = |seps: &[&str]| {
        seps.iter()
            .flat_map(|sep| title.match_indices(sep).map(move |(i, _)| (i + sep.len() - 1, i + sep.len())))
            .map(|(end, start)| (title[..end].trim_end().to_string(), title[start..].to_string()))
            .min_by_key(|(a, b)| a.chars().count().max(b.chars().count()))
    };
    let longer = |(a, b): &(String, String)| a.chars().count().max(b.chars().count());
    let best = halves(&["; ", ": ", ", "]).filter(|h| fits(longer(h), 14)).or_else(|| halves(&[" "]));
    match best {
        Some(h) => {
            let font = font_for(longer(&h));
            (vec![h.0, h.1], font)
        }
        None => (vec![title.to_string()], 14),
    }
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
    let width = 640 * cols as u32;
    let (lines, font) = fit_title(title, width);
    let size = (width, 420 * rows as u32 + 20 + 30 * lines.len() as u32);
    save_png(path, size, |root| {
        root.fill(&WHITE).map_err(plot_err)?;
        let mut body = root.clone();
        for line in &lines {
            body = body.titled(line, ("sans-serif", font)).map_err(plot_err)?;
        }
        for (area, panel) in body.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::fit_title;

    #[test]
    fn a_long_title_is_split_at_punctuation_and_a_short_one_kept() {
        let (lines, font) = fit_title("Task 1: reward", 640);
        assert_eq!((lines, font), (vec!["Task 1: reward".to_string()], 26));
        let long = "PPO2, Task 1, dynamics = paper: cumulative regret per permutation (5 sessions), ascending; \
                    dot: mean, bar: ± std / 2 (cf. paper 002 Fig. 3b)";
        let (lines, font) = fit_title(long, 640);
        assert_eq!(lines.len(), 2);
        assert_eq!(format!("{} {}", lines[0], lines[1]), long);
        assert!(lines.iter().all(|l| l.chars().count() as f64 * 0.5 * f64::from(font) <= 608.0), "{lines:?} at {font}");
    }
}
