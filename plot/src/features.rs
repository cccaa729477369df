//! The learned task features as a labelled scatter (thesis Fig. 3.4): tasks that lie close
//! together are similar under the features kernel `k_t(p,q) = exp(-½‖φ_p − φ_q‖²)` (DESIGN §1).
//! 1-D features are drawn on a line; of more than two dimensions the first two are drawn and the
//! caption says so.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::common::{
    AXIS_DESC_PX, FRAME_COLOUR, PlotError, PlotSize, TICK_PX, TITLE_PX, check_finite, check_len,
    check_min_len, font, min_max, padded_range, render,
};
use super::palette::series_colour;

/// A features scatter.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FeaturesPlot {
    /// The caption, e.g. `"task features for c4"`; a note on the dimensions is appended.
    pub title: String,
    /// One entry per task, coloured in palette order (the same order as the band plot's series).
    pub tasks: Vec<TaskFeatures>,
    /// Pixel size and viewBox.
    pub size: PlotSize,
}

/// One task's learned feature vector `φ`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TaskFeatures {
    /// The task's name, written next to its point.
    pub name: String,
    /// `φ`; every task must have the same, non-zero, dimension.
    pub features: Vec<f64>,
}

/// Radius of a task's marker, pixels.
const POINT_RADIUS: i32 = 5;

/// Renders the features scatter as an SVG document.
pub fn features_svg(plot: &FeaturesPlot) -> Result<String, PlotError> {
    check_min_len("tasks", plot.tasks.len(), 1)?;
    let dim = plot.tasks[0].features.len();
    check_min_len("tasks[0].features", dim, 1)?;
    for (i, t) in plot.tasks.iter().enumerate() {
        check_len(&format!("tasks[{i}].features"), dim, t.features.len())?;
        check_finite(&format!("tasks[{i}].features"), &t.features)?;
    }
    let point = |t: &TaskFeatures| (t.features[0], t.features.get(1).copied().unwrap_or(0.0));
    let (x_lo, x_hi) = min_max(plot.tasks.iter().map(|t| point(t).0))
        .map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
    // Room for the name labels above the points: pad the y range by a further 5 %.
    let (y_lo, y_hi) = if dim == 1 {
        (-1.0, 1.0)
    } else {
        let (a, b) = min_max(plot.tasks.iter().map(|t| point(t).1))
            .map_or((0.0, 1.0), |(a, b)| padded_range(a, b));
        (a, b + 0.05 * (b - a))
    };
    let title = match dim {
        1 => format!("{} (1-D features)", plot.title),
        2 => plot.title.clone(),
        d => format!("{} (first 2 of {d} feature dimensions)", plot.title),
    };

    render(plot.size, "features", &title, |root| {
        let area = root.titled(&title, font(TITLE_PX))?;
        let build = |x: (f64, f64), y: (f64, f64)| {
            ChartBuilder::on(&area)
                .margin(16)
                .x_label_area_size(48)
                .y_label_area_size(if dim == 1 { 16 } else { 68 })
                .build_cartesian_2d(x.0..x.1, y.0..y.1)
        };
        let mut chart = build((x_lo, x_hi), (y_lo, y_hi))?;
        // The kernel depends on Euclidean distance, so one unit must span as many pixels
        // across as up, or the picture would misstate which tasks are close.
        let (x_lo, x_hi, y_lo, y_hi) = if dim == 1 {
            (x_lo, x_hi, y_lo, y_hi)
        } else {
            let (px, py) = chart.plotting_area().get_pixel_range();
            let ((a, b), (c, d)) = equal_aspect(
                (x_lo, x_hi),
                (y_lo, y_hi),
                f64::from(px.end - px.start),
                f64::from(py.end - py.start),
            );
            chart = build((a, b), (c, d))?;
            (a, b, c, d)
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("φ₁ (task feature 1)")
            .label_style(font(TICK_PX))
            .axis_desc_style(font(AXIS_DESC_PX))
            .light_line_style(RGBColor(0xF0, 0xF0, 0xF0))
            .bold_line_style(RGBColor(0xDD, 0xDD, 0xDD));
        if dim == 1 {
            mesh.disable_y_axis().disable_y_mesh();
        } else {
            mesh.y_desc("φ₂ (task feature 2)");
        }
        mesh.draw()?;
        if dim == 1 {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x_lo, 0.0), (x_hi, 0.0)],
                RGBColor(0x99, 0x99, 0x99).stroke_width(1),
            )))?;
        }
        for (i, t) in plot.tasks.iter().enumerate() {
            let p = point(t);
            chart.draw_series(std::iter::once(Circle::new(
                p,
                POINT_RADIUS,
                series_colour(i).filled(),
            )))?;
        }
        // Names above their points; on a line, alternate above and below so neighbours overlap less.
        for (i, t) in plot.tasks.iter().enumerate() {
            let (px, py) = chart.backend_coord(&point(t));
            let below = dim == 1 && i % 2 == 1;
            let (dy, v_pos) = if below {
                (POINT_RADIUS + 4, VPos::Top)
            } else {
                (-(POINT_RADIUS + 4), VPos::Bottom)
            };
            let style = font(TICK_PX + 1.0)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, v_pos));
            root.draw(&Text::new(t.name.clone(), (px, py + dy), style))?;
        }
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x_lo, y_lo), (x_hi, y_hi)],
            FRAME_COLOUR.stroke_width(1),
        )))?;
        Ok(())
    })
}

/// Widens the axis with fewer pixels per unit so both axes have the same scale, keeping each
/// range's centre.
fn equal_aspect(
    x: (f64, f64),
    y: (f64, f64),
    width_px: f64,
    height_px: f64,
) -> ((f64, f64), (f64, f64)) {
    let per_px = ((x.1 - x.0) / width_px.max(1.0)).max((y.1 - y.0) / height_px.max(1.0));
    let around = |(lo, hi): (f64, f64), px: f64| {
        let (centre, half) = (0.5 * (lo + hi), 0.5 * per_px * px.max(1.0));
        (centre - half, centre + half)
    };
    (around(x, width_px), around(y, height_px))
}

#[cfg(test)]
mod tests;
