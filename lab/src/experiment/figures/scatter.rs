//! Fig. 3.1 (the data, coloured by load) and Fig. 3.4 (learned task features).

use std::path::Path;

use plotters::prelude::*;

use super::{curve, featured, features_amount, kept_model, padded, plot_error};
use crate::experiment::protocol::Direction;
use crate::experiment::{Problem, Results};

/// Fig. 3.1 / 3.12: the measured rows of every task, coloured by load.
pub(super) fn data_figure(
    problem: &Problem,
    direction: Direction,
    path: &Path,
) -> anyhow::Result<()> {
    let mut tasks: Vec<(u32, Vec<(f64, f64)>)> = (0..problem.loads().len())
        .map(|t| {
            let (x, y) = problem.task_rows(direction, t);
            (problem.loads()[t], curve(&x, &y))
        })
        .collect();
    tasks.sort_by_key(|(load, _)| *load);
    let x_range = padded(tasks.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)));
    let y_range = padded(tasks.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
    let (x_desc, y_desc) = match direction {
        Direction::Forward => ("p1 (bar)", "c4 (m)"),
        Direction::Inverse => ("c4 (m)", "p1 (bar)"),
    };
    let root = SVGBackend::new(path, (640, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "simulated data, {} preset ({})",
                problem.preset.name(),
                direction.name()
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(plot_error)?;
    for (k, (load, points)) in tasks.into_iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(1)))
            .map_err(plot_error)?
            .label(format!("{load} g"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 2, color.filled())))
            .map_err(plot_error)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    root.present().map_err(plot_error)?;
    Ok(())
}

/// Fig. 3.4: the learned 2-D task features, labelled by load. False when no model was kept.
pub(super) fn features_figure(results: &Results, path: &Path) -> anyhow::Result<bool> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let (Some(amount), Some(previous)) = (features_amount(plan), plan.previous.iter().max()) else {
        return Ok(false);
    };
    let Some(model) = kept_model(results, method, amount, *previous) else {
        return Ok(false);
    };
    let Some(features) = model.task_features() else {
        return Ok(false);
    };
    let names = model.data().task_names();
    let coordinate = |f: &Vec<f64>, k: usize| f.get(k).copied().unwrap_or(0.0);
    let x_range = padded(features.iter().map(|f| coordinate(f, 0)));
    let y_range = padded(features.iter().map(|f| coordinate(f, 1)));
    let root = SVGBackend::new(path, (560, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: task features ({previous} previously seen, {amount} %)",
                method.name()
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x_range, y_range)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("feature 1")
        .y_desc("feature 2")
        .draw()
        .map_err(plot_error)?;
    let points: Vec<(f64, f64)> = features
        .iter()
        .map(|f| (coordinate(f, 0), coordinate(f, 1)))
        .collect();
    let pixels: Vec<(i32, i32)> = points.iter().map(|p| chart.backend_coord(p)).collect();
    let (_, rows) = chart.plotting_area().get_pixel_range();
    let offsets = label_offsets(&pixels, (rows.start + rows.end) / 2);
    for ((&at, name), &(dx, dy)) in points.iter().zip(names).zip(&offsets) {
        // A label moved off its point (tasks with near-equal features) gets a leader line.
        let leader = if dy == -14 {
            vec![]
        } else {
            vec![(0, 0), (dx, dy + 7)]
        };
        chart
            .draw_series([EmptyElement::at(at)
                + Circle::new((0, 0), 4, BLUE.filled())
                + PathElement::new(leader, BLACK.mix(0.4))
                + Text::new(name.clone(), (dx, dy), ("sans-serif", 14))])
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)?;
    Ok(true)
}

/// Pixel offsets of the points' labels, (6, −14) unless that overlaps a label placed before: then
/// moved in 15-pixel steps until free (towards the middle row `middle` of the plot, so a stack does
/// not leave the frame), keeping tasks with near-equal features readable.
fn label_offsets(pixels: &[(i32, i32)], middle: i32) -> Vec<(i32, i32)> {
    const WIDTH: i32 = 48;
    const HEIGHT: i32 = 15;
    let mut order: Vec<usize> = (0..pixels.len()).collect();
    // Placed from the frame inwards: the bottom half from the bottom up, the top half downwards.
    order.sort_by_key(|&i| {
        let (x, y) = pixels[i];
        (y <= middle, if y > middle { -y } else { y }, x)
    });
    let mut placed: Vec<(i32, i32)> = Vec::new();
    let mut offsets = vec![(6, -14); pixels.len()];
    for i in order {
        let (x, y) = pixels[i];
        let step = if y > middle { -HEIGHT } else { HEIGHT };
        let mut dy = -14;
        while placed
            .iter()
            .any(|&(px, py)| (px - (x + 6)).abs() < WIDTH && (py - (y + dy)).abs() < HEIGHT)
        {
            dy += step;
        }
        placed.push((x + 6, y + dy));
        offsets[i] = (6, dy);
    }
    offsets
}

#[cfg(test)]
mod tests {
    use super::label_offsets;

    #[test]
    fn labels_of_near_points_do_not_overlap_and_lone_ones_stay_put() {
        let pixels = [(100, 300), (102, 301), (101, 303), (400, 50)];
        let offsets = label_offsets(&pixels, 200);
        assert_eq!(offsets[3], (6, -14));
        // Below the middle the stack grows upwards, into the frame.
        assert!(offsets[..3].iter().all(|&(_, dy)| dy <= -14));
        let boxes: Vec<(i32, i32)> = pixels
            .iter()
            .zip(&offsets)
            .map(|(&(x, y), &(dx, dy))| (x + dx, y + dy))
            .collect();
        for a in 0..3 {
            for b in a + 1..3 {
                let (pa, pb) = (boxes[a], boxes[b]);
                assert!(
                    (pa.1 - pb.1).abs() >= 15,
                    "labels {a} and {b} overlap: {boxes:?}"
                );
            }
        }
    }
}
