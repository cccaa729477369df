//! SVG plots of multi-task Gaussian process models and of the data they learn from, drawn with
//! plotters' SVG backend (text becomes `<text font-family="sans-serif">`, so no font files are
//! needed). The dashboard serves them and the experiment report writes them, so a figure of one
//! kind looks the same wherever it appears.
//!
//! Several plots of one kind can share one SVG as the thesis sets its figures ([`BandFigure`],
//! [`ErrorLinesFigure`]): a heading, the panels in rows, one legend for all.
//!
//! Each plot is a pure function from a plain input struct (`Vec<f64>` and `String` only) to an
//! SVG document with a fixed `viewBox="0 0 width height"`. Invalid input — NaN, mismatched
//! lengths, empty lists — is a [`PlotError`], never a panic. Colours are colour-blind safe: the
//! Okabe–Ito palette for series, viridis for the heat map ([`palette`]).

#![warn(missing_docs)]

mod band;
mod chart;
mod common;
mod error_lines;
mod features;
mod figure;
mod legend;
pub mod palette;
mod scatter;
mod similarity;
mod xy;

pub use band::{
    BandFigure, BandPanel, BandPlot, BandSeries, NEW_TASK_RADIUS, TRAIN_RADIUS, TrueCurve,
    band_figure_svg, band_svg,
};
pub use common::{AXIS_PADDING, BAND_OPACITY, FRAME_COLOUR, MAX_MAGNITUDE, PlotError, PlotSize};
pub use error_lines::{
    ErrorLinesFigure, ErrorLinesPlot, ErrorSeries, error_lines_figure_svg, error_lines_svg,
};
pub use features::{FeaturesPlot, TaskFeatures, features_svg};
pub use scatter::{ScatterPlot, ScatterSeries, scatter_svg};
pub use similarity::{MAX_TASKS_WITH_VALUES, SimilarityPlot, similarity_svg};

#[cfg(test)]
mod svg_reading;
#[cfg(test)]
mod tests;
