//! Task features shared by several outputs (docs/design.md §1.12): one load is one physical
//! thing, so every output of a model may see the tasks through one set of features `φ`, each
//! output keeping its own data kernel, signal variance and noise.
//!
//! The joint objective is the sum of the outputs' objectives, each evaluated with the shared
//! features in place of its own; its gradient is each output's gradient for that output's own
//! parameters and the sum of the outputs' feature gradients for `φ`. The joint coordinates `ω`
//! are `φ`'s free coordinates (in the first output's order) followed by each output's other free
//! coordinates, in output order.
//!
//! A joint fit gives one [`Fit`] per output: an ordinary fitted model whose task features are the
//! shared ones, so prediction, adaptation and storage treat it like any other.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::GpError;
use crate::fit::restarts::starts;
use crate::fit::{Fit, FitReport, Progress, RestartReport, inference_report};
use crate::folds;
use crate::hyperparameters::ModelHyperparameters;
use crate::layout::{Layout, Role};
use crate::model::FittedModel;
use crate::normalize::Normalization;
use crate::objective::{self, Evaluation, Workspace};
use crate::optimize::{Settings, Stop, Tolerance, maximize};
use crate::parallelism::Parallelism;
use crate::spec::{ModelKind, ModelSpec, Objective, TaskSimilarity};
use crate::training_data::TrainingData;

/// One output of a joint problem: its spec, its normalized rows, their layout and folds.
#[derive(Debug)]
struct Output {
    spec: ModelSpec,
    data: TrainingData,
    layout: Layout,
    folds: Option<Vec<usize>>,
}

/// The joint objective of several outputs sharing their task features (normalized units).
#[derive(Debug)]
pub struct SharedProblem {
    outputs: Vec<Output>,
    /// Per output: the index in its `θ` of each shared coordinate, in `ω`'s order.
    shared: Vec<Vec<usize>>,
    /// Per output: the indices in its `θ` of its own coordinates, in order.
    own: Vec<Vec<usize>>,
}

impl SharedProblem {
    /// The joint problem of `outputs` (each spec with its normalized rows). Every output must be
    /// a `multitask` model with learned `features` of one dimension, on the same tasks.
    pub fn new(outputs: Vec<(ModelSpec, TrainingData)>) -> Result<Self, GpError> {
        let invalid = |message: String| GpError::InvalidSpec {
            field: "task_similarity".into(),
            message,
        };
        let Some((first_spec, first_data)) = outputs.first() else {
            return Err(GpError::EmptyData);
        };
        let TaskSimilarity::Features { dim } = first_spec.task_similarity else {
            return Err(invalid("shared task features need `features`".into()));
        };
        let tasks = first_data.task_names().to_vec();
        let mut built = Vec::with_capacity(outputs.len());
        let mut shared = Vec::with_capacity(outputs.len());
        let mut own = Vec::with_capacity(outputs.len());
        let mut roles: Option<Vec<Role>> = None;
        for (spec, data) in outputs {
            if spec.kind != ModelKind::Multitask
                || spec.task_similarity != (TaskSimilarity::Features { dim })
            {
                return Err(invalid(format!(
                    "every output sharing task features must be multitask with features of \
                     dimension {dim}"
                )));
            }
            if data.task_names() != tasks.as_slice() {
                return Err(invalid(
                    "outputs sharing task features must have the same tasks".into(),
                ));
            }
            let layout = Layout::new(&spec, &data)?;
            let free: Vec<Role> = layout
                .entries
                .iter()
                .filter(|e| e.free)
                .map(|e| e.role)
                .collect();
            let features: Vec<Role> = free
                .iter()
                .copied()
                .filter(|r| matches!(r, Role::Feature(..)))
                .collect();
            let order = roles.get_or_insert_with(|| features.clone());
            if *order != features {
                return Err(invalid(
                    "outputs sharing task features must free the same features".into(),
                ));
            }
            shared.push(
                order
                    .iter()
                    .map(|r| free.iter().position(|f| f == r).expect("a free feature"))
                    .collect(),
            );
            own.push(
                free.iter()
                    .enumerate()
                    .filter(|(_, r)| !matches!(r, Role::Feature(..)))
                    .map(|(i, _)| i)
                    .collect(),
            );
            let folds = match spec.objective {
                Objective::CrossValidation { folds: j } => Some(folds::assign(
                    data.tasks(),
                    data.task_count(),
                    j,
                    spec.options.seed,
                )),
                Objective::MarginalLikelihood => None,
            };
            built.push(Output {
                spec,
                data,
                layout,
                folds,
            });
        }
        Ok(Self {
            outputs: built,
            shared,
            own,
        })
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Length of `ω`.
    pub fn len(&self) -> usize {
        self.shared[0].len() + self.own.iter().map(Vec::len).sum::<usize>()
    }

    /// Whether nothing is free.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Output `o`'s layout.
    pub fn layout(&self, o: usize) -> &Layout {
        &self.outputs[o].layout
    }

    /// `ω` from each output's `θ` (the shared coordinates from the first output's).
    pub fn join(&self, thetas: &[Vec<f64>]) -> Vec<f64> {
        let mut omega: Vec<f64> = self.shared[0].iter().map(|&i| thetas[0][i]).collect();
        for (o, own) in self.own.iter().enumerate() {
            omega.extend(own.iter().map(|&i| thetas[o][i]));
        }
        omega
    }

    /// Each output's `θ` at `ω`.
    pub fn split(&self, omega: &[f64]) -> Vec<Vec<f64>> {
        let k = self.shared[0].len();
        let mut at = k;
        (0..self.outputs.len())
            .map(|o| {
                let mut theta = vec![0.0; self.outputs[o].layout.len()];
                for (s, &i) in self.shared[o].iter().enumerate() {
                    theta[i] = omega[s];
                }
                for &i in &self.own[o] {
                    theta[i] = omega[at];
                    at += 1;
                }
                theta
            })
            .collect()
    }

    /// Bounds of `ω`.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        let per: Vec<Vec<(f64, f64)>> = self.outputs.iter().map(|o| o.layout.bounds()).collect();
        let mut bounds: Vec<(f64, f64)> = self.shared[0].iter().map(|&i| per[0][i]).collect();
        for (o, own) in self.own.iter().enumerate() {
            bounds.extend(own.iter().map(|&i| per[o][i]));
        }
        bounds
    }

    /// Buffers for [`SharedProblem::evaluate_in`], one per output.
    pub fn workspaces(&self, parallelism: Parallelism) -> Vec<Workspace> {
        self.outputs
            .iter()
            .map(|_| Workspace::new(parallelism))
            .collect()
    }

    /// The joint objective at `ω` (and its gradient): the sum over outputs, the two halves of them
    /// side by side when the workspaces lend threads.
    pub fn evaluate_in(
        &self,
        workspaces: &mut [Workspace],
        omega: &[f64],
        with_gradient: bool,
    ) -> Result<Evaluation, GpError> {
        if omega.len() != self.len() {
            return Err(GpError::DimensionMismatch {
                what: "omega".into(),
                expected: self.len(),
                got: omega.len(),
            });
        }
        let thetas = self.split(omega);
        let evaluate = |outputs: &[Output], thetas: &[Vec<f64>], workspaces: &mut [Workspace]| {
            outputs
                .iter()
                .zip(thetas)
                .zip(workspaces)
                .map(|((output, theta), workspace)| {
                    objective::evaluate_in(
                        workspace,
                        &output.spec,
                        &output.layout,
                        &output.data,
                        output.folds.as_deref(),
                        theta,
                        with_gradient,
                    )
                })
                .collect::<Vec<_>>()
        };
        // With threads lent, the two halves of the outputs are evaluated side by side (each
        // evaluation is the same whichever thread runs it; the sum below keeps output order).
        let parallel = workspaces
            .first()
            .is_some_and(|w| w.parallelism().is_parallel());
        let evaluations = if parallel && self.outputs.len() > 1 {
            let mid = self.outputs.len() / 2;
            let (first_outputs, last_outputs) = self.outputs.split_at(mid);
            let (first_thetas, last_thetas) = thetas.split_at(mid);
            let (first_spaces, last_spaces) = workspaces.split_at_mut(mid);
            let (mut first, last) = rayon::join(
                || evaluate(first_outputs, first_thetas, first_spaces),
                || evaluate(last_outputs, last_thetas, last_spaces),
            );
            first.extend(last);
            first
        } else {
            evaluate(&self.outputs, &thetas, workspaces)
        };
        let mut value = 0.0;
        let mut jitter: f64 = 0.0;
        let mut gradient = vec![0.0; if with_gradient { omega.len() } else { 0 }];
        let k = self.shared[0].len();
        let mut at = k;
        for (o, e) in evaluations.into_iter().enumerate() {
            let e = e?;
            value += e.value;
            jitter = jitter.max(e.jitter);
            if with_gradient {
                for (s, &i) in self.shared[o].iter().enumerate() {
                    gradient[s] += e.gradient[i];
                }
                for &i in &self.own[o] {
                    gradient[at] = e.gradient[i];
                    at += 1;
                }
            }
        }
        Ok(Evaluation {
            value,
            gradient,
            jitter,
        })
    }
}

/// Fits `outputs` (each spec with its rows in original units) with one set of task features for
/// all: `restarts` (of the first spec's options) seeded starts around the outputs' defaults, each
/// optimized by L-BFGS on the joint objective, the best kept. Every output's report holds the
/// joint restarts and the joint objective.
pub fn fit_shared(
    outputs: Vec<(ModelSpec, TrainingData)>,
    parallelism: Parallelism,
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<Vec<Fit>, GpError> {
    let Some((first, _)) = outputs.first() else {
        return Err(GpError::EmptyData);
    };
    let options = first.options.clone();
    let mut normalizations = Vec::with_capacity(outputs.len());
    let mut normalized = Vec::with_capacity(outputs.len());
    for (spec, data) in &outputs {
        crate::model::validate(spec, data)?;
        let normalization = Normalization::for_spec(data, spec.kernel, spec.options.normalize);
        normalized.push((spec.clone(), normalization.apply(data)?));
        normalizations.push(normalization);
    }
    let problem = SharedProblem::new(normalized)?;
    // The first start: each output's given hyperparameters (the features from the first
    // output's), or its defaults.
    let given = |o: usize| match &outputs[o].0.options.initial {
        Some(ModelHyperparameters::Shared(h)) => Some(h),
        _ => None,
    };
    let firsts: Vec<Vec<f64>> = (0..problem.outputs())
        .map(|o| {
            let layout = problem.layout(o);
            let start = match given(o) {
                Some(h) => normalizations[o].hyperparameters_to_normalized(h),
                None => layout.default_hyperparameters(),
            };
            layout.to_theta(&start)
        })
        .collect::<Result<_, _>>()?;
    let first_start = problem.join(&firsts);
    let origin = if given(0).is_some() {
        "given"
    } else {
        "default"
    };
    if !options.optimize {
        return as_given(outputs, normalizations, &problem, &first_start, parallelism);
    }
    let bounds = problem.bounds();
    let count = if problem.is_empty() {
        1
    } else {
        options.restarts.max(1)
    };
    let starts = starts(&first_start, &bounds, count, options.seed);
    let rows: usize = outputs.iter().map(|(_, d)| d.len()).sum();
    let settings = Settings {
        max_iterations: options.max_iterations,
        scale: rows as f64,
        tolerance: Tolerance::TIGHT,
    };
    let mut workspaces = problem.workspaces(parallelism);
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut runs = Vec::with_capacity(starts.len());
    for (r, start) in starts.iter().enumerate() {
        let best_so_far = best.as_ref().map(|(_, v)| *v);
        let mut objective = |omega: &[f64]| -> Result<Evaluation, GpError> {
            problem.evaluate_in(&mut workspaces, omega, true)
        };
        let mut on_iteration = |iteration: usize, value: f64| -> Result<(), GpError> {
            if cancel.load(Ordering::Relaxed) {
                return Err(GpError::Cancelled);
            }
            progress(&Progress {
                restart: r + 1,
                restarts: starts.len(),
                phase: "optimizing".into(),
                iteration,
                best_objective: Some(best_so_far.map_or(value, |b| b.max(value))),
            });
            Ok(())
        };
        let outcome = maximize(&mut objective, start, &bounds, settings, &mut on_iteration);
        if let Err(GpError::Cancelled) = outcome {
            return Err(GpError::Cancelled);
        }
        if let Ok(o) = &outcome
            && best.as_ref().is_none_or(|(_, v)| o.value > *v)
        {
            best = Some((o.theta.clone(), o.value));
        }
        runs.push((start.clone(), r, outcome));
    }
    let Some((omega, value)) = best else {
        return Err(GpError::AllRestartsFailed {
            restarts: runs.len(),
            last: runs
                .iter()
                .rev()
                .find_map(|(_, _, o)| o.as_ref().err().map(|e| e.to_string()))
                .unwrap_or_else(|| "no restart ran".into()),
        });
    };
    let thetas = problem.split(&omega);
    let mut fits = Vec::with_capacity(outputs.len());
    for (o, ((spec, data), normalization)) in outputs.into_iter().zip(normalizations).enumerate() {
        let layout = problem.layout(o);
        let restarts: Vec<RestartReport> = runs
            .iter()
            .map(|(start, r, outcome)| {
                let start_theta = &problem.split(start)[o];
                let start =
                    normalization.hyperparameters_to_original(&layout.from_theta(start_theta));
                let origin = if *r == 0 { origin } else { "random" }.to_owned();
                match outcome {
                    Ok(run) => RestartReport {
                        task: None,
                        start,
                        origin,
                        final_objective: Some(run.value),
                        iterations: run.iterations,
                        converged: run.stop.converged(),
                        stop: run.stop.name().into(),
                        phase: "optimized".into(),
                        screening: None,
                        jitter: run.jitter,
                        error: run.note.clone(),
                    },
                    Err(e) => RestartReport {
                        task: None,
                        start,
                        origin,
                        final_objective: None,
                        iterations: 0,
                        converged: false,
                        stop: Stop::EvaluationFailed.name().into(),
                        phase: "optimized".into(),
                        screening: None,
                        jitter: 0.0,
                        error: Some(e.to_string()),
                    },
                }
            })
            .collect();
        let h = normalization.hyperparameters_to_original(&layout.from_theta(&thetas[o]));
        let model =
            FittedModel::from_parts(spec, data, normalization, ModelHyperparameters::Shared(h));
        let log_marginal_likelihood = model.posterior_with(parallelism)?.log_marginal_likelihood();
        fits.push(Fit {
            model,
            report: FitReport {
                objective: value,
                log_marginal_likelihood,
                restarts,
                inference: vec![inference_report(
                    &problem.outputs[o].data,
                    problem.outputs[o].spec.kernel,
                    None,
                    workspaces[o].paths(),
                )],
            },
        });
    }
    Ok(fits)
}

/// The fits of `optimize: false`: every output with the hyperparameters given (the features of
/// the first output's), evaluated once, no restart run.
fn as_given(
    outputs: Vec<(ModelSpec, TrainingData)>,
    normalizations: Vec<Normalization>,
    problem: &SharedProblem,
    omega: &[f64],
    parallelism: Parallelism,
) -> Result<Vec<Fit>, GpError> {
    let mut workspaces = problem.workspaces(parallelism);
    let value = problem.evaluate_in(&mut workspaces, omega, false)?.value;
    let thetas = problem.split(omega);
    outputs
        .into_iter()
        .zip(normalizations)
        .enumerate()
        .map(|(o, ((spec, data), normalization))| {
            let h = normalization
                .hyperparameters_to_original(&problem.layout(o).from_theta(&thetas[o]));
            let model =
                FittedModel::from_parts(spec, data, normalization, ModelHyperparameters::Shared(h));
            let log_marginal_likelihood =
                model.posterior_with(parallelism)?.log_marginal_likelihood();
            Ok(Fit {
                model,
                report: FitReport {
                    objective: value,
                    log_marginal_likelihood,
                    restarts: Vec::new(),
                    inference: vec![inference_report(
                        &problem.outputs[o].data,
                        problem.outputs[o].spec.kernel,
                        None,
                        workspaces[o].paths(),
                    )],
                },
            })
        })
        .collect()
}
