//! L-BFGS with a line search in a box (docs/design.md §1.6).
//!
//! The solver is argmin's `LBFGS` (memory 100) with the More–Thuente line search (strong
//! Wolfe conditions), driven one iteration at a time by [`maximize`] so that its caller reports
//! progress and polls a cancel flag between iterations. The seeded restarts of a fit are in
//! `fit/restarts.rs`.
//!
//! **Memory.** The history is long (100 pairs, i.e. full BFGS curvature for the usual 5–50
//! parameters). Multi-task likelihoods have long curved valleys: strongly correlated tasks put the
//! maximum at the end of a ridge in the task features, which are also free to rotate and translate
//! together. A short history forgets the curvature across the ridge and crawls along it to the
//! iteration cap (docs/performance.md). Its cost, O(memory · parameters) per iteration, is nothing
//! next to one O(n³) factorization.
//!
//! **Bounds.** L-BFGS is unconstrained, so every entry with finite bounds `(lo, hi)` is optimized
//! through the smooth map `θ = c + h·tanh((z − c)/h)`, `c = (lo+hi)/2`, `h = (hi−lo)/2`: the
//! identity to first order at the centre of the box, saturating at its edges, so no step can leave
//! the box and the gradient stays continuous (`∂θ/∂z = 1 − tanh²`). Entries with an infinite bound
//! are optimized as they are and clamped into their bound.
//!
//! **Scaling.** The objective is divided by `Settings::scale` (the number of rows) so that its
//! gradient is O(1) and the line search's first unit step is a sensible length.
//!
//! **Stopping.** After every iteration, on the free coordinates `z` of the scaled objective: the
//! largest gradient component below [`Tolerance::gradient`] (the box map makes it a projected
//! gradient: its slope vanishes at a bound), or the objective's change relative to its size below
//! [`Tolerance::relative_change`]; else the iteration cap, or a line search that finds no step.
//! [`Outcome::stop`] says which.

use std::cell::RefCell;

use argmin::core::{
    CostFunction, Error as ArgminError, Gradient, IterState, Problem, Solver, State,
};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

use crate::error::GpError;
use crate::objective::Evaluation;

/// The objective to maximize: value, gradient and the jitter its factorization needed.
pub type ObjectiveFn<'a> = dyn FnMut(&[f64]) -> Result<Evaluation, GpError> + 'a;

/// L-BFGS history length (see the module docs).
const MEMORY: usize = 100;

/// When a run has converged (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// The largest component of the scaled objective's gradient in the free coordinates.
    pub gradient: f64,
    /// `|f_k − f_{k−1}| / max(|f_k|, |f_{k−1}|, 1)` of the scaled objective over one iteration.
    pub relative_change: f64,
}

impl Tolerance {
    /// The tolerances of a fit's final optimization.
    pub const TIGHT: Self = Self {
        gradient: 1e-5,
        relative_change: 1e-10,
    };
    /// The tolerances of a screening run, which only has to find its basin.
    pub const LOOSE: Self = Self {
        gradient: 1e-3,
        relative_change: 1e-6,
    };
}

/// Settings of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// L-BFGS iterations at most.
    pub max_iterations: usize,
    /// The objective is divided by this before optimizing (the row count).
    pub scale: f64,
    /// When it has converged.
    pub tolerance: Tolerance,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The gradient's largest free component fell below the tolerance.
    Gradient,
    /// The objective's relative change over an iteration fell below the tolerance.
    RelativeChange,
    /// Nothing is free: the start was evaluated and is the result.
    NothingFree,
    /// The iteration cap.
    IterationCap,
    /// The line search found no step that improves the objective.
    LineSearch,
    /// An evaluation failed after some progress; the run ends at the best point so far.
    EvaluationFailed,
}

impl Stop {
    /// Whether a convergence criterion ended the run.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Stop::Gradient | Stop::RelativeChange | Stop::NothingFree
        )
    }

    /// The name a fit report gives it.
    pub fn name(self) -> &'static str {
        match self {
            Stop::Gradient => "gradient",
            Stop::RelativeChange => "objective_change",
            Stop::NothingFree => "nothing_free",
            Stop::IterationCap => "iteration_cap",
            Stop::LineSearch => "line_search",
            Stop::EvaluationFailed => "evaluation_failed",
        }
    }
}

/// What one run found.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The best `θ` evaluated.
    pub theta: Vec<f64>,
    /// The objective there (unscaled).
    pub value: f64,
    /// L-BFGS iterations done.
    pub iterations: usize,
    /// Why the run stopped.
    pub stop: Stop,
    /// The largest jitter any evaluation needed.
    pub jitter: f64,
    /// Why the run stopped early, when an evaluation failed after some progress.
    pub note: Option<String>,
}

/// The box map of the module docs, per entry.
#[derive(Debug, Clone)]
struct BoxMap {
    bounds: Vec<(f64, f64)>,
}

impl BoxMap {
    fn finite(&self, i: usize) -> Option<(f64, f64)> {
        let (lo, hi) = self.bounds[i];
        (lo.is_finite() && hi.is_finite() && hi > lo).then(|| ((lo + hi) / 2.0, (hi - lo) / 2.0))
    }
    fn to_box(&self, z: &[f64]) -> Vec<f64> {
        (0..z.len())
            .map(|i| match self.finite(i) {
                Some((c, h)) => c + h * ((z[i] - c) / h).tanh(),
                None => z[i].clamp(self.bounds[i].0, self.bounds[i].1),
            })
            .collect()
    }
    fn to_free(&self, theta: &[f64]) -> Vec<f64> {
        (0..theta.len())
            .map(|i| match self.finite(i) {
                Some((c, h)) => {
                    let u = ((theta[i] - c) / h).clamp(-1.0 + 1e-12, 1.0 - 1e-12);
                    c + h * u.atanh()
                }
                None => theta[i],
            })
            .collect()
    }
    /// `∂θ_i/∂z_i`.
    fn slope(&self, z: &[f64]) -> Vec<f64> {
        (0..z.len())
            .map(|i| match self.finite(i) {
                Some((c, h)) => 1.0 - ((z[i] - c) / h).tanh().powi(2),
                None => 1.0,
            })
            .collect()
    }
}

/// What evaluations found so far; lives outside the argmin problem because a failed line search
/// drops the problem.
#[derive(Debug, Default)]
struct Record {
    /// The last evaluation: `(z, cost, gradient in z)`, reused when argmin asks for the gradient
    /// at the point whose cost it just asked for.
    last: Option<(Vec<f64>, f64, Vec<f64>)>,
    best: Option<(Vec<f64>, f64)>,
    jitter: f64,
    failure: Option<GpError>,
}

struct ArgminProblem<'r, 'f, 'a> {
    objective: &'r RefCell<&'f mut ObjectiveFn<'a>>,
    record: &'r RefCell<Record>,
    map: &'r BoxMap,
    scale: f64,
}

impl ArgminProblem<'_, '_, '_> {
    fn evaluate(&self, z: &[f64]) -> Result<(f64, Vec<f64>), ArgminError> {
        if let Some((last_z, cost, grad)) = &self.record.borrow().last
            && last_z.as_slice() == z
        {
            return Ok((*cost, grad.clone()));
        }
        let theta = self.map.to_box(z);
        let result = (self.objective.borrow_mut())(&theta);
        let mut record = self.record.borrow_mut();
        let evaluation = match result {
            Ok(e) if e.value.is_finite() && e.gradient.iter().all(|g| g.is_finite()) => e,
            Ok(_) => {
                let err = GpError::NonFinite {
                    what: "objective".into(),
                    index: 0,
                };
                record.failure = Some(err.clone());
                return Err(ArgminError::new(err));
            }
            Err(err) => {
                record.failure = Some(err.clone());
                return Err(ArgminError::new(err));
            }
        };
        record.jitter = record.jitter.max(evaluation.jitter);
        if record
            .best
            .as_ref()
            .is_none_or(|(_, v)| evaluation.value > *v)
        {
            record.best = Some((theta, evaluation.value));
        }
        let slope = self.map.slope(z);
        let cost = -evaluation.value / self.scale;
        let grad: Vec<f64> = evaluation
            .gradient
            .iter()
            .zip(&slope)
            .map(|(g, s)| -g * s / self.scale)
            .collect();
        record.last = Some((z.to_vec(), cost, grad.clone()));
        Ok((cost, grad))
    }
}

impl CostFunction for ArgminProblem<'_, '_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, z: &Vec<f64>) -> Result<f64, ArgminError> {
        Ok(self.evaluate(z)?.0)
    }
}

impl Gradient for ArgminProblem<'_, '_, '_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, z: &Vec<f64>) -> Result<Vec<f64>, ArgminError> {
        Ok(self.evaluate(z)?.1)
    }
}

type LbfgsState = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;
type Lbfgs = LBFGS<MoreThuenteLineSearch<Vec<f64>, Vec<f64>, f64>, Vec<f64>, Vec<f64>, f64>;

/// Maximizes `objective` from `start` within `bounds` by L-BFGS. `on_iteration(iteration, best)`
/// runs after every iteration; an error from it (e.g. [`GpError::Cancelled`]) ends the run with that
/// error. An empty `start` (nothing free) evaluates once.
///
/// Errors: the start's evaluation failed (the error of the objective), or `on_iteration`'s error.
/// A failure later in the run ends it at the best point so far, with [`Outcome::note`] set.
pub fn maximize(
    objective: &mut ObjectiveFn<'_>,
    start: &[f64],
    bounds: &[(f64, f64)],
    settings: Settings,
    on_iteration: &mut dyn FnMut(usize, f64) -> Result<(), GpError>,
) -> Result<Outcome, GpError> {
    assert_eq!(start.len(), bounds.len(), "one bound per parameter");
    let map = BoxMap {
        bounds: bounds.to_vec(),
    };
    let record = RefCell::new(Record::default());
    let objective = RefCell::new(objective);
    let scale = if settings.scale > 0.0 {
        settings.scale
    } else {
        1.0
    };
    let problem_fn = ArgminProblem {
        objective: &objective,
        record: &record,
        map: &map,
        scale,
    };
    let z0 = map.to_free(&map.to_box(start));
    let first = problem_fn.evaluate(&z0);
    if first.is_err() || start.is_empty() {
        let mut record = record.into_inner();
        return match (record.failure.take(), record.best.take()) {
            (Some(err), _) => Err(err),
            (None, Some((theta, value))) => Ok(Outcome {
                theta,
                value,
                iterations: 0,
                stop: Stop::NothingFree,
                jitter: record.jitter,
                note: None,
            }),
            (None, None) => Err(GpError::AllRestartsFailed {
                restarts: 1,
                last: "no evaluation".into(),
            }),
        };
    }

    let mut problem = Problem::new(problem_fn);
    // argmin's own tests are off (zero tolerances never hold): the loop below applies ours.
    let mut solver: Lbfgs = LBFGS::new(MoreThuenteLineSearch::new(), MEMORY)
        .with_tolerance_grad(0.0)
        .and_then(|s| s.with_tolerance_cost(0.0))
        .expect("tolerances are non-negative");
    let state = LbfgsState::new()
        .param(z0)
        .max_iters(settings.max_iterations as u64);
    let tolerance = settings.tolerance;
    let mut stop = Stop::IterationCap;
    let mut iterations = 0;
    let mut note = None;
    match Solver::init(&mut solver, &mut problem, state) {
        Err(e) => {
            stop = Stop::LineSearch;
            note = Some(e.to_string());
        }
        Ok((mut state, _)) => {
            state.update();
            let mut previous = state.get_cost();
            loop {
                if let Some(reached) = converged(&state, previous, tolerance) {
                    stop = reached;
                    break;
                }
                if state.get_iter() >= settings.max_iterations as u64 {
                    break;
                }
                previous = state.get_cost();
                match solver.next_iter(&mut problem, state) {
                    Ok((next, _)) => state = next,
                    Err(e) => {
                        stop = if record.borrow().failure.is_some() {
                            Stop::EvaluationFailed
                        } else {
                            Stop::LineSearch
                        };
                        note = record.borrow().failure.as_ref().map(|_| e.to_string());
                        break;
                    }
                }
                state.update();
                state.increment_iter();
                iterations = state.get_iter() as usize;
                let best = record.borrow().best.as_ref().map_or(f64::NAN, |b| b.1);
                on_iteration(iterations, best)?;
            }
        }
    }
    let record = record.into_inner();
    let (theta, value) = record.best.expect("the start was evaluated");
    Ok(Outcome {
        theta,
        value,
        iterations,
        stop,
        jitter: record.jitter,
        note,
    })
}

/// The convergence criterion `state` meets, if any: `previous` is the scaled objective before the
/// last iteration (equal to the current one before the first).
fn converged(state: &LbfgsState, previous: f64, tolerance: Tolerance) -> Option<Stop> {
    let gradient = state.get_gradient().map_or(f64::INFINITY, |g| {
        g.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
    });
    if gradient < tolerance.gradient {
        return Some(Stop::Gradient);
    }
    let cost = state.get_cost();
    let change = (previous - cost).abs() / previous.abs().max(cost.abs()).max(1.0);
    (state.get_iter() > 0 && change < tolerance.relative_change).then_some(Stop::RelativeChange)
}
