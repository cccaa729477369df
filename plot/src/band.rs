//! The predictive band plot (thesis Fig. 3.5/3.9): for one output and one or more tasks, over one
//! input with the others fixed, the predictive mean, a ±2σ band, the training rows, optionally
//! the true curve (dashed) and the new task's training rows highlighted. A [`BandFigure`] sets
//! several of them side by side, with the true functions a simulator knows.

use plotters::prelude::*;

use super::chart::{self, Axes, Chart, MARGIN, Y_LABEL_AREA};
use super::common::{Area, BAND_OPACITY, PlotError, PlotSize, render};
use super::legend::{Stroke, draw_legend, title_and_legend_areas};
use super::palette::series_colour;
use legend::legend_entries;
use validate::validate;

/// Everything a band plot shows. `grid` is the chosen input's values; every series' `mean`,
/// `variance` and `truth` are given on that grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BandPlot {
    /// The caption, e.g. `"c4 for task 430g over p1 (p2 = 1.5 bar)"`.
    pub title: String,
    /// The x axis description with its unit, e.g. `"p1 [bar]"`.
    pub x_label: String,
    /// The y axis description with its unit, e.g. `"c4 [m]"`.
    pub y_label: String,
    /// The chosen input's values, strictly increasing, at least two.
    pub grid: Vec<f64>,
    /// One entry per task, drawn in palette order.
    pub series: Vec<BandSeries>,
    /// Pixel size and viewBox.
    pub size: PlotSize,
}

/// One task's curve, band and points.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BandSeries {
    /// The task's name, used in the legend.
    pub task: String,
    /// Predictive mean on the grid.
    pub mean: Vec<f64>,
    /// Predictive variance on the grid (≥ 0); the band is `mean ± 2·sqrt(variance)`.
    pub variance: Vec<f64>,
    /// The true function on the grid, when known (simulated data); drawn dashed.
    pub truth: Option<Vec<f64>>,
    /// The task's training rows: the chosen input's values...
    pub train_x: Vec<f64>,
    /// ...and the output's values, parallel to `train_x`. Rows outside the grid's range are left out.
    pub train_y: Vec<f64>,
    /// Marks the task a model was adapted to: its training rows are drawn larger, ringed in black.
    pub new_task: bool,
    /// Values of the chosen input suggested to measure next for this task, in order: drawn on
    /// its mean as white dots ringed in black, numbered from 1.
    pub suggested_x: Vec<f64>,
    /// The palette entry to draw in; `None` takes the series' position. Passing the task's index
    /// in the model keeps a task's colour the same in every plot, whichever tasks are drawn.
    pub palette_index: Option<usize>,
}

impl BandSeries {
    fn colour(&self, position: usize) -> RGBColor {
        series_colour(self.palette_index.unwrap_or(position))
    }
}

/// Radius of an ordinary training marker, pixels.
pub const TRAIN_RADIUS: i32 = 3;
/// Radius of a highlighted (new-task) training marker, pixels.
pub const NEW_TASK_RADIUS: i32 = 5;

/// The axes of a validated plot.
pub(crate) struct Ranges {
    x: (f64, f64),
    y: (f64, f64),
    /// Whether `y` was fixed by the caller, so that drawn values are moved onto its edges.
    fixed: bool,
}

/// Renders the band plot as an SVG document.
pub fn band_svg(plot: &BandPlot) -> Result<String, PlotError> {
    let ranges = validate(plot, &[], None)?;
    let legend = legend_entries(plot, &[]);
    render(plot.size, "band", &plot.title, |root| {
        let (area, legend_area) = title_and_legend_areas(root, &plot.title, &legend)?;
        draw(&area, plot, &[], &ranges)?;
        if let Some(legend_area) = legend_area {
            draw_legend(&legend_area, &legend)?;
        }
        Ok(())
    })
}

/// The colour of the true curve of `truth`, and whether it is one of the series' own.
fn truth_colour(plot: &BandPlot, truth: &TrueCurve) -> (RGBColor, bool) {
    match plot.series.iter().position(|s| s.task == truth.task) {
        Some(i) => (plot.series[i].colour(i), true),
        None => (
            truth
                .palette_index
                .map_or(RGBColor(0x77, 0x77, 0x77), series_colour),
            false,
        ),
    }
}

/// Draws the chart of one plot (no title, no legend) on `area`.
fn draw(
    area: &Area<'_>,
    plot: &BandPlot,
    truths: &[TrueCurve],
    ranges: &Ranges,
) -> Result<(), PlotError> {
    let (x_lo, x_hi) = ranges.x;
    let (y_lo, y_hi) = ranges.y;
    let mut chart = chart::build(area, (ranges.x, ranges.y), MARGIN, Y_LABEL_AREA)?;
    let axes = Axes {
        x_label: &plot.x_label,
        y_label: Some(&plot.y_label),
        whole_x: None,
    };
    chart::mesh(&mut chart, &axes)?;
    // On a fixed axis, what lies beyond it is drawn on its edge.
    let onto = |(x, y): (f64, f64)| {
        if ranges.fixed {
            (x, y.clamp(y_lo, y_hi))
        } else {
            (x, y)
        }
    };
    let on_grid = |values: &[f64]| -> Vec<(f64, f64)> {
        plot.grid
            .iter()
            .copied()
            .zip(values.iter().copied())
            .map(onto)
            .collect()
    };

    // Bands first, so every line and marker stays visible on top of them.
    for (i, s) in plot.series.iter().enumerate() {
        let colour = s.colour(i);
        chart.draw_series(std::iter::once(Polygon::new(
            band_polygon(&plot.grid, &s.mean, &s.variance)
                .into_iter()
                .map(onto)
                .collect::<Vec<_>>(),
            colour.mix(BAND_OPACITY).filled(),
        )))?;
    }
    for truth in truths {
        let (colour, own) = truth_colour(plot, truth);
        let points = truth
            .x
            .iter()
            .copied()
            .zip(truth.y.iter().copied())
            .filter(|(x, _)| (x_lo..=x_hi).contains(x))
            .map(onto)
            .collect();
        let stroke = if own { Stroke::Dashed } else { Stroke::Dotted };
        draw_curve(&mut chart, points, colour, stroke)?;
    }
    for (i, s) in plot.series.iter().enumerate() {
        let colour = s.colour(i);
        if let Some(truth) = &s.truth {
            draw_curve(&mut chart, on_grid(truth), colour, Stroke::Dashed)?;
        }
        // The new task's line is the one a reader looks for: a little heavier.
        chart.draw_series(LineSeries::new(
            on_grid(&s.mean),
            colour.stroke_width(if s.new_task { 3 } else { 2 }),
        ))?;
    }
    for (i, s) in plot.series.iter().enumerate() {
        let colour = s.colour(i);
        let points = s
            .train_x
            .iter()
            .copied()
            .zip(s.train_y.iter().copied())
            .filter(|(x, y)| {
                (x_lo..=x_hi).contains(x) && (!ranges.fixed || (y_lo..=y_hi).contains(y))
            });
        if s.new_task {
            for p in points {
                chart.draw_series([
                    Circle::new(p, NEW_TASK_RADIUS, colour.filled()),
                    Circle::new(p, NEW_TASK_RADIUS, BLACK.stroke_width(2)),
                ])?;
            }
        } else {
            chart.draw_series(
                points.map(|p| Circle::new(p, TRAIN_RADIUS, colour.mix(0.85).filled())),
            )?;
        }
    }
    for s in &plot.series {
        for (k, &x) in s.suggested_x.iter().enumerate() {
            // On the grid's value nearest to it (a suggestion's candidates are the grid).
            let Some(at) = (0..plot.grid.len()).min_by(|&a, &b| {
                (plot.grid[a] - x)
                    .abs()
                    .total_cmp(&(plot.grid[b] - x).abs())
            }) else {
                continue;
            };
            let p = onto((x, s.mean[at]));
            if !(x_lo..=x_hi).contains(&x) {
                continue;
            }
            chart.draw_series([
                Circle::new(p, NEW_TASK_RADIUS + 1, WHITE.filled()),
                Circle::new(p, NEW_TASK_RADIUS + 1, BLACK.stroke_width(2)),
            ])?;
            chart.draw_series(std::iter::once(
                EmptyElement::at(p)
                    + Text::new(
                        format!("{}", k + 1),
                        (NEW_TASK_RADIUS + 3, -(2 * NEW_TASK_RADIUS + 6)),
                        ("sans-serif", 13).into_font().color(&BLACK),
                    ),
            ))?;
        }
    }
    chart::frame(&mut chart, (ranges.x, ranges.y))
}

/// A true function: dashed for the plotted task, dotted for one shown for comparison.
fn draw_curve(
    chart: &mut Chart<'_, '_>,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    stroke: Stroke,
) -> Result<(), PlotError> {
    match stroke {
        Stroke::Dotted => {
            chart.draw_series(DottedLineSeries::new(points, 2, 4, move |c| {
                Circle::new(c, 1, colour.filled())
            }))?;
        }
        Stroke::Dashed | Stroke::Solid => {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, colour.stroke_width(1)))?;
        }
    }
    Ok(())
}

/// The band's outline: the upper edge left to right, then the lower edge right to left, so the
/// polygon has exactly `2 · grid.len()` vertices.
fn band_polygon(grid: &[f64], mean: &[f64], variance: &[f64]) -> Vec<(f64, f64)> {
    let half_width = |v: f64| 2.0 * v.max(0.0).sqrt();
    let upper = grid
        .iter()
        .zip(mean.iter().zip(variance))
        .map(|(&x, (&m, &v))| (x, m + half_width(v)));
    let lower = grid
        .iter()
        .zip(mean.iter().zip(variance))
        .rev()
        .map(|(&x, (&m, &v))| (x, m - half_width(v)));
    upper.chain(lower).collect()
}

mod figure;
mod legend;
mod validate;

pub use figure::{BandFigure, BandPanel, TrueCurve, band_figure_svg};

#[cfg(test)]
mod tests;
