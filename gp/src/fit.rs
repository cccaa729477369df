//! `fit`: normalize, split the model into its GPs, optimize each from seeded restarts, report
//! every restart, and return the description in original units (docs/design.md §1.6, §1.7).

pub(crate) mod restarts;

use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::folds;
use crate::hyperparameters::{Hyperparameters, ModelHyperparameters};
use crate::layout::Layout;
use crate::model::{FittedModel, Part, split, validate};
use crate::normalize::Normalization;
use crate::objective::{self, Workspace};
use crate::optimize::Settings;
use crate::parallelism::Parallelism;
use crate::spec::{ModelKind, ModelSpec, Objective};
use crate::training_data::TrainingData;

use restarts::{Tracker, best, maximize_restarts, starts};

/// Where a fit is, for progress reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The restart running, 1-based.
    pub restart: usize,
    /// Restarts in all (for `independent`, summed over tasks).
    pub restarts: usize,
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
    /// The objective reached (None when the restart failed).
    pub final_objective: Option<f64>,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// Whether a convergence criterion was met (not the iteration cap).
    pub converged: bool,
    /// The largest jitter a factorization needed.
    pub jitter: f64,
    /// Why the restart failed, if it did.
    pub error: Option<String>,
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
        spec.options.restarts
    } else {
        0
    };
    let mut tracker = Tracker {
        done: 0,
        total: restarts_each * parts.len(),
        best: None,
        progress,
        cancel,
    };
    let mut objective_total = 0.0;
    let mut reports = Vec::new();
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
        let (h, value) = fit_part(part, index, start, &shared, &mut tracker, &mut reports)?;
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
        },
    })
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
) -> Result<(Hyperparameters, f64), GpError> {
    let Shared {
        data,
        normalization,
        parallelism,
    } = *shared;
    let spec = &part.spec;
    let layout = Layout::new(spec, &part.data)?;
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
    let mut workspace = Workspace::new(parallelism);
    let mut evaluate = |theta: &[f64]| {
        objective::evaluate_in(
            &mut workspace,
            spec,
            &layout,
            &part.data,
            fold_index.as_deref(),
            theta,
            true,
        )
    };
    // The start alone, without gradient, in buffers of its own.
    let evaluate_start = || {
        objective::evaluate_in(
            &mut Workspace::new(parallelism),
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
        tracker.done += spec.options.restarts;
        reports.push(RestartReport {
            task: task_name,
            start: normalization.hyperparameters_to_original(&h0),
            final_objective: Some(e.value),
            iterations: 0,
            converged: true,
            jitter: e.jitter,
            error: Some(CONSTANT_OUTPUTS.into()),
        });
        return Ok((h0, e.value));
    }
    if !spec.options.optimize {
        (tracker.progress)(&Progress {
            restart: 0,
            restarts: 0,
            iteration: 0,
            best_objective: None,
        });
        let e = evaluate_start()?;
        // "As given": the start itself, not its round trip through θ (which clamps and rounds).
        return Ok((h0, e.value));
    }
    let bounds = layout.bounds();
    let count = if layout.is_empty() {
        1
    } else {
        spec.options.restarts
    };
    let starts = starts(&theta0, &bounds, count, part_seed);
    let settings = Settings {
        max_iterations: spec.options.max_iterations,
        scale: part.data.len() as f64,
    };
    let runs = maximize_restarts(&mut evaluate, &starts, &bounds, settings, tracker)?;
    for run in &runs {
        let start = normalization.hyperparameters_to_original(&layout.from_theta(&run.start));
        reports.push(match &run.result {
            Ok(o) => RestartReport {
                task: task_name.clone(),
                start,
                final_objective: Some(o.value),
                iterations: o.iterations,
                converged: o.converged,
                jitter: o.jitter,
                error: o.note.clone(),
            },
            Err(e) => RestartReport {
                task: task_name.clone(),
                start,
                final_objective: None,
                iterations: 0,
                converged: false,
                jitter: 0.0,
                error: Some(e.to_string()),
            },
        });
    }
    match best(&runs) {
        Some(b) => {
            let outcome = runs[b].result.as_ref().expect("best is a success");
            Ok((layout.from_theta(&outcome.theta), outcome.value))
        }
        None => Err(GpError::AllRestartsFailed {
            restarts: runs.len(),
            last: runs
                .last()
                .and_then(|r| r.result.as_ref().err())
                .map_or_else(|| "no restart ran".into(), |e| e.to_string()),
        }),
    }
}
