//! Seeded random restarts of [`maximize`] (docs/design.md §1.6): the starts, running them in
//! sequence with progress reports and cancellation, and picking the best.

use std::sync::atomic::{AtomicBool, Ordering};

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::Progress;
use crate::error::GpError;
use crate::optimize::{ObjectiveFn, Outcome, Settings, maximize};

/// Random starts are drawn uniformly within this distance of the first start (in `θ`, i.e. a
/// factor `e^±2` for log-space parameters), intersected with the bounds.
pub const START_SPREAD: f64 = 2.0;

/// `count` starts: `first`, then seeded uniform draws within [`START_SPREAD`] of it, inside the
/// bounds. The same seed gives the same starts.
pub fn starts(first: &[f64], bounds: &[(f64, f64)], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut all = vec![first.to_vec()];
    for _ in 1..count {
        all.push(
            first
                .iter()
                .zip(bounds)
                .map(|(&f, &(lo, hi))| {
                    let a = (f - START_SPREAD).max(lo);
                    let b = (f + START_SPREAD).min(hi);
                    if b > a { rng.random_range(a..b) } else { f }
                })
                .collect(),
        );
    }
    all
}

/// One restart's result, with its start.
#[derive(Debug, Clone, PartialEq)]
pub struct Restart {
    /// The start `θ`.
    pub start: Vec<f64>,
    /// What the run found, or why it failed.
    pub result: Result<Outcome, GpError>,
}

/// Where a sequence of restarts stands, for progress reports across several GPs (`independent`).
pub struct Tracker<'a> {
    /// Restarts already run before this sequence.
    pub done: usize,
    /// Restarts in all.
    pub total: usize,
    /// Best objective so far over all restarts.
    pub best: Option<f64>,
    /// The progress callback.
    pub progress: &'a mut dyn FnMut(&Progress),
    /// Polled before each restart and after each iteration.
    pub cancel: &'a AtomicBool,
    /// What the runs are doing, for [`Progress::phase`].
    pub phase: &'static str,
}

impl Tracker<'_> {
    fn report(&mut self, restart: usize, iteration: usize, current: Option<f64>) {
        let best = match (self.best, current.filter(|v| v.is_finite())) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        (self.progress)(&Progress {
            restart,
            restarts: self.total,
            phase: self.phase.into(),
            iteration,
            best_objective: best,
        });
    }
    fn check_cancel(&self) -> Result<(), GpError> {
        if self.cancel.load(Ordering::Relaxed) {
            Err(GpError::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// Runs [`maximize`] from every start, sequentially (so the same seed gives bit-identical results).
/// `comparable`: whether the objective is the fit's own (all rows), so that its values count
/// towards the best objective reported; a screening subset's do not. Errors only with
/// [`GpError::Cancelled`]; failed restarts are returned as such.
pub fn maximize_restarts(
    objective: &mut ObjectiveFn<'_>,
    starts: &[Vec<f64>],
    bounds: &[(f64, f64)],
    settings: Settings,
    comparable: bool,
    tracker: &mut Tracker<'_>,
) -> Result<Vec<Restart>, GpError> {
    let mut out = Vec::with_capacity(starts.len());
    for start in starts {
        tracker.check_cancel()?;
        let restart = tracker.done + 1;
        tracker.report(restart, 0, None);
        let result = {
            let mut on_iteration = |iteration: usize, best: f64| {
                tracker.report(restart, iteration, comparable.then_some(best));
                tracker.check_cancel()
            };
            maximize(objective, start, bounds, settings, &mut on_iteration)
        };
        if let Err(GpError::Cancelled) = result {
            return Err(GpError::Cancelled);
        }
        if let Ok(outcome) = &result
            && comparable
        {
            tracker.best = Some(tracker.best.map_or(outcome.value, |b| b.max(outcome.value)));
        }
        tracker.done += 1;
        out.push(Restart {
            start: start.clone(),
            result,
        });
    }
    Ok(out)
}

/// The indices of the successful restarts, best objective first (ties: the earlier start).
pub fn best_first(restarts: &[Restart]) -> Vec<usize> {
    let mut ok: Vec<(usize, f64)> = restarts
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.result.as_ref().ok().map(|o| (i, o.value)))
        .collect();
    ok.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    ok.into_iter().map(|(i, _)| i).collect()
}
