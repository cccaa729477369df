//! Band plots side by side, with the true functions a simulator knows at points of its own.

use super::legend::legend_entries;
use super::validate::validate;
use crate::BandPlot;
use crate::common::{PlotError, PlotSize, TITLE_PX, font, min_max, padded_range};
use crate::figure::render_figure;
use crate::legend::union;

/// Band plots side by side in one SVG (thesis Fig. 3.9: the new task's posterior once per number
/// of previously seen tasks), with one legend for all.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BandFigure {
    /// The heading over the panels, also the document's accessible name.
    pub title: String,
    /// The panels, left to right, then top to bottom; all of one size (each panel's `size`).
    pub panels: Vec<BandPanel>,
    /// Panels per row, at least 1.
    pub columns: usize,
    /// One y axis for every panel, spanning the true functions of all of them (padded); what lies
    /// outside it is drawn on its edge, since a band far wider than the data would otherwise
    /// flatten every curve. `false`: each panel spans what it draws.
    pub truth_axis: bool,
}

/// One panel of a [`BandFigure`]: a band plot and the true functions known apart from its grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BandPanel {
    /// The plot; its title is the panel's caption.
    pub plot: BandPlot,
    /// True functions at points of their own (a simulator's sweep, not the grid).
    pub truths: Vec<TrueCurve>,
}

/// A task's true function at points of its own. The truth of a task among the plot's series is
/// drawn dashed in its colour, as [`crate::BandSeries::truth`]; that of any other task (shown for
/// comparison, such as the previously seen tasks of thesis Fig. 3.9) dotted, with a legend entry
/// of its own.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrueCurve {
    /// The task's name.
    pub task: String,
    /// The input's values, in drawing order; points outside the grid's range are left out.
    pub x: Vec<f64>,
    /// The function's values, parallel to `x`.
    pub y: Vec<f64>,
    /// The palette entry of a task that is not among the series (`None`: grey).
    pub palette_index: Option<usize>,
}

/// Renders the panels of a band figure as one SVG document.
pub fn band_figure_svg(figure: &BandFigure) -> Result<String, PlotError> {
    let y_range = if figure.truth_axis {
        let values = figure.panels.iter().flat_map(|p| {
            let own = p.plot.series.iter().flat_map(|s| s.truth.iter().flatten());
            own.chain(p.truths.iter().flat_map(|t| &t.y)).copied()
        });
        // An infinite value is the panel's error to report, below.
        let finite = values.filter(|v| v.is_finite());
        let (lo, hi) = min_max(finite).ok_or_else(|| {
            PlotError::Invalid("truth_axis needs at least one true function".to_string())
        })?;
        Some(padded_range(lo, hi))
    } else {
        None
    };
    let ranges = figure
        .panels
        .iter()
        .enumerate()
        .map(|(i, p)| validate(&p.plot, &p.truths, y_range).map_err(|e| e.in_panel(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let legend = union(
        figure
            .panels
            .iter()
            .map(|p| legend_entries(&p.plot, &p.truths)),
    );
    let cells: Vec<PlotSize> = figure.panels.iter().map(|p| p.plot.size).collect();
    render_figure(
        "band",
        &figure.title,
        figure.columns,
        &cells,
        &legend,
        |i, cell| {
            let panel = &figure.panels[i];
            let area = cell.titled(&panel.plot.title, font(TITLE_PX))?;
            super::draw(&area, &panel.plot, &panel.truths, &ranges[i])
        },
    )
}
