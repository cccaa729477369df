//! Fig. 3.9: the new task's posterior with the smallest amount of its data.
//!
//! A 1-D input (`small`) is drawn over its range. 3-D inputs (`big`, `trajectory`) are drawn along a slice:
//! `p1` swept with `p2, p3` held at those of the first training row of the new task (so at least
//! one training point lies on the slice); inverse models are fed the noise-free cables along
//! that slice and their predicted `p1` is drawn against the true one.

use anyhow::anyhow;
use mtgp_gp::{FittedModel, Parallelism, PredictOptions};
use mtgp_plot::{
    BandFigure, BandPanel, BandPlot, BandSeries, PlotError, PlotSize, TrueCurve, band_figure_svg,
};

use super::{curve, featured, kept_model, palette_index};
use crate::experiment::protocol::Direction;
use crate::experiment::{Problem, Results};
use crate::sim::{self, Row};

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
        let (lo, hi) = truths
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        let grid: Vec<f64> = (0..=GRID)
            .map(|i| lo + (hi - lo) * i as f64 / GRID as f64)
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
/// dotted, training points marked. `None` when no model was kept.
pub(super) fn posterior_figure(
    results: &Results,
    problem: &Problem,
) -> anyhow::Result<Option<Result<String, PlotError>>> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let Some(amount) = plan.amounts_pct.iter().copied().min() else {
        return Ok(None);
    };
    let models: Vec<(usize, &FittedModel)> = plan
        .previous
        .iter()
        .filter_map(|&p| kept_model(results, method, amount, p).map(|m| (p, m)))
        .collect();
    if models.is_empty() {
        return Ok(None);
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
    let truth = |t: usize| TrueCurve {
        task: sim::task_name(problem.loads()[t]),
        x: view.truths[t].iter().map(|p| p.0).collect(),
        y: view.truths[t].iter().map(|p| p.1).collect(),
        palette_index: Some(palette_index(problem, t)),
    };
    let mut panels = Vec::with_capacity(models.len());
    for (previous, model) in models {
        let task = &model.data().task_names()[model.data().task_count() - 1];
        let prediction = model
            .posterior_with(Parallelism::rayon(2, 700))
            .and_then(|p| {
                let t = p.task(task).expect("the model's own task");
                p.predict(t, &view.inputs, PredictOptions::default())
            })
            .map_err(|e| anyhow!("predicting the new task: {e}"))?;
        let series = BandSeries {
            task: sim::task_name(problem.loads()[new_index]),
            mean: prediction.mean,
            variance: prediction.noisy_variance,
            truth: None,
            train_x: view.training.iter().map(|p| p.0).collect(),
            train_y: view.training.iter().map(|p| p.1).collect(),
            new_task: true,
            suggested_x: Vec::new(),
            palette_index: Some(palette_index(problem, new_index)),
        };
        let truths = std::iter::once(new_index)
            .chain(0..previous)
            .filter(|&t| !view.truths[t].is_empty())
            .map(truth)
            .collect();
        let plot = BandPlot {
            title: match previous {
                1 => "1 previously seen task".to_string(),
                p => format!("{p} previously seen tasks"),
            },
            x_label: view.labels.0.clone(),
            y_label: view.labels.1.clone(),
            grid: view.grid.clone(),
            series: vec![series],
            size: PlotSize {
                width: 420,
                height: 360,
            },
        };
        panels.push(BandPanel { plot, truths });
    }
    Ok(Some(band_figure_svg(&BandFigure {
        title: format!(
            "{}: the new task 430g with {amount} % of its rows{}",
            method.name(),
            view.note
        ),
        panels,
        columns: 3,
        truth_axis: true,
    })))
}
