//! SVG figures in the spirit of the thesis's Fig. 3.1 (the data), Fig. 3.8 (error vs previously
//! seen tasks, one line per amount), Fig. 3.9 (the new task's posterior with the smallest amount,
//! one panel per number of previously seen tasks) and Fig. 3.4 (learned task features). They are
//! drawn by `mtgp_plot`, as the dashboard's plots are; this module picks the models and the
//! numbers they show.

mod errors;
mod posterior;
mod scatter;

use std::path::Path;

use anyhow::Context;
use mtgp_gp::FittedModel;
use mtgp_plot::PlotError;

use super::protocol::{Direction, Method};
use super::{Cell, Plan, Problem, Results};
use errors::errors_figure;
use posterior::posterior_figure;
use scatter::{data_figure, features_figure};

/// The MTGP method whose posterior and features are drawn.
pub(super) fn featured(direction: Direction) -> Method {
    match direction {
        Direction::Forward => Method::FeaturesCv,
        Direction::Inverse => Method::InvInv,
    }
}

/// The amount of the task-features figure: 20 % as in the thesis's Fig. 3.4, if it ran.
pub(super) fn features_amount(plan: &Plan) -> Option<u32> {
    plan.amounts_pct
        .iter()
        .copied()
        .find(|&a| a == 20)
        .or_else(|| plan.amounts_pct.first().copied())
}

/// Which cells keep their fitted model: repeat 0 of the featured method at the smallest amount
/// (Fig. 3.9) and at the features amount with the most previously seen tasks (Fig. 3.4).
pub fn keep_for(plan: &Plan) -> impl Fn(&Cell) -> bool + Sync + use<> {
    let method = featured(plan.direction);
    let smallest = plan.amounts_pct.iter().copied().min();
    let features = features_amount(plan);
    let most = plan.previous.iter().copied().max();
    move |cell: &Cell| {
        cell.method == method
            && cell.repeat == 0
            && (Some(cell.amount_pct) == smallest
                || (Some(cell.amount_pct) == features && Some(cell.previous) == most))
    }
}

/// Writes every figure the results allow into `dir`; returns the file names.
pub fn write_all(results: &Results, problem: &Problem, dir: &Path) -> anyhow::Result<Vec<String>> {
    let plan = &results.plan;
    let mut drawn: Vec<(String, Result<String, PlotError>)> = Vec::new();
    for &method in &plan.methods {
        if !method.uses_previous_tasks() {
            continue;
        }
        if let Some(svg) = errors_figure(results, method) {
            drawn.push((format!("fig-3.8-{}.svg", method.name()), svg));
        }
    }
    if problem.dim(plan.direction) == 1 {
        let name = format!("fig-3.1-data-{}.svg", plan.direction.name());
        drawn.push((name, data_figure(problem, plan.direction)));
    }
    let method = featured(plan.direction).name();
    if let Some(svg) = posterior_figure(results, problem)? {
        drawn.push((format!("fig-3.9-{method}.svg"), svg));
    }
    if let Some(svg) = features_figure(results) {
        drawn.push((format!("fig-3.4-{method}.svg"), svg));
    }
    let mut written = Vec::new();
    for (name, svg) in drawn {
        let svg = svg.with_context(|| format!("drawing {name}"))?;
        let path = dir.join(&name);
        std::fs::write(&path, svg).with_context(|| format!("writing {}", path.display()))?;
        written.push(name);
    }
    Ok(written)
}

/// The palette entry of a load: its rank among the loads, so a load has one colour in every
/// figure.
pub(super) fn palette_index(problem: &Problem, t: usize) -> usize {
    let load = problem.loads()[t];
    problem.loads().iter().filter(|&&l| l < load).count()
}

/// The kept model of `method` at `amount`, `previous`, repeat 0.
pub(super) fn kept_model(
    results: &Results,
    method: Method,
    amount: u32,
    previous: usize,
) -> Option<&FittedModel> {
    results
        .outcomes
        .iter()
        .find(|o| {
            o.cell.method == method
                && o.cell.amount_pct == amount
                && o.cell.previous == previous
                && o.cell.repeat == 0
        })
        .and_then(|o| o.model.as_ref())
}

/// Sorted `(x, y)` pairs of a 1-D encoded table.
pub(super) fn curve(inputs: &[f64], outputs: &[f64]) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = inputs
        .iter()
        .copied()
        .zip(outputs.iter().copied())
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}
