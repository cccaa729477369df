//! The learned task features as a labelled scatter (thesis Fig. 3.4): tasks that lie close
//! together are similar under the features kernel `k_t(p,q) = exp(-½‖φ_p − φ_q‖²)`
//! (`docs/design.md` §1.2). 1-D features are drawn on a line; of more than two dimensions the
//! first two are drawn and the caption says so. Names of tasks with near-equal features are
//! stacked apart, each joined to its point by a leader line.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::{self, Axes};
use super::common::{
    PlotError, PlotSize, TICK_PX, TITLE_PX, check_finite, check_len, check_min_len, font, min_max,
    padded_range, render,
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

impl TaskFeatures {
    /// One entry per task, from the names and the feature vectors in the same (task) order, as a
    /// fitted model gives them.
    pub fn of_tasks(names: &[String], features: Vec<Vec<f64>>) -> Vec<TaskFeatures> {
        let named = |(name, features): (&String, Vec<f64>)| TaskFeatures {
            name: name.clone(),
            features,
        };
        names.iter().zip(features).map(named).collect()
    }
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
        let y_label_area = if dim == 1 { 16 } else { 68 };
        let mut chart = chart::build(&area, ((x_lo, x_hi), (y_lo, y_hi)), 16, y_label_area)?;
        // The kernel depends on Euclidean distance, so one unit must span as many pixels
        // across as up, or the picture would misstate which tasks are close.
        let ranges = if dim == 1 {
            ((x_lo, x_hi), (y_lo, y_hi))
        } else {
            let (px, py) = chart.plotting_area().get_pixel_range();
            let ranges = equal_aspect(
                (x_lo, x_hi),
                (y_lo, y_hi),
                f64::from(px.end - px.start),
                f64::from(py.end - py.start),
            );
            chart = chart::build(&area, ranges, 16, y_label_area)?;
            ranges
        };
        let axes = Axes {
            x_label: "φ₁ (task feature 1)",
            y_label: (dim > 1).then_some("φ₂ (task feature 2)"),
            whole_x: None,
        };
        chart::mesh(&mut chart, &axes)?;
        if dim == 1 {
            let (x_lo, x_hi) = ranges.0;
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
        let pixels: Vec<(i32, i32)> = plot
            .tasks
            .iter()
            .map(|t| chart.backend_coord(&point(t)))
            .collect();
        let (_, rows) = chart.plotting_area().get_pixel_range();
        // On a line, names alternate above and below so neighbours overlap less; in the plane
        // they stand above their points, stacked apart where points nearly coincide.
        let moves = if dim == 1 {
            vec![(0, 0); pixels.len()]
        } else {
            label_offsets(&pixels, (rows.start + rows.end) / 2)
                .into_iter()
                .map(|(_, dy)| (0, dy - LABEL_OFFSET.1))
                .collect()
        };
        for (i, (t, &(px, py))) in plot.tasks.iter().zip(&pixels).enumerate() {
            let below = dim == 1 && i % 2 == 1;
            let (dy, v_pos) = if below {
                (POINT_RADIUS + 4, VPos::Top)
            } else {
                (-(POINT_RADIUS + 4), VPos::Bottom)
            };
            let at = (px + moves[i].0, py + dy + moves[i].1);
            // A moved name is joined to its point.
            if moves[i].1 < 0 {
                root.draw(&PathElement::new(
                    vec![(px, py - POINT_RADIUS), at],
                    BLACK.mix(0.4).stroke_width(1),
                ))?;
            } else if moves[i].1 > 0 {
                let top = (at.0, at.1 - TICK_PX as i32 - 1);
                root.draw(&PathElement::new(
                    vec![(px, py + POINT_RADIUS), top],
                    BLACK.mix(0.4).stroke_width(1),
                ))?;
            }
            let style = font(TICK_PX + 1.0)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, v_pos));
            root.draw(&Text::new(t.name.clone(), at, style))?;
        }
        chart::frame(&mut chart, ranges)
    })
}

/// Where a label box of the stacking goes unless it is moved, from its point, pixels.
const LABEL_OFFSET: (i32, i32) = (6, -14);

/// Pixel offsets of the points' label boxes (48 × 15 px), [`LABEL_OFFSET`] unless that overlaps
/// a label placed before: then moved in 15-pixel steps until free (towards the middle row
/// `middle` of the plot, so a stack does not leave the frame), keeping tasks with near-equal
/// features readable. A stack growing downwards skips the place of the point itself. Only the
/// moves matter to the plot, which draws every name centred that far from its usual place, so the
/// boxes' clearances hold for the names as drawn.
fn label_offsets(pixels: &[(i32, i32)], middle: i32) -> Vec<(i32, i32)> {
    const WIDTH: i32 = 48;
    const HEIGHT: i32 = 15;
    let (dx, dy0) = LABEL_OFFSET;
    let mut order: Vec<usize> = (0..pixels.len()).collect();
    // Placed from the frame inwards: the bottom half from the bottom up, the top half downwards.
    order.sort_by_key(|&i| {
        let (x, y) = pixels[i];
        (y <= middle, if y > middle { -y } else { y }, x)
    });
    let mut placed: Vec<(i32, i32)> = Vec::new();
    let mut offsets = vec![LABEL_OFFSET; pixels.len()];
    for i in order {
        let (x, y) = pixels[i];
        let step = if y > middle { -HEIGHT } else { HEIGHT };
        let mut dy = dy0;
        while placed
            .iter()
            .any(|&(px, py)| (px - (x + dx)).abs() < WIDTH && (py - (y + dy)).abs() < HEIGHT)
        {
            dy += if dy == dy0 && step > 0 {
                2 * step
            } else {
                step
            };
        }
        placed.push((x + dx, y + dy));
        offsets[i] = (dx, dy);
    }
    offsets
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
