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
/// Errors only with [`GpError::Cancelled`]; failed restarts are returned as such.
pub fn maximize_restarts(
    objective: &mut ObjectiveFn<'_>,
    starts: &[Vec<f64>],
    bounds: &[(f64, f64)],
    settings: Settings,
    tracker: &mut Tracker<'_>,
) -> Result<Vec<Restart>, GpError> {
    let mut out = Vec::with_capacity(starts.len());
    for start in starts {
        tracker.check_cancel()?;
        let restart = tracker.done + 1;
        tracker.report(restart, 0, None);
        let result = {
            let mut on_iteration = |iteration: usize, best: f64| {
                tracker.report(restart, iteration, Some(best));
                tracker.check_cancel()
            };
            maximize(objective, start, bounds, settings, &mut on_iteration)
        };
        if let Err(GpError::Cancelled) = result {
            return Err(GpError::Cancelled);
        }
        if let Ok(outcome) = &result {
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

/// The index of the best successful restart (ties: the first).
pub fn best(restarts: &[Restart]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, r) in restarts.iter().enumerate() {
        if let Ok(o) = &r.result
            && best.is_none_or(|(_, v)| o.value > v)
        {
            best = Some((i, o.value));
        }
    }
    best.map(|b| b.0)
}
