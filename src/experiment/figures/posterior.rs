//! Fig. 3.9: the new task's posterior with the smallest amount of its data.

use std::path::Path;

use anyhow::anyhow;
use mtgp_gp::{FittedModel, PredictOptions};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{curve, featured, kept_model, padded, plot_error};
use crate::experiment::protocol::Direction;
use crate::experiment::{Problem, Results};

/// Fig. 3.9: mean ± 2σ (noisy predictive) for the new task with the smallest amount, one panel
/// per number of previously seen tasks; true curve dashed, previously seen tasks' true curves
/// dotted, training points marked. False when no model was kept.
pub(super) fn posterior_figure(
    results: &Results,
    problem: &Problem,
    path: &Path,
) -> anyhow::Result<bool> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let Some(amount) = plan.amounts_pct.iter().copied().min() else {
        return Ok(false);
    };
    let panels: Vec<(usize, &FittedModel)> = plan
        .previous
        .iter()
        .filter_map(|&p| kept_model(results, method, amount, p).map(|m| (p, m)))
        .collect();
    if panels.is_empty() {
        return Ok(false);
    }
    let direction = plan.direction;
    let new_index = problem.new_index();
    let (truth_x, truth_y) = problem.true_rows(direction, new_index);
    let truth = curve(&truth_x, &truth_y);
    let all_truths: Vec<Vec<(f64, f64)>> = (0..=new_index)
        .map(|t| {
            let (x, y) = problem.true_rows(direction, t);
            curve(&x, &y)
        })
        .collect();
    let x_range = padded(all_truths.iter().flatten().map(|p| p.0));
    let y_range = padded(all_truths.iter().flatten().map(|p| p.1));
    let grid: Vec<f64> = (0..=120)
        .map(|i| x_range.start + (x_range.end - x_range.start) * f64::from(i) / 120.0)
        .collect();
    let (x_desc, y_desc) = match direction {
        Direction::Forward => ("p1 (bar)", "c4 (m)"),
        Direction::Inverse => ("c4 (m)", "p1 (bar)"),
    };
    let columns = panels.len().min(3);
    let rows = panels.len().div_ceil(columns);
    let root = SVGBackend::new(path, (420 * columns as u32, 360 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let areas = root.split_evenly((rows, columns));
    for ((previous, model), area) in panels.into_iter().zip(areas.iter()) {
        let task = model.data().task_count() - 1;
        let prediction = model
            .posterior()
            .and_then(|p| p.predict(task, &grid, PredictOptions::default()))
            .map_err(|e| anyhow!("predicting the new task: {e}"))?;
        let sd2: Vec<f64> = prediction
            .noisy_variance
            .iter()
            .map(|v| 2.0 * v.sqrt())
            .collect();
        let mut band: Vec<(f64, f64)> = grid
            .iter()
            .zip(&prediction.mean)
            .zip(&sd2)
            .map(|((&x, &m), &s)| (x, m + s))
            .collect();
        band.extend(
            grid.iter()
                .zip(&prediction.mean)
                .zip(&sd2)
                .rev()
                .map(|((&x, &m), &s)| (x, m - s)),
        );
        let training: Vec<(f64, f64)> = (0..model.data().len())
            .filter(|&i| model.data().tasks()[i] == task)
            .map(|i| (model.data().input(i)[0], model.data().outputs()[i]))
            .collect();
        panel(
            area,
            &format!("{previous} previously seen, {amount} % of 430g"),
            (x_range.clone(), y_range.clone(), x_desc, y_desc),
            &band,
            grid.iter()
                .copied()
                .zip(prediction.mean.iter().copied())
                .collect(),
            &truth,
            &all_truths[..previous],
            &training,
        )?;
    }
    root.present().map_err(plot_error)?;
    Ok(true)
}

type Axes<'a> = (std::ops::Range<f64>, std::ops::Range<f64>, &'a str, &'a str);

#[allow(clippy::too_many_arguments)]
fn panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    title: &str,
    (x_range, y_range, x_desc, y_desc): Axes<'_>,
    band: &[(f64, f64)],
    mean: Vec<(f64, f64)>,
    truth: &[(f64, f64)],
    others: &[Vec<(f64, f64)>],
    training: &[(f64, f64)],
) -> anyhow::Result<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range.clone())
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(plot_error)?;
    // The band may leave the frame where the posterior is wide; clip it to the axes.
    let clip = |(x, y): (f64, f64)| (x, y.clamp(y_range.start, y_range.end));
    chart
        .draw_series(std::iter::once(Polygon::new(
            band.iter().copied().map(clip).collect::<Vec<_>>(),
            BLUE.mix(0.2).filled(),
        )))
        .map_err(plot_error)?;
    for other in others {
        chart
            .draw_series(DottedLineSeries::new(other.clone(), 2, 4, |c| {
                Circle::new(c, 1, BLACK.mix(0.5).filled())
            }))
            .map_err(plot_error)?;
    }
    chart
        .draw_series(DashedLineSeries::new(
            truth.to_vec(),
            6,
            4,
            BLACK.stroke_width(2),
        ))
        .map_err(plot_error)?;
    chart
        .draw_series(LineSeries::new(mean, BLUE.stroke_width(2)))
        .map_err(plot_error)?;
    chart
        .draw_series(
            training
                .iter()
                .map(|&p| Cross::new(p, 5, RED.stroke_width(2))),
        )
        .map_err(plot_error)?;
    Ok(())
}
