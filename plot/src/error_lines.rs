//! Error against a swept setting, one line per series (thesis Fig. 3.8: negative log-likelihood
//! against the number of previously seen tasks, one line per share of new-task data). The
//! experiment report sets two of them, nLL and RMSE, side by side in an [`ErrorLinesFigure`].

use super::common::{PlotError, PlotSize};
use super::palette::series_colour;
use super::xy::{self, Line, Lines};

/// An error-lines plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorLinesPlot {
    /// The caption.
    pub title: String,
    /// The x axis description, e.g. `"previously seen tasks"`. An x of whole numbers only gets
    /// whole-number ticks.
    pub x_label: String,
    /// The y axis description, e.g. `"nLL on held-out rows"`.
    pub y_label: String,
    /// One line per series, in palette order.
    pub series: Vec<ErrorSeries>,
    /// Clip the y axis above the bulk of the values, for a metric of which one value can be off by
    /// orders of magnitude (the nLL of an overconfident fit): the axis spans at least this much
    /// above the lowest value, the values above its end sit on the top edge as triangles labelled
    /// with their value, and the y description says "(axis clipped)". `None`: the axis spans every
    /// value.
    pub clip_span: Option<f64>,
    /// Pixel size and viewBox.
    pub size: PlotSize,
}

/// One line: its legend name and its points, drawn in the given order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorSeries {
    /// Legend label, e.g. `"10 %"`.
    pub name: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values, parallel to `x`.
    pub y: Vec<f64>,
}

/// Error-lines plots side by side in one SVG (the nLL and the RMSE of one method), with one
/// legend for all.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorLinesFigure {
    /// The heading over the panels, also the document's accessible name.
    pub title: String,
    /// The panels, left to right, then top to bottom; all of one size.
    pub panels: Vec<ErrorLinesPlot>,
    /// Panels per row, at least 1.
    pub columns: usize,
}

/// Radius of the marker drawn at every point, pixels.
const MARKER_RADIUS: i32 = 4;

fn lines(plot: &ErrorLinesPlot) -> Lines<'_> {
    Lines {
        kind: "error-lines",
        title: &plot.title,
        x_label: &plot.x_label,
        y_label: &plot.y_label,
        lines: plot
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| Line {
                name: &s.name,
                x: &s.x,
                y: &s.y,
                colour: series_colour(i),
                width: 2,
                marker: MARKER_RADIUS,
            })
            .collect(),
        clip_span: plot.clip_span,
        size: plot.size,
    }
}

/// Renders the error-lines plot as an SVG document.
pub fn error_lines_svg(plot: &ErrorLinesPlot) -> Result<String, PlotError> {
    xy::svg(&lines(plot))
}

/// Renders the panels of an error-lines figure as one SVG document.
pub fn error_lines_figure_svg(figure: &ErrorLinesFigure) -> Result<String, PlotError> {
    let panels: Vec<Lines<'_>> = figure.panels.iter().map(lines).collect();
    xy::figure_svg(&figure.title, figure.columns, &panels)
}

#[cfg(test)]
mod tests;
