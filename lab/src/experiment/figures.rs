//! SVG figures in the spirit of the thesis's Fig. 3.1 (the data), Fig. 3.8 (error vs previously
//! seen tasks, one line per amount), Fig. 3.9 (the new task's posterior with the smallest amount,
//! one panel per number of previously seen tasks) and Fig. 3.4 (learned task features).

mod errors;
mod posterior;
mod scatter;

use std::path::Path;

use anyhow::{Context, anyhow};
use mtgp_gp::FittedModel;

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
    let mut written = Vec::new();
    for &method in &plan.methods {
        if !method.uses_previous_tasks() {
            continue;
        }
        let name = format!("fig-3.8-{}.svg", method.name());
        errors_figure(results, method, &dir.join(&name))
            .with_context(|| format!("drawing {name}"))?;
        written.push(name);
    }
    if problem.dim(plan.direction) == 1 {
        let name = format!("fig-3.1-data-{}.svg", plan.direction.name());
        data_figure(problem, plan.direction, &dir.join(&name))
            .with_context(|| format!("drawing {name}"))?;
        written.push(name);
    }
    let name = format!("fig-3.9-{}.svg", featured(plan.direction).name());
    if posterior_figure(results, problem, &dir.join(&name))
        .with_context(|| format!("drawing {name}"))?
    {
        written.push(name);
    }
    let name = format!("fig-3.4-{}.svg", featured(plan.direction).name());
    if features_figure(results, &dir.join(&name)).with_context(|| format!("drawing {name}"))? {
        written.push(name);
    }
    Ok(written)
}

pub(super) fn plot_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

/// A y range for nLL means, of which a few may be off by orders of magnitude (one overconfident
/// draw gives a mean in the thousands where the rest are near −5): [`padded`] over the values up to
/// `max(q₇₅ + 3·(q₇₅ − min), min + min_span)`, and whether some value lies above that (drawn
/// clipped at the top). `min_span` keeps ordinary spreads whole when the bulk is tight.
pub(super) fn clipped(
    values: impl IntoIterator<Item = f64>,
    min_span: f64,
) -> (std::ops::Range<f64>, bool) {
    let mut v: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
    if v.len() < 4 {
        return (padded(v), false);
    }
    v.sort_by(f64::total_cmp);
    let (lo, q75) = (v[0], v[(3 * (v.len() - 1)) / 4]);
    let cap = (q75 + 3.0 * (q75 - lo)).max(lo + min_span);
    let clipped = v.last().is_some_and(|&hi| hi > cap);
    (padded(v.into_iter().filter(|&x| x <= cap)), clipped)
}

/// `lo..hi` widened by 5 % (or by 1 when flat) so lines do not sit on the frame.
pub(super) fn padded(values: impl IntoIterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    (lo - pad)..(hi + pad)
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
