//! The task similarity matrix as a heat map: cell (p, q) is coloured by `K_t[p, q]` on a viridis
//! scale shown beside it; row p is task p from the top, column q is task q from the left. With up
//! to [`MAX_TASKS_WITH_VALUES`] tasks the value is printed in each cell.

use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::common::{
    Area, FRAME_COLOUR, PlotError, PlotSize, TICK_PX, TITLE_PX, check_finite, check_len,
    check_min_len, font, format_value, min_max, render, text_width,
};
use super::palette::{needs_light_text, viridis};

/// A similarity heat map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimilarityPlot {
    /// The caption, e.g. `"task similarity for c4"`.
    pub title: String,
    /// Task names, in the order of the matrix's rows and columns.
    pub tasks: Vec<String>,
    /// The `M × M` matrix, row by row.
    pub matrix: Vec<Vec<f64>>,
    /// The colour scale's ends; `None` spans `[min(0, smallest), max(1, largest)]`, i.e. `[0, 1]`
    /// for a correlation-like matrix such as the features kernel's.
    pub scale: Option<(f64, f64)>,
    /// Pixel size and viewBox.
    pub size: PlotSize,
}

/// Up to this many tasks, each cell shows its value.
pub const MAX_TASKS_WITH_VALUES: usize = 12;

/// Steps of the colour bar.
const BAR_STEPS: usize = 32;
const BAR_WIDTH: i32 = 18;
const BAR_COLUMN: i32 = 84;

/// Renders the heat map as an SVG document.
pub fn similarity_svg(plot: &SimilarityPlot) -> Result<String, PlotError> {
    let m = plot.tasks.len();
    check_min_len("tasks", m, 1)?;
    check_len("matrix", m, plot.matrix.len())?;
    for (i, row) in plot.matrix.iter().enumerate() {
        check_len(&format!("matrix[{i}]"), m, row.len())?;
        check_finite(&format!("matrix[{i}]"), row)?;
    }
    let (lo, hi) = match plot.scale {
        Some((lo, hi)) if check_finite("scale", &[lo, hi]).is_ok() && lo < hi => (lo, hi),
        Some(_) => {
            return Err(PlotError::Invalid(
                "scale must be two finite numbers with low < high".to_string(),
            ));
        }
        None => {
            let (a, b) = min_max(plot.matrix.iter().flatten().copied()).unwrap_or((0.0, 1.0));
            (a.min(0.0), b.max(1.0))
        }
    };
    let to_unit = |v: f64| (v - lo) / (hi - lo);

    render(plot.size, "similarity", &plot.title, |root| {
        let area = root.titled(&plot.title, font(TITLE_PX))?;
        let (width, height) = area.dim_in_pixel();
        let (width, height) = (width as i32, height as i32);
        let longest = plot
            .tasks
            .iter()
            .map(|t| text_width(t, TICK_PX))
            .fold(0.0, f64::max);
        let left = (longest as i32 + 14).max(30).min(width * 2 / 5);
        let avail_w = width - left - BAR_COLUMN - 8;
        // Column labels horizontal when they fit under a cell, otherwise rotated to read upwards.
        let horizontal_cell = (avail_w.max(1) / m as i32).min(height);
        let rotate = longest + 6.0 > horizontal_cell as f64;
        let bottom = if rotate {
            (longest as i32 + 14).max(24).min(height * 2 / 5)
        } else {
            26
        };
        let cell = ((avail_w).min(height - bottom - 8) / m as i32).max(1);
        let (x0, y0) = (left, 8);

        for (p, row) in plot.matrix.iter().enumerate() {
            for (q, &v) in row.iter().enumerate() {
                let colour = viridis(to_unit(v));
                let (cx, cy) = (x0 + q as i32 * cell, y0 + p as i32 * cell);
                area.draw(&Rectangle::new(
                    [(cx, cy), (cx + cell, cy + cell)],
                    colour.filled(),
                ))?;
                if m <= MAX_TASKS_WITH_VALUES {
                    let ink = if needs_light_text(colour) {
                        WHITE
                    } else {
                        BLACK
                    };
                    let px = (TICK_PX).min(cell as f64 / 3.2).max(6.0);
                    let style = font(px)
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    area.draw(&Text::new(
                        format!("{v:.2}"),
                        (cx + cell / 2, cy + cell / 2),
                        style,
                    ))?;
                }
            }
        }
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + m as i32 * cell, y0 + m as i32 * cell)],
            FRAME_COLOUR.stroke_width(1),
        ))?;
        // Cells shorter than a line of text get every k-th name only, so names never overlap.
        let every = ((TICK_PX + 2.0) / cell as f64).ceil().max(1.0) as usize;
        for (i, name) in plot.tasks.iter().enumerate().step_by(every) {
            let centre = i as i32 * cell + cell / 2;
            let row_style = font(TICK_PX)
                .color(&BLACK)
                .pos(Pos::new(HPos::Right, VPos::Center));
            area.draw(&Text::new(name.clone(), (x0 - 6, y0 + centre), row_style))?;
            let below = y0 + m as i32 * cell + 6;
            let col_style = if rotate {
                font(TICK_PX)
                    .transform(FontTransform::Rotate270)
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Right, VPos::Center))
            } else {
                font(TICK_PX)
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top))
            };
            area.draw(&Text::new(name.clone(), (x0 + centre, below), col_style))?;
        }
        draw_colour_bar(
            &area,
            x0 + m as i32 * cell + 24,
            y0,
            m as i32 * cell,
            (lo, hi),
        )
    })
}

/// The colour scale: `BAR_STEPS` stacked polygons from `lo` (bottom) to `hi` (top), with the
/// ends and the middle labelled.
fn draw_colour_bar(
    area: &Area<'_>,
    x: i32,
    top: i32,
    length: i32,
    (lo, hi): (f64, f64),
) -> Result<(), PlotError> {
    let length = length.max(BAR_STEPS as i32);
    let y_at = |k: usize| top + length - (length * k as i32) / BAR_STEPS as i32;
    for k in 0..BAR_STEPS {
        let colour = viridis((k as f64 + 0.5) / BAR_STEPS as f64);
        let (y_bottom, y_top) = (y_at(k), y_at(k + 1));
        area.draw(&Polygon::new(
            vec![
                (x, y_bottom),
                (x + BAR_WIDTH, y_bottom),
                (x + BAR_WIDTH, y_top),
                (x, y_top),
            ],
            colour.filled(),
        ))?;
    }
    area.draw(&Rectangle::new(
        [(x, top), (x + BAR_WIDTH, top + length)],
        FRAME_COLOUR.stroke_width(1),
    ))?;
    let style = font(TICK_PX)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (value, y) in [
        (hi, top),
        (0.5 * (lo + hi), top + length / 2),
        (lo, top + length),
    ] {
        area.draw(&Text::new(
            format_value(value),
            (x + BAR_WIDTH + 6, y),
            style.clone(),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
