//! Lines and markers of several series over one x axis, the drawing behind [`crate::error_lines_svg`]
//! and [`crate::scatter_svg`]: the series' checks, the axes (optionally clipped above the bulk of
//! the values), the lines, the markers, off-scale values as labelled triangles, and the legend.

use std::ops::Range;

use plotters::prelude::*;

use super::chart::{self, Axes, MARGIN, Y_LABEL_AREA};
use super::common::{
    Area, PlotError, PlotSize, TICK_PX, TITLE_PX, check_finite, check_len, check_min_len, font,
    min_max, padded_range, render,
};
use super::figure::render_figure;
use super::legend::{Glyph, LegendEntry, Stroke, draw_legend, title_and_legend_areas, union};

/// One series as drawn.
pub(crate) struct Line<'p> {
    pub name: &'p str,
    pub x: &'p [f64],
    pub y: &'p [f64],
    pub colour: RGBColor,
    /// Pixels of the line through the points in the given order; 0 draws none.
    pub width: u32,
    /// Radius of the marker at every point, pixels.
    pub marker: i32,
}

/// A plot of lines.
pub(crate) struct Lines<'p> {
    pub kind: &'static str,
    pub title: &'p str,
    pub x_label: &'p str,
    pub y_label: &'p str,
    pub lines: Vec<Line<'p>>,
    /// See `ErrorLinesPlot::clip_span`.
    pub clip_span: Option<f64>,
    pub size: PlotSize,
}

/// The axes of checked lines.
struct Ranges {
    x: (f64, f64),
    y: (f64, f64),
    /// Some value lies above `y`: the axis is clipped.
    clipped: bool,
    /// Every x is a whole number.
    whole_x: bool,
}

fn validate(plot: &Lines<'_>) -> Result<Ranges, PlotError> {
    check_min_len("series", plot.lines.len(), 1)?;
    for (i, s) in plot.lines.iter().enumerate() {
        check_min_len(&format!("series[{i}].x"), s.x.len(), 1)?;
        check_len(&format!("series[{i}].y"), s.x.len(), s.y.len())?;
        check_finite(&format!("series[{i}].x"), s.x)?;
        check_finite(&format!("series[{i}].y"), s.y)?;
    }
    let all_x = || plot.lines.iter().flat_map(|s| s.x.iter().copied());
    let all_y = plot.lines.iter().flat_map(|s| s.y.iter().copied());
    let x = min_max(all_x()).map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
    let (y, clipped) = match plot.clip_span {
        Some(span) => {
            let (range, clipped) = clipped(all_y, span);
            ((range.start, range.end), clipped)
        }
        None => (
            min_max(all_y).map_or((0.0, 1.0), |(a, b)| padded_range(a, b)),
            false,
        ),
    };
    Ok(Ranges {
        x,
        y,
        clipped,
        whole_x: all_x().all(|v| v.fract() == 0.0),
    })
}

/// A y range for values of which a few may be off by orders of magnitude (one overconfident fit
/// gives a mean nLL in the thousands where the rest are near −5): padded over the values up to
/// `max(q₇₅ + 3·(q₇₅ − min), min + min_span)`, and whether some value lies above that (drawn
/// clipped at the top). `min_span` keeps ordinary spreads whole when the bulk is tight.
pub(crate) fn clipped(values: impl IntoIterator<Item = f64>, min_span: f64) -> (Range<f64>, bool) {
    let mut v: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
    let padded = |v: &[f64]| {
        let (lo, hi) = min_max(v.iter().copied()).map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
        lo..hi
    };
    if v.len() < 4 {
        return (padded(&v), false);
    }
    v.sort_by(f64::total_cmp);
    let (lo, q75) = (v[0], v[(3 * (v.len() - 1)) / 4]);
    let cap = (q75 + 3.0 * (q75 - lo)).max(lo + min_span);
    let clipped = v.last().is_some_and(|&hi| hi > cap);
    v.retain(|&x| x <= cap);
    (padded(&v), clipped)
}

fn legend_entries(plot: &Lines<'_>) -> Vec<LegendEntry> {
    plot.lines
        .iter()
        .map(|s| LegendEntry {
            label: s.name.to_string(),
            glyph: if s.width > 0 {
                Glyph::Line {
                    colour: s.colour,
                    width: s.width,
                    stroke: Stroke::Solid,
                    band: false,
                }
            } else {
                Glyph::Marker {
                    colour: s.colour,
                    radius: s.marker,
                    ring: false,
                }
            },
        })
        .collect()
}

/// The y label, saying so when the axis is clipped.
fn y_label(plot: &Lines<'_>, ranges: &Ranges) -> String {
    if ranges.clipped {
        format!("{} (axis clipped)", plot.y_label)
    } else {
        plot.y_label.to_string()
    }
}

/// Renders one plot of lines as an SVG document.
pub(crate) fn svg(plot: &Lines<'_>) -> Result<String, PlotError> {
    let ranges = validate(plot)?;
    let legend = legend_entries(plot);
    render(plot.size, plot.kind, plot.title, |root| {
        let (area, legend_area) = title_and_legend_areas(root, plot.title, &legend)?;
        draw(&area, plot, &ranges)?;
        if let Some(legend_area) = legend_area {
            draw_legend(&legend_area, &legend)?;
        }
        Ok(())
    })
}

/// Renders plots of lines side by side as one SVG document.
pub(crate) fn figure_svg(
    title: &str,
    columns: usize,
    panels: &[Lines<'_>],
) -> Result<String, PlotError> {
    let ranges = panels
        .iter()
        .enumerate()
        .map(|(i, p)| validate(p).map_err(|e| e.in_panel(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let legend = union(panels.iter().map(legend_entries));
    let cells: Vec<PlotSize> = panels.iter().map(|p| p.size).collect();
    let kind = panels.first().map_or("lines", |p| p.kind);
    render_figure(kind, title, columns, &cells, &legend, |i, cell| {
        let area = cell.titled(panels[i].title, font(TITLE_PX))?;
        draw(&area, &panels[i], &ranges[i])
    })
}

/// Draws the chart of one plot (no title, no legend) on `area`.
fn draw(area: &Area<'_>, plot: &Lines<'_>, ranges: &Ranges) -> Result<(), PlotError> {
    let mut chart = chart::build(area, (ranges.x, ranges.y), MARGIN, Y_LABEL_AREA)?;
    let y_label = y_label(plot, ranges);
    let axes = Axes {
        x_label: plot.x_label,
        y_label: Some(&y_label),
        whole_x: ranges.whole_x.then_some(ranges.x),
    };
    chart::mesh(&mut chart, &axes)?;
    let top = ranges.y.1;
    for (k, s) in plot.lines.iter().enumerate() {
        let points = || s.x.iter().copied().zip(s.y.iter().copied());
        if s.width > 0 {
            chart.draw_series(LineSeries::new(
                points().map(|(x, y)| (x, y.min(top))),
                s.colour.stroke_width(s.width),
            ))?;
        }
        chart.draw_series(
            points()
                .filter(|p| p.1 <= top)
                .map(|p| Circle::new(p, s.marker, s.colour.filled())),
        )?;
        // Off-scale values sit on the top edge as triangles labelled with their value; the labels
        // of one series are a row below those of the series before, so they do not cover
        // each other.
        chart.draw_series(points().filter(|p| p.1 > top).map(|(x, y)| {
            EmptyElement::at((x, top))
                + TriangleMarker::new((0, 0), 6, s.colour.filled())
                + Text::new(
                    format!("{y:.3e}"),
                    (8, 2 + 12 * k as i32),
                    font(TICK_PX - 1.0),
                )
        }))?;
    }
    chart::frame(&mut chart, (ranges.x, ranges.y))
}

#[cfg(test)]
mod tests {
    use super::clipped;

    #[test]
    fn an_outlying_mean_is_clipped_and_ordinary_spreads_are_not() {
        let typical = [-5.9, -5.7, -5.6, -5.5, -5.2, -4.9, -0.1, 6.9];
        let (range, clip) = clipped(typical, 20.0);
        assert!(!clip);
        assert!(range.start < -5.9 && range.end > 6.9);

        let with_outlier = typical.iter().copied().chain([10461.4, 118.1]);
        let (range, clip) = clipped(with_outlier, 20.0);
        assert!(clip);
        assert!(
            range.end > 6.9 && range.end < 20.0,
            "the axis ends past the bulk, not at {}",
            range.end
        );
        assert!(range.start < -5.9);
    }
}
