//! Fig. 3.9: the new task's posterior with the smallest amount of its data.
//!
//! A 1-D input (`small`) is drawn over its range. The 3-D inputs of `big` are drawn along a slice:
//! `p1` swept with `p2, p3` held at those of the first training row of the new task (so at least
//! one training point lies on the slice); inverse models are fed the noise-free cables along
//! that slice and their predicted `p1` is drawn against the true one.

use std::path::Path;

use anyhow::anyhow;
use mtgp_gp::{FittedModel, PredictOptions};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{curve, featured, kept_model, padded, plot_error};
use crate::experiment::protocol::Direction;
use crate::experiment::{Problem, Results};
use crate::sim::Row;

/// Points along the drawn axis.
const GRID: usize = 120;

/// What one figure draws, independent of the model: the x grid and the model inputs there, the
/// true curves per load, the new task's training points and the labels.
struct View {
    grid: Vec<f64>,
    inputs: Vec<f64>,
    truths: Vec<Vec<(f64, f64)>>,
    training: Vec<(f64, f64)>,
    labels: (String, String),
    note: String,
}

impl View {
    /// Over the whole 1-D input.
    fn line(problem: &Problem, direction: Direction, training_rows: &[usize]) -> Self {
        let truths: Vec<Vec<(f64, f64)>> = (0..=problem.new_index())
            .map(|t| {
                let (x, y) = problem.true_rows(direction, t);
                curve(&x, &y)
            })
            .collect();
        let x_range = padded(truths.iter().flatten().map(|p| p.0));
        let grid: Vec<f64> = (0..=GRID)
            .map(|i| x_range.start + (x_range.end - x_range.start) * i as f64 / GRID as f64)
            .collect();
        let (x, y) = problem.new_task_rows(direction, training_rows);
        let labels = match direction {
            Direction::Forward => ("p1 (bar)", "c4 (m)"),
            Direction::Inverse => ("c4 (m)", "p1 (bar)"),
        };
        Self {
            inputs: grid.clone(),
            grid,
            truths,
            training: x.into_iter().zip(y).collect(),
            labels: (labels.0.into(), labels.1.into()),
            note: String::new(),
        }
    }

    /// Along `p1` at the `p2, p3` of the first training row (3-D inputs).
    fn slice(
        problem: &Problem,
        direction: Direction,
        training_rows: &[usize],
    ) -> anyhow::Result<Self> {
        let first = problem.new_task_row(training_rows[0]);
        let fixed = (first.pressures[1], first.pressures[2]);
        let on_slice = |row: &Row| {
            (row.pressures[1] - fixed.0).abs() < 1e-9 && (row.pressures[2] - fixed.1).abs() < 1e-9
        };
        let grid: Vec<f64> = (0..=GRID).map(|i| 1.5 * i as f64 / GRID as f64).collect();
        let new_truth = problem.slice_truth(problem.new_index(), &grid, fixed)?;
        let inputs: Vec<f64> = new_truth
            .iter()
            .flat_map(|row| problem.encode(row, direction).0)
            .collect();
        // Inverse: every load's true p1 along the slice is the diagonal, so only the new task's.
        let loads: Vec<usize> = match direction {
            Direction::Forward => (0..=problem.new_index()).collect(),
            Direction::Inverse => vec![problem.new_index()],
        };
        let mut truths = vec![Vec::new(); problem.new_index() + 1];
        for t in loads {
            truths[t] = problem
                .slice_truth(t, &grid, fixed)?
                .iter()
                .map(|row| (row.pressures[0], problem.encode(row, direction).1))
                .collect();
        }
        let training = training_rows
            .iter()
            .map(|&i| problem.new_task_row(i))
            .filter(|row| on_slice(row))
            .map(|row| (row.pressures[0], problem.encode(row, direction).1))
            .collect();
        let labels = match direction {
            Direction::Forward => ("p1 (bar)".into(), "c4 (m)".into()),
            Direction::Inverse => ("true p1 along the slice (bar)".into(), "p1 (bar)".into()),
        };
        Ok(Self {
            grid,
            inputs,
            truths,
            training,
            labels,
            note: format!(", p2 = {:.1}, p3 = {:.1} bar", fixed.0, fixed.1),
        })
    }
}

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
    // The kept models are repeat 0's.
    let training_rows = problem.training_rows(amount, 0);
    let view = if problem.dim(direction) == 1 {
        View::line(problem, direction, &training_rows)
    } else {
        View::slice(problem, direction, &training_rows)?
    };
    let new_index = problem.new_index();
    let x_range = padded(view.truths.iter().flatten().map(|p| p.0));
    let y_range = padded(view.truths.iter().flatten().map(|p| p.1));
    let columns = panels.len().min(3);
    let rows = panels.len().div_ceil(columns);
    let root = SVGBackend::new(path, (420 * columns as u32, 360 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let areas = root.split_evenly((rows, columns));
    for ((previous, model), area) in panels.into_iter().zip(areas.iter()) {
        let task = model.data().task_count() - 1;
        let prediction = model
            .posterior()
            .and_then(|p| p.predict(task, &view.inputs, PredictOptions::default()))
            .map_err(|e| anyhow!("predicting the new task: {e}"))?;
        let sd2: Vec<f64> = prediction
            .noisy_variance
            .iter()
            .map(|v| 2.0 * v.sqrt())
            .collect();
        let mut band: Vec<(f64, f64)> = view
            .grid
            .iter()
            .zip(&prediction.mean)
            .zip(&sd2)
            .map(|((&x, &m), &s)| (x, m + s))
            .collect();
        band.extend(
            view.grid
                .iter()
                .zip(&prediction.mean)
                .zip(&sd2)
                .rev()
                .map(|((&x, &m), &s)| (x, m - s)),
        );
        let others: Vec<Vec<(f64, f64)>> = view.truths[..previous]
            .iter()
            .filter(|c| !c.is_empty())
            .cloned()
            .collect();
        panel(
            area,
            &format!(
                "{previous} previously seen, {amount} % of 430g{}",
                view.note
            ),
            (
                x_range.clone(),
                y_range.clone(),
                &view.labels.0,
                &view.labels.1,
            ),
            &band,
            view.grid
                .iter()
                .copied()
                .zip(prediction.mean.iter().copied())
                .collect(),
            &view.truths[new_index],
            &others,
            &view.training,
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
