//! Figures as data: what a chart shows, with no drawing library behind it. Envs describe the
//! figures of their evaluation metrics with these ([`crate::envs::evaluation::MetricsReport`]'s
//! `figures`), so that no env depends on plotters; [`crate::plot::draw`] turns one into a PNG.

/// A named line: (x, y, ± band half-width) points.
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
    /// Per series (by index), an inner band (x, low, high) drawn darker over its ± band, e.g. the
    /// mean's confidence interval inside ± std; empty or shorter than `series` for none.
    pub bands: Vec<Vec<(f64, f64, f64)>>,
    /// A horizontal reference line (y, legend label), e.g. the maximum reward.
    pub hline: Option<(f64, String)>,
    /// How the series are drawn.
    pub style: SeriesStyle,
}

/// A figure an env's metrics ask for.
#[derive(Clone, Debug)]
pub enum Figure {
    /// A grid of line charts, `cols` wide ([`crate::plot::panels_png`]).
    Panels {
        /// Figure title.
        title: String,
        /// Panels per row.
        cols: usize,
        /// The charts, row by row.
        panels: Vec<Panel>,
    },
    /// Values over an nx × ny grid of cells with a colour bar ([`crate::plot::heatmap_png`]).
    Heatmap {
        /// Figure title.
        title: String,
        /// x and y axis labels.
        labels: (String, String),
        /// Cells along x and y.
        cells: (usize, usize),
        /// x and y ranges the grid spans.
        ranges: ((f64, f64), (f64, f64)),
        /// One value per cell, row by row (NaN: no data).
        values: Vec<f64>,
        /// The colour bar's fixed range.
        bar: (f64, f64),
    },
    /// Groups of points in a square of ± `half_range` ([`crate::plot::scatter_png`]).
    Scatter {
        /// Figure title.
        title: String,
        /// x and y axis labels.
        labels: (String, String),
        /// Named point groups, coloured in order.
        groups: Vec<(String, Vec<(f64, f64)>)>,
        /// Half the side of the square shown.
        half_range: f64,
        /// A circle of this radius drawn as an outline, if any.
        outline: Option<f64>,
    },
}
