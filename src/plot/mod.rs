//! PNG figures (plotters, bitmap backend): histograms and learning curves. Text uses DejaVu Sans
//! from Debian's fonts-dejavu-core (installed by scripts/setup.sh).
//!
//! Files: `mod.rs` (the font, the chart frame, tick labels, colours and legend every figure
//! shares, and [`draw`] for the figures envs describe as data, [`crate::figure`]), `lines.rs` (lines with ± bands or error bars: [`lines_png`], grids of [`Panel`]s with
//! [`panels_png`]), `distributions.rs` (histograms: [`histogram_png`], [`histogram_panels_png`];
//! the [`heatmap_png`] of values over a grid; the [`scatter_png`] of point groups).

mod distributions;
mod lines;

use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::Figure;
use crate::{Error, Result};

pub use crate::figure::{NamedLine, Panel, SeriesStyle};
pub use distributions::{heatmap_png, histogram_panels_png, histogram_png, scatter_png, HistogramPanel};
pub use lines::{lines_png, panels_png};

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

/// Draws a figure of `size` pixels with `draw` in memory, then writes it to `path` as a PNG
/// atomically ([`crate::files::write_atomic`]): a full disk leaves the previous figure whole,
/// never half a PNG, and the error names the file it could not write.
fn save_png(
    path: &std::path::Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    use image::ImageEncoder;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(plot_err)?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
        .map_err(plot_err)?;
    crate::files::write_atomic(path, &png)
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
/// The legend every chart here draws: a translucent white box with a black border, 15 px text,
/// at `position` (plotters' default corner when None).
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, position: Option<SeriesLabelPosition>) -> Result<()> {
    let mut labels = chart.configure_series_labels();
    if let Some(p) = position {
        labels.position(p);
    }
    labels.background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 15)).draw().map_err(plot_err)
}

/// Draws `figure` into the PNG file `path`.
///
/// # Errors
/// Drawing or writing failed; a figure without panels.
pub fn draw(path: &std::path::Path, figure: &Figure) -> Result<()> {
    match figure {
        Figure::Panels { title, cols, panels } => panels_png(path, title, *cols, panels),
        Figure::Heatmap { title, labels, cells, ranges, values, bar } => {
            heatmap_png(path, title, (&labels.0, &labels.1), *cells, *ranges, values, *bar)
        }
        Figure::Scatter { title, labels, groups, half_range, outline } => {
            scatter_png(path, title, (&labels.0, &labels.1), groups, *half_range, *outline)
        }
    }
}
