//! `fit`: normalize, split the model into its GPs, optimize each from seeded restarts, report
//! every restart, and return the description in original units (docs/design.md §1.6, §1.7).

mod gauge;
mod informed;
pub(crate) mod restarts;
mod screen;

use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::folds;
use crate::hyperparameters::{Hyperparameters, ModelHyperparameters};
use crate::kronecker::grid;
use crate::layout::{Layout, TaskForm};
use crate::model::{FittedModel, Part, split, validate};
use crate::normalize::Normalization;
use crate::objective::{self, PathCounts, Workspace};
use crate::optimize::Stop;
use crate::parallelism::Parallelism;
use crate::spec::{DataKernel, ModelKind, ModelSpec, Objective};
use crate::training_data::TrainingData;

use restarts::{Tracker, starts};

/// Where a fit is, for progress reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The optimization run, 1-based: with more starts than are polished, every start's screening
    /// run, then the polishing runs (docs/design.md §1.6).
    pub restart: usize,
    /// Runs in all (for `independent`, summed over tasks).
    pub restarts: usize,
    /// `screening`, `polishing` or `optimizing` (a start optimized on all rows without screening);
    /// empty when nothing is optimized.
    #[serde(default)]
    pub phase: String,
    /// L-BFGS iteration within the restart.
    pub iteration: usize,
    /// Best objective found so far over all restarts.
    pub best_objective: Option<f64>,
}

/// What one restart did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartReport {
    /// For `independent`, the task this restart belongs to.
    pub task: Option<String>,
    /// The start, in original units.
    pub start: Hyperparameters,
    /// Where the start came from: `given` (the options' initial values), `default`, `similarity`
    /// (task features from the tasks' output correlations) or `random` (drawn around the first).
    #[serde(default)]
    pub origin: String,
    /// The objective reached (None when the restart failed).
    pub final_objective: Option<f64>,
    /// L-BFGS iterations (of the polishing run, for a polished restart).
    pub iterations: usize,
    /// Whether a convergence criterion was met (not the iteration cap).
    pub converged: bool,
    /// Why the optimization stopped: `gradient`, `objective_change` (the two convergence
    /// criteria), `nothing_free`, `iteration_cap`, `line_search` or `evaluation_failed`.
    #[serde(default)]
    pub stop: String,
    /// `screened` (a cheap run to find the start's basin, not polished), `polished` (screened,
    /// then optimized on all rows) or `optimized` (optimized on all rows from the start).
    #[serde(default)]
    pub phase: String,
    /// For a screened or polished restart, what the screening found.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub screening: Option<Screening>,
    /// The largest jitter a factorization needed.
    pub jitter: f64,
    /// Why the restart failed, if it did.
    pub error: Option<String>,
}

/// The screening run of a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Screening {
    /// The rows it ran on (all of them, or a subset of each task's).
    pub rows: usize,
    /// The objective it reached on them (comparable with the polished objective only when all
    /// rows were used).
    pub objective: Option<f64>,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// Why it stopped (as [`RestartReport::stop`]).
    pub stop: String,
}

/// How one GP of a fit was evaluated (docs/design.md §1.10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InferenceReport {
    /// For `independent`, the task of this GP.
    pub task: Option<String>,
    /// `kronecker` (every evaluation on the grid's structure), `dense` (none), or `mixed` (the
    /// structure gave way to the dense path at some values).
    pub path: String,
    /// The grid in its rows, if there is one.
    pub grid: Option<GridReport>,
    /// Evaluations on the grid's structure.
    pub kronecker_evaluations: usize,
    /// Evaluations on the dense path.
    pub dense_evaluations: usize,
}

/// The grid found in a GP's rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridReport {
    /// Tasks on the grid.
    pub tasks: usize,
    /// Input vectors every one of them has.
    pub points: usize,
    /// Rows off the grid.
    pub off_grid_rows: usize,
    /// Whether the vectors are every combination of per-input levels (a full factorial design).
    pub factorial: bool,
    /// Whether the structure is cheaper than the dense path for these rows (else it is not used).
    pub pays: bool,
}

/// The outcome of a fit besides the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The best objective (in normalized units, as optimized).
    pub objective: f64,
    /// `log p(y | X)` of the raw outputs at the chosen hyperparameters (with the Jacobian of the
    /// output normalization).
    pub log_marginal_likelihood: f64,
    /// Every restart.
    pub restarts: Vec<RestartReport>,
    /// How each GP was evaluated.
    #[serde(default)]
    pub inference: Vec<InferenceReport>,
}

/// A fitted model and its report.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The model.
    pub model: FittedModel,
    /// How it was found.
    pub report: FitReport,
}

/// Fits `spec` to `data`, the dense work on `parallelism`'s threads. `progress` is called at
/// least once per L-BFGS iteration; `cancel` is polled between iterations and ends the fit with
/// [`GpError::Cancelled`].
///
/// Restarts run one after another (no parallel reduction), so the same seed gives bit-identical
/// results. Under `independent` every task is its own GP with `restarts` restarts of its own (the
/// normalization constants are the model's, shared by its tasks, so that tasks with very few rows
/// are standardized sensibly). With `optimize: false` the given (or default) hyperparameters are
/// final. When nothing is free (all fixed) one restart evaluates the start.
pub fn fit(
    data: TrainingData,
    spec: &ModelSpec,
    parallelism: Parallelism,
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<Fit, GpError> {
    validate(spec, &data)?;
    let normalization = Normalization::for_spec(&data, spec.kernel, spec.options.normalize);
    let parts = split(spec, &normalization.apply(&data)?)?;
    let initial = initial_per_part(spec, data.task_count(), parts.len())?;
    let restarts_each = if spec.options.optimize {
        screen::runs(spec.options.restarts)
    } else {
        0
    };
    let mut tracker = Tracker {
        done: 0,
        total: restarts_each * parts.len(),
        best: None,
        progress,
        cancel,
        phase: "optimizing",
    };
    let mut objective_total = 0.0;
    let mut reports = Vec::new();
    let mut inference = Vec::with_capacity(parts.len());
    let mut found = Vec::with_capacity(parts.len());
    let shared = Shared {
        data: &data,
        normalization: &normalization,
        parallelism,
    };
    for (index, part) in parts.iter().enumerate() {
        let start = initial[index]
            .as_ref()
            .map(|h| normalization.hyperparameters_to_normalized(h));
        let (h, value, paths) = fit_part(part, index, start, &shared, &mut tracker, &mut reports)?;
        let task = part.task.map(|t| data.task_names()[t].clone());
        inference.push(inference_report(&part.data, part.spec.kernel, task, paths));
        objective_total += value;
        found.push(normalization.hyperparameters_to_original(&h));
    }
    let hyperparameters = match spec.kind {
        ModelKind::Independent => ModelHyperparameters::PerTask(found),
        _ => ModelHyperparameters::Shared(found.remove(0)),
    };
    let model = FittedModel::from_parts(spec.clone(), data, normalization, hyperparameters);
    let log_marginal_likelihood = model.posterior_with(parallelism)?.log_marginal_likelihood();
    Ok(Fit {
        model,
        report: FitReport {
            objective: objective_total,
            log_marginal_likelihood,
            restarts: reports,
            inference,
        },
    })
}

/// The inference report of the GP of `task` (for `independent`; else `None`) on the normalized
/// rows `data` with data kernel `kernel`, evaluated `paths` times on each path.
pub(crate) fn inference_report(
    data: &TrainingData,
    kernel: DataKernel,
    task: Option<String>,
    paths: PathCounts,
) -> InferenceReport {
    let grid = grid::find(data).map(|g| GridReport {
        tasks: g.tasks.len(),
        points: g.points,
        off_grid_rows: g.off_rows(),
        factorial: g.levels.is_some(),
        pays: g.pays(kernel),
    });
    let path = match (paths.kronecker, paths.dense) {
        (0, _) => "dense",
        (_, 0) => "kronecker",
        _ => "mixed",
    };
    InferenceReport {
        task,
        path: path.into(),
        grid,
        kronecker_evaluations: paths.kronecker,
        dense_evaluations: paths.dense,
    }
}

/// The note of a part whose outputs are constant.
const CONSTANT_OUTPUTS: &str =
    "the outputs are constant: no hyperparameter can be learned from them, the start is kept";

/// Whether normalized outputs are constant: a spread (max − min) below rounding of their
/// magnitude, or a single row.
fn constant(outputs: &[f64]) -> bool {
    let (lo, hi) = outputs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| {
            (lo.min(y), hi.max(y))
        });
    let magnitude = lo.abs().max(hi.abs()).max(1.0);
    hi - lo <= 1e-12 * magnitude
}

/// Starting values per part (original units) from `spec.options.initial`: `independent` takes
/// one set per task, or one shared set used for every task; other kinds one set.
fn initial_per_part(
    spec: &ModelSpec,
    tasks: usize,
    parts: usize,
) -> Result<Vec<Option<Hyperparameters>>, GpError> {
    match (&spec.options.initial, spec.kind) {
        (None, _) => Ok(vec![None; parts]),
        (Some(ModelHyperparameters::Shared(h)), _) => Ok(vec![Some(h.clone()); parts]),
        (Some(ModelHyperparameters::PerTask(v)), ModelKind::Independent) if v.len() == tasks => {
            Ok(v.iter().cloned().map(Some).collect())
        }
        (Some(ModelHyperparameters::PerTask(v)), ModelKind::Independent) => {
            Err(GpError::DimensionMismatch {
                what: "hyperparameters (one set per task)".into(),
                expected: tasks,
                got: v.len(),
            })
        }
        (Some(ModelHyperparameters::PerTask(_)), _) => Err(GpError::InvalidSpec {
            field: "hyperparameters".into(),
            message: "one set per task is for independent models only".into(),
        }),
    }
}

/// What the GPs of one fit share.
struct Shared<'a> {
    /// The model's rows, original units.
    data: &'a TrainingData,
    normalization: &'a Normalization,
    parallelism: Parallelism,
}

/// Optimizes one GP; returns its hyperparameters (normalized units) and objective.
fn fit_part(
    part: &Part,
    index: usize,
    start: Option<Hyperparameters>,
    shared: &Shared<'_>,
    tracker: &mut Tracker<'_>,
    reports: &mut Vec<RestartReport>,
) -> Result<(Hyperparameters, f64, PathCounts), GpError> {
    let Shared {
        data,
        normalization,
        parallelism,
    } = *shared;
    let spec = &part.spec;
    let layout = Layout::new(spec, &part.data)?;
    let start_given = start.is_some();
    let h0 = start.unwrap_or_else(|| layout.default_hyperparameters());
    let theta0 = layout.to_theta(&h0)?;
    // Parts get distinct, seed-determined streams (starts) but the same folds rule.
    let seed = spec.options.seed;
    let part_seed = seed.wrapping_add((index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let fold_index = match spec.objective {
        Objective::CrossValidation { folds: j } => Some(folds::assign(
            part.data.tasks(),
            part.data.task_count(),
            j,
            seed,
        )),
        Objective::MarginalLikelihood => None,
    };
    // The start alone, without gradient, in buffers of its own.
    let mut start_workspace = Workspace::new(parallelism);
    let mut evaluate_start = || {
        objective::evaluate_in(
            &mut start_workspace,
            spec,
            &layout,
            &part.data,
            fold_index.as_deref(),
            &theta0,
            false,
        )
    };
    let task_name = part.task.map(|t| data.task_names()[t].clone());
    if spec.options.optimize && !layout.is_empty() && constant(part.data.outputs()) {
        // Constant outputs carry no information on the hyperparameters: every objective grows
        // without bound as the signal and noise variances shrink, so an optimizer only runs them
        // into their bounds and leaves a covariance singular to rounding (and every later
        // adaptation with it). The start stands, and the report says why.
        let e = evaluate_start()?;
        tracker.done += screen::runs(spec.options.restarts);
        reports.push(RestartReport {
            task: task_name,
            start: normalization.hyperparameters_to_original(&h0),
            origin: if start_given { "given" } else { "default" }.into(),
            final_objective: Some(e.value),
            iterations: 0,
            converged: true,
            stop: Stop::NothingFree.name().into(),
            phase: "optimized".into(),
            screening: None,
            jitter: e.jitter,
            error: Some(CONSTANT_OUTPUTS.into()),
        });
        return Ok((h0, e.value, start_workspace.paths()));
    }
    if !spec.options.optimize {
        (tracker.progress)(&Progress {
            restart: 0,
            restarts: 0,
            phase: String::new(),
            iteration: 0,
            best_objective: None,
        });
        let e = evaluate_start()?;
        // "As given": the start itself, not its round trip through θ (which clamps and rounds).
        return Ok((h0, e.value, start_workspace.paths()));
    }
    let count = if layout.is_empty() {
        1
    } else {
        spec.options.restarts
    };
    let gauge = gauge::Gauge::new(&layout, &theta0);
    let coordinates = Coordinates {
        gauge: gauge.as_ref(),
    };
    let bounds = coordinates.bounds(&layout.bounds());
    let first = coordinates.reduce(&theta0);
    let mut starts = starts(&first, &bounds, count, part_seed);
    let mut origins = vec!["random"; starts.len()];
    origins[0] = if start_given { "given" } else { "default" };
    // The second start: the features the tasks' output correlations suggest.
    if let (TaskForm::Features { dim }, true) = (layout.task, gauge.is_some() && count >= 2)
        && let Some(h) = informed::features_start(&part.data, spec.kernel, &h0, dim)
        && let Ok(theta) = layout.to_theta(&h)
    {
        starts[1] = coordinates.reduce(&theta);
        origins[1] = "similarity";
    }
    let problem = screen::Problem {
        spec,
        layout: &layout,
        data: &part.data,
        folds: fold_index.as_deref(),
        parallelism,
        coordinates,
        seed: part_seed,
    };
    let (runs, paths) = screen::screen_and_polish(
        &problem,
        &starts,
        &bounds,
        spec.options.max_iterations,
        tracker,
    )?;
    // Progress totals planned every start's runs.
    tracker.done += screen::runs(spec.options.restarts) - screen::runs(count);
    for (run, origin) in runs.iter().zip(&origins) {
        let origin = (*origin).to_owned();
        let start = normalization
            .hyperparameters_to_original(&layout.from_theta(&coordinates.expand(&run.start)));
        let screening = run.screening.as_ref().map(|r| Screening {
            rows: r.rows,
            objective: r.result.as_ref().ok().map(|o| o.value),
            iterations: r.result.as_ref().map_or(0, |o| o.iterations),
            stop: r
                .result
                .as_ref()
                .map_or(Stop::EvaluationFailed.name(), |o| o.stop.name())
                .into(),
        });
        let phase = run.phase.name().into();
        reports.push(match &run.result {
            Some(Ok(o)) => RestartReport {
                task: task_name.clone(),
                start,
                origin: origin.clone(),
                final_objective: Some(o.value),
                iterations: o.iterations,
                converged: o.stop.converged(),
                stop: o.stop.name().into(),
                phase,
                screening,
                jitter: o.jitter,
                error: o.note.clone(),
            },
            None => {
                let screened = run.screening.as_ref().and_then(|r| r.result.as_ref().ok());
                // A screening on all rows reached a value of the fit's own objective.
                let comparable = run
                    .screening
                    .as_ref()
                    .is_some_and(|r| r.rows == part.data.len());
                RestartReport {
                    task: task_name.clone(),
                    start,
                    origin: origin.clone(),
                    final_objective: screened.filter(|_| comparable).map(|o| o.value),
                    iterations: screened.map_or(0, |o| o.iterations),
                    converged: screened.is_some_and(|o| o.stop.converged()),
                    stop: screened
                        .map_or(Stop::EvaluationFailed, |o| o.stop)
                        .name()
                        .into(),
                    phase,
                    screening,
                    jitter: screened.map_or(0.0, |o| o.jitter),
                    error: run
                        .screening
                        .as_ref()
                        .and_then(|r| r.result.as_ref().err())
                        .map(|e| e.to_string()),
                }
            }
            Some(Err(e)) => RestartReport {
                task: task_name.clone(),
                start,
                origin: origin.clone(),
                final_objective: None,
                iterations: 0,
                converged: false,
                stop: Stop::EvaluationFailed.name().into(),
                phase,
                screening,
                jitter: 0.0,
                error: Some(e.to_string()),
            },
        });
    }
    let best = runs
        .iter()
        .filter_map(|r| r.result.as_ref().and_then(|o| o.as_ref().ok()))
        .fold(None::<&crate::optimize::Outcome>, |b, o| match b {
            Some(b) if b.value >= o.value => Some(b),
            _ => Some(o),
        });
    match best {
        Some(outcome) => Ok((
            layout.from_theta(&coordinates.expand(&outcome.theta)),
            outcome.value,
            paths,
        )),
        None => Err(GpError::AllRestartsFailed {
            restarts: runs.len(),
            last: runs
                .iter()
                .rev()
                .find_map(|r| match &r.result {
                    Some(Err(e)) => Some(e.to_string()),
                    _ => r
                        .screening
                        .as_ref()
                        .and_then(|s| s.result.as_ref().err())
                        .map(|e| e.to_string()),
                })
                .unwrap_or_else(|| "no restart ran".into()),
        }),
    }
}

/// The coordinates a fit optimizes in: `θ` itself, or the reduced coordinates of the task
/// features' gauge (`gauge.rs`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Coordinates<'a> {
    gauge: Option<&'a gauge::Gauge>,
}

impl Coordinates<'_> {
    pub(crate) fn reduce(&self, theta: &[f64]) -> Vec<f64> {
        self.gauge
            .map_or_else(|| theta.to_vec(), |g| g.reduce(theta))
    }
    pub(crate) fn expand(&self, omega: &[f64]) -> Vec<f64> {
        self.gauge
            .map_or_else(|| omega.to_vec(), |g| g.expand(omega))
    }
    pub(crate) fn gradient(&self, omega: &[f64], theta_gradient: Vec<f64>) -> Vec<f64> {
        match self.gauge {
            Some(g) => g.gradient(omega, &theta_gradient),
            None => theta_gradient,
        }
    }
    fn bounds(&self, theta_bounds: &[(f64, f64)]) -> Vec<(f64, f64)> {
        self.gauge
            .map_or_else(|| theta_bounds.to_vec(), |g| g.bounds(theta_bounds))
    }
}
