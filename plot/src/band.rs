//! The predictive band plot (thesis Fig. 3.5/3.9): for one output and one or more tasks, over one
//! input with the others fixed, the predictive mean, a ±2σ band, the training rows, optionally
//! the true curve (dashed) and the new task's training rows highlighted.

use plotters::prelude::*;

use super::common::{
    AXIS_DESC_PX, BAND_OPACITY, FRAME_COLOUR, Glyph, LegendEntry, PlotError, PlotSize, TICK_PX,
    check_finite, check_len, check_min_len, draw_legend, font, min_max, padded_range, render,
    title_and_legend_areas,
};
use super::palette::series_colour;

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

/// Renders the band plot as an SVG document.
pub fn band_svg(plot: &BandPlot) -> Result<String, PlotError> {
    let (x_lo, x_hi) = validate(plot)?;
    let (y_lo, y_hi) = y_range(plot, x_lo, x_hi);
    let legend = legend_entries(plot);
    render(plot.size, "band", &plot.title, |root| {
        let (area, legend_area) = title_and_legend_areas(root, &plot.title, &legend)?;
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(68)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
        chart
            .configure_mesh()
            .x_desc(plot.x_label.as_str())
            .y_desc(plot.y_label.as_str())
            .label_style(font(TICK_PX))
            .axis_desc_style(font(AXIS_DESC_PX))
            .light_line_style(RGBColor(0xF0, 0xF0, 0xF0))
            .bold_line_style(RGBColor(0xDD, 0xDD, 0xDD))
            .draw()?;

        // Bands first, so every line and marker stays visible on top of them.
        for (i, s) in plot.series.iter().enumerate() {
            let colour = s.colour(i);
            chart.draw_series(std::iter::once(Polygon::new(
                band_polygon(&plot.grid, &s.mean, &s.variance),
                colour.mix(BAND_OPACITY).filled(),
            )))?;
        }
        for (i, s) in plot.series.iter().enumerate() {
            let colour = s.colour(i);
            if let Some(truth) = &s.truth {
                chart.draw_series(DashedLineSeries::new(
                    plot.grid.iter().copied().zip(truth.iter().copied()),
                    7,
                    5,
                    colour.stroke_width(1),
                ))?;
            }
            // The new task's line is the one a reader looks for: a little heavier.
            chart.draw_series(LineSeries::new(
                plot.grid.iter().copied().zip(s.mean.iter().copied()),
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
                .filter(|(x, _)| (x_lo..=x_hi).contains(x));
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
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x_lo, y_lo), (x_hi, y_hi)],
            FRAME_COLOUR.stroke_width(1),
        )))?;
        if let Some(legend_area) = legend_area {
            draw_legend(&legend_area, &legend)?;
        }
        Ok(())
    })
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

/// Checks every field and returns the x range (the grid's ends).
fn validate(plot: &BandPlot) -> Result<(f64, f64), PlotError> {
    let n = plot.grid.len();
    check_min_len("grid", n, 2)?;
    check_finite("grid", &plot.grid)?;
    if plot.grid.windows(2).any(|w| w[1] <= w[0]) {
        return Err(PlotError::Invalid(
            "grid must be strictly increasing".to_string(),
        ));
    }
    check_min_len("series", plot.series.len(), 1)?;
    for (i, s) in plot.series.iter().enumerate() {
        let field = |name: &str| format!("series[{i}].{name}");
        check_len(&field("mean"), n, s.mean.len())?;
        check_finite(&field("mean"), &s.mean)?;
        check_len(&field("variance"), n, s.variance.len())?;
        check_finite(&field("variance"), &s.variance)?;
        if s.variance.iter().any(|&v| v < 0.0) {
            return Err(PlotError::Invalid(format!(
                "{} must not be negative",
                field("variance")
            )));
        }
        if let Some(truth) = &s.truth {
            check_len(&field("truth"), n, truth.len())?;
            check_finite(&field("truth"), truth)?;
        }
        check_len(&field("train_y"), s.train_x.len(), s.train_y.len())?;
        check_finite(&field("train_x"), &s.train_x)?;
        check_finite(&field("train_y"), &s.train_y)?;
    }
    Ok((plot.grid[0], plot.grid[n - 1]))
}

/// The y range: everything drawn (band edges, truth, the training rows inside the x range),
/// padded.
fn y_range(plot: &BandPlot, x_lo: f64, x_hi: f64) -> (f64, f64) {
    let values = plot.series.iter().flat_map(|s| {
        let band = band_polygon(&plot.grid, &s.mean, &s.variance)
            .into_iter()
            .map(|(_, y)| y);
        let truth = s.truth.iter().flatten().copied();
        let train = s
            .train_x
            .iter()
            .zip(&s.train_y)
            .filter(move |(x, _)| (x_lo..=x_hi).contains(*x))
            .map(|(_, &y)| y);
        band.chain(truth).chain(train)
    });
    // validate() guarantees at least one series with at least two grid points.
    let (lo, hi) = min_max(values).unwrap_or((0.0, 1.0));
    padded_range(lo, hi)
}

fn legend_entries(plot: &BandPlot) -> Vec<LegendEntry> {
    let mut entries: Vec<LegendEntry> = plot
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            label: if s.new_task {
                format!("{} (new): mean ± 2σ", s.task)
            } else {
                format!("{}: mean ± 2σ", s.task)
            },
            glyph: Glyph::Line {
                colour: s.colour(i),
                width: 2,
                dashed: false,
                band: true,
            },
        })
        .collect();
    if plot.series.iter().any(|s| s.truth.is_some()) {
        entries.push(LegendEntry {
            label: "true function".to_string(),
            glyph: Glyph::Line {
                colour: BLACK,
                width: 1,
                dashed: true,
                band: false,
            },
        });
    }
    if plot
        .series
        .iter()
        .any(|s| !s.new_task && !s.train_x.is_empty())
    {
        entries.push(LegendEntry {
            label: "training points".to_string(),
            glyph: Glyph::Marker {
                colour: RGBColor(0x77, 0x77, 0x77),
                radius: TRAIN_RADIUS,
                ring: false,
            },
        });
    }
    if plot
        .series
        .iter()
        .any(|s| s.new_task && !s.train_x.is_empty())
    {
        entries.push(LegendEntry {
            label: "new-task points".to_string(),
            glyph: Glyph::Marker {
                colour: RGBColor(0x77, 0x77, 0x77),
                radius: NEW_TASK_RADIUS,
                ring: true,
            },
        });
    }
    entries
}

#[cfg(test)]
mod tests;
