//! Error against a swept setting, one line per series (thesis Fig. 3.8: negative log-likelihood
//! against the number of previously seen tasks, one line per share of new-task data). Used by the
//! experiment report as well as the dashboard.

use plotters::prelude::*;

use super::common::{
    AXIS_DESC_PX, FRAME_COLOUR, Glyph, LegendEntry, PlotError, PlotSize, TICK_PX, check_finite,
    check_len, check_min_len, draw_legend, font, min_max, padded_range, render,
    title_and_legend_areas,
};
use super::palette::series_colour;

/// An error-lines plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorLinesPlot {
    /// The caption.
    pub title: String,
    /// The x axis description, e.g. `"previously seen tasks"`.
    pub x_label: String,
    /// The y axis description, e.g. `"nLL on held-out rows"`.
    pub y_label: String,
    /// One line per series, in palette order.
    pub series: Vec<ErrorSeries>,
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

/// Radius of the marker drawn at every point, pixels.
const MARKER_RADIUS: i32 = 4;

/// Renders the error-lines plot as an SVG document.
pub fn error_lines_svg(plot: &ErrorLinesPlot) -> Result<String, PlotError> {
    check_min_len("series", plot.series.len(), 1)?;
    for (i, s) in plot.series.iter().enumerate() {
        check_min_len(&format!("series[{i}].x"), s.x.len(), 1)?;
        check_len(&format!("series[{i}].y"), s.x.len(), s.y.len())?;
        check_finite(&format!("series[{i}].x"), &s.x)?;
        check_finite(&format!("series[{i}].y"), &s.y)?;
    }
    let all_x = plot.series.iter().flat_map(|s| s.x.iter().copied());
    let all_y = plot.series.iter().flat_map(|s| s.y.iter().copied());
    let (x_lo, x_hi) = min_max(all_x).map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
    let (y_lo, y_hi) = min_max(all_y).map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
    let legend: Vec<LegendEntry> = plot
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            label: s.name.clone(),
            glyph: Glyph::Line {
                colour: series_colour(i),
                width: 2,
                dashed: false,
                band: false,
            },
        })
        .collect();

    render(plot.size, "error-lines", &plot.title, |root| {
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
        for (i, s) in plot.series.iter().enumerate() {
            let colour = series_colour(i);
            let points = || s.x.iter().copied().zip(s.y.iter().copied());
            chart.draw_series(LineSeries::new(points(), colour.stroke_width(2)))?;
            chart.draw_series(points().map(|p| Circle::new(p, MARKER_RADIUS, colour.filled())))?;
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

#[cfg(test)]
mod tests;
