//! The legend column: a small picture and a label per row, sized to the longest label.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::common::{Area, BAND_OPACITY, LEGEND_PX, PlotError, TITLE_PX, font, text_width};

/// Splits off the title strip and, when `legend` is not empty, a right-hand legend column sized to
/// its longest label. Returns (plot area, legend area).
pub(crate) fn title_and_legend_areas<'a>(
    root: &Area<'a>,
    title: &str,
    legend: &[LegendEntry],
) -> Result<(Area<'a>, Option<Area<'a>>), PlotError> {
    let body = root.titled(title, font(TITLE_PX))?;
    if legend.is_empty() {
        return Ok((body, None));
    }
    let (width, _) = body.dim_in_pixel();
    // min, not clamp: clamp panics when a narrow plot makes the bounds cross.
    let legend_width = legend_width(legend).min(0.4 * width as f64) as u32;
    let (plot, legend_area) = body.split_horizontally(width.saturating_sub(legend_width));
    Ok((plot, Some(legend_area)))
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stroke {
    Solid,
    /// A true function of the plotted task.
    Dashed,
    /// A true function of a task shown for comparison only.
    Dotted,
}

/// What a legend entry's small picture shows.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Glyph {
    /// A line, optionally over a translucent band of the same colour.
    Line {
        colour: RGBColor,
        width: u32,
        stroke: Stroke,
        band: bool,
    },
    /// A filled dot, optionally ringed in black (highlighted points).
    Marker {
        colour: RGBColor,
        radius: i32,
        ring: bool,
    },
}

/// One legend row.
#[derive(Debug, Clone)]
pub(crate) struct LegendEntry {
    pub label: String,
    pub glyph: Glyph,
}

/// The rows of several panels' legends, each label once, in the order they first appear.
pub(crate) fn union(legends: impl IntoIterator<Item = Vec<LegendEntry>>) -> Vec<LegendEntry> {
    let mut all: Vec<LegendEntry> = Vec::new();
    for entry in legends.into_iter().flatten() {
        if !all.iter().any(|e| e.label == entry.label) {
            all.push(entry);
        }
    }
    all
}

/// The width of a legend column for `entries`: room for the glyph and the longest label.
pub(crate) fn legend_width(entries: &[LegendEntry]) -> f64 {
    let longest = entries
        .iter()
        .map(|e| text_width(&e.label, LEGEND_PX))
        .fold(0.0, f64::max);
    (longest + 48.0).max(90.0)
}

const LEGEND_ROW: i32 = 22;

/// Draws the legend rows top-down into `area` (pixel coordinates of that area).
pub(crate) fn draw_legend(area: &Area<'_>, entries: &[LegendEntry]) -> Result<(), PlotError> {
    let style = font(LEGEND_PX)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (row, entry) in entries.iter().enumerate() {
        let y = 24 + row as i32 * LEGEND_ROW;
        let (x0, x1) = (8, 32);
        match entry.glyph {
            Glyph::Line {
                colour,
                width,
                stroke,
                band,
            } => {
                if band {
                    area.draw(&Rectangle::new(
                        [(x0, y - 7), (x1, y + 7)],
                        colour.mix(BAND_OPACITY).filled(),
                    ))?;
                }
                let style = colour.stroke_width(width);
                match stroke {
                    Stroke::Solid => {
                        area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))?;
                    }
                    Stroke::Dashed => {
                        area.draw(&PathElement::new(vec![(x0, y), (x0 + 9, y)], style))?;
                        area.draw(&PathElement::new(vec![(x1 - 9, y), (x1, y)], style))?;
                    }
                    Stroke::Dotted => {
                        for x in (x0..=x1).step_by(6) {
                            area.draw(&Circle::new((x, y), 1, colour.filled()))?;
                        }
                    }
                }
            }
            Glyph::Marker {
                colour,
                radius,
                ring,
            } => {
                let centre = ((x0 + x1) / 2, y);
                area.draw(&Circle::new(centre, radius, colour.filled()))?;
                if ring {
                    area.draw(&Circle::new(centre, radius, BLACK.stroke_width(2)))?;
                }
            }
        }
        area.draw(&Text::new(entry.label.clone(), (x1 + 8, y), style.clone()))?;
    }
    Ok(())
}
