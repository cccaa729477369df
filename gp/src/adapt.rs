//! Adaptation to a new task from a few rows against the cached factor, and plain conditioning on
//! appended rows (docs/design.md §1.8).
//!
//! The data kernel and every known task's features stay fixed; only the new task's `D_φ` features
//! are optimized on `log p(y_new | y_old)` in the parent's normalized units (the Schur complement
//! of [`schur`] makes each evaluation independent of the old row count, and stays accurate for
//! nearly identical tasks), from a start at each known task's features and seeded random starts
//! ([`features`]). The child's factor is the parent's extended by the new rows (no
//! refactorization; [`child`]); its description holds the new task and rows, so
//! [`FittedModel::posterior`] rebuilds the same factor.
//!
//! With `optimize: false` the new task takes the features of the known task under which its rows
//! are most likely (the best of the known tasks' features by `log p(y_new | y_old)`).

mod child;
mod features;
mod schur;

use crate::covariance::task_noise_variance;
use crate::error::GpError;
use crate::factor::{Border, FactoredGp};
use crate::model::FittedModel;
use crate::objective::Evaluation;
use crate::predict::{Posterior, TaskId, unseen_task_row};
use crate::spec::{ModelKind, TaskSimilarity};
use crate::training_data::check_finite;

use child::{Extension, NewTaskParts, child, child_model};
use features::choose_features;
use schur::SchurPieces;

/// The rows of a task to add, original units.
#[derive(Debug, Clone, PartialEq)]
pub struct NewTask {
    /// The task's name (new for [`Posterior::adapt`], known or new for [`Posterior::condition`]).
    pub name: String,
    /// Its attributes (for `descriptors`; empty otherwise).
    pub attributes: Vec<f64>,
    /// Row-major `k × D` inputs.
    pub inputs: Vec<f64>,
    /// `k` outputs.
    pub outputs: Vec<f64>,
}

/// How to adapt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdaptOptions {
    /// Optimize the new task's features (true) or only condition with a default placement (false).
    pub optimize: bool,
    /// Starts for the new task's features (near each known task's features, then random).
    pub restarts: usize,
    /// Seed for the random starts.
    pub seed: u64,
    /// L-BFGS iterations per start.
    pub max_iterations: usize,
}

impl Default for AdaptOptions {
    fn default() -> Self {
        Self {
            optimize: true,
            restarts: 8,
            seed: 0,
            max_iterations: 100,
        }
    }
}

/// What adaptation found.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptReport {
    /// `log p(y_new | y_old)` at the chosen features (normalized units).
    pub objective: f64,
    /// The starts tried.
    pub starts: usize,
}

/// The child model.
#[derive(Debug, Clone)]
pub struct Adapted {
    /// The child's description (parent's rows plus the new ones).
    pub model: FittedModel,
    /// The child's posterior, its factor the parent's extended by the new rows.
    pub posterior: Posterior,
    /// What the optimization found.
    pub report: AdaptReport,
}

impl Posterior {
    /// Adds a new task from its rows: optimizes only its features on `log p(y_new | y_old)`.
    ///
    /// For `pooled` and for `descriptors` without extra features there is nothing to optimize:
    /// the rows are conditioned on with the task-kernel row the model implies.
    ///
    /// Errors: `independent` or `free_form` models ([`GpError::InvalidSpec`]: they have no way to
    /// relate a new task to the known ones), a task name the model knows, rows of the wrong
    /// dimension, non-finite values, no rows, a Schur complement that is not positive definite.
    pub fn adapt(&self, task: NewTask, options: AdaptOptions) -> Result<Adapted, GpError> {
        self.check_adaptable(&task)?;
        let objective = NewTaskObjective::new(self, &task)?;
        let (phi, starts) = if objective.dim() == 0 {
            (Vec::new(), 0)
        } else {
            choose_features(&objective.known, &options, &|phi: &[f64]| {
                let (value, gradient) = objective.evaluate(phi)?;
                Ok(Evaluation {
                    value,
                    gradient,
                    jitter: 0.0,
                })
            })?
        };
        self.adapted_with(task, &objective, phi, starts)
    }

    /// Errors of [`Posterior::adapt`] that depend on the model and the task's name alone.
    fn check_adaptable(&self, task: &NewTask) -> Result<(), GpError> {
        let spec = self.model().spec();
        if spec.kind == ModelKind::Independent
            || matches!(spec.task_similarity, TaskSimilarity::FreeForm { .. })
        {
            return Err(GpError::InvalidSpec {
                field: "task_similarity".into(),
                message: "adapting to a new task needs a multitask model with task features or \
                          descriptors, or a pooled model"
                    .into(),
            });
        }
        if self.task(&task.name).is_some() {
            return Err(GpError::InvalidSpec {
                field: "task".into(),
                message: format!(
                    "task {:?} is already known; condition on it instead",
                    task.name
                ),
            });
        }
        Ok(())
    }

    /// The child of `task` with its features at `phi` (found from `starts` starts).
    fn adapted_with(
        &self,
        task: NewTask,
        objective: &NewTaskObjective<'_>,
        phi: Vec<f64>,
        starts: usize,
    ) -> Result<Adapted, GpError> {
        let (c, c_self) = objective.row(&phi)?;
        let e = objective.pieces.evaluate(&c, c_self)?;
        let (v, l22) = objective.pieces.extension(&c, c_self)?;
        let features = (objective.dim() > 0).then_some(phi);
        let (model, posterior) = child(
            self,
            Extension {
                part: 0,
                task: self.model().data().task_count(),
                new_task: Some(NewTaskParts {
                    name: task.name,
                    attributes: objective.attributes.clone(),
                    features,
                }),
                inputs: &task.inputs,
                outputs: &task.outputs,
                border: Border {
                    v,
                    l22,
                    new_task: Some((c, c_self)),
                },
            },
        )?;
        Ok(Adapted {
            model,
            posterior,
            report: AdaptReport {
                objective: e.value,
                starts,
            },
        })
    }

    /// Adapts several outputs whose task features are shared (docs/design.md §1.12) to one new
    /// task: its features are fitted once, on the sum of the outputs' `log p(y_new | y_old)`
    /// over the rows each output is given, and every output's child takes them. Each pair is an
    /// output's posterior and its rows of the task (every output needs at least one).
    ///
    /// Errors: as [`Posterior::adapt`] for any output, and [`GpError::InvalidSpec`] when the
    /// outputs do not hold the same task features.
    pub fn adapt_shared(
        outputs: Vec<(&Posterior, NewTask)>,
        options: AdaptOptions,
    ) -> Result<Vec<Adapted>, GpError> {
        let mut objectives = Vec::with_capacity(outputs.len());
        for (posterior, task) in &outputs {
            posterior.check_adaptable(task)?;
            objectives.push(NewTaskObjective::new(posterior, task)?);
        }
        let Some(first) = objectives.first() else {
            return Ok(Vec::new());
        };
        if objectives.iter().any(|o| o.known != first.known) {
            return Err(GpError::InvalidSpec {
                field: "task_similarity".into(),
                message: "the outputs do not share their task features".into(),
            });
        }
        let (phi, starts) = if first.dim() == 0 {
            (Vec::new(), 0)
        } else {
            choose_features(&first.known, &options, &|phi: &[f64]| {
                let mut value = 0.0;
                let mut gradient = vec![0.0; phi.len()];
                for o in &objectives {
                    let (v, g) = o.evaluate(phi)?;
                    value += v;
                    gradient.iter_mut().zip(g).for_each(|(a, b)| *a += b);
                }
                Ok(Evaluation {
                    value,
                    gradient,
                    jitter: 0.0,
                })
            })?
        };
        outputs
            .into_iter()
            .zip(&objectives)
            .map(|((posterior, task), objective)| {
                posterior.adapted_with(task, objective, phi.clone(), starts)
            })
            .collect()
    }

    /// Appends rows to a known task without re-optimizing anything.
    ///
    /// The factor is extended by the rows, except in one case: under per-task noise, when the rows
    /// bring the task to [`crate::spec::PER_TASK_NOISE_MIN_ROWS`] rows, its old rows switch from
    /// the shared to the task's own noise, so the child is refactored from its description (with
    /// the threads this posterior was factored with).
    ///
    /// Errors: rows of the wrong dimension, non-finite values, no rows, a Schur complement that is
    /// not positive definite.
    pub fn condition(
        &self,
        task: TaskId,
        inputs: &[f64],
        outputs: &[f64],
    ) -> Result<Adapted, GpError> {
        let (part, local) = self.locate(task);
        let name = self.model().data().task_names()[task.index()].clone();
        let (x, y) = self.checked_rows(&name, inputs, outputs)?;
        let gp = &self.parts()[part];
        let before = gp.counts[local];
        let noise = task_noise_variance(&gp.spec, &gp.h, local, before + y.len());
        let (c, c_self) = gp.task_row(local);
        let pieces = SchurPieces::new(gp, &x, &y, &vec![noise; y.len()]);
        let e = pieces.evaluate(&c, c_self)?;
        let (v, l22) = pieces.extension(&c, c_self)?;
        let ext = Extension {
            part,
            task: task.index(),
            new_task: None,
            inputs,
            outputs,
            border: Border {
                v,
                l22,
                new_task: None,
            },
        };
        let report = AdaptReport {
            objective: e.value,
            starts: 0,
        };
        if before > 0 && noise != task_noise_variance(&gp.spec, &gp.h, local, before) {
            let model = child_model(self.model(), &ext)?;
            let posterior = model.posterior_with(self.parallelism())?;
            return Ok(Adapted {
                model,
                posterior,
                report,
            });
        }
        let (model, posterior) = child(self, ext)?;
        Ok(Adapted {
            model,
            posterior,
            report,
        })
    }

    /// Normalized inputs and outputs of new rows, checked.
    fn checked_rows(
        &self,
        name: &str,
        inputs: &[f64],
        outputs: &[f64],
    ) -> Result<(Vec<f64>, Vec<f64>), GpError> {
        if outputs.is_empty() {
            return Err(GpError::EmptyTask { task: name.into() });
        }
        let dim = self.model().data().dim();
        if inputs.len() != outputs.len() * dim {
            return Err(GpError::DimensionMismatch {
                what: "inputs".into(),
                expected: outputs.len() * dim,
                got: inputs.len(),
            });
        }
        check_finite("outputs", outputs)?;
        let x = self.normalized_inputs(inputs)?;
        Ok((x, self.model().normalization().outputs(outputs)))
    }

    /// The new task's attributes as the child stores them: the given ones; or, when the model's
    /// tasks have attributes its kernel does not read (not `descriptors`) and none are given, zeros.
    fn new_task_attributes(&self, given: &[f64]) -> Result<Vec<f64>, GpError> {
        let known = self.model().data().task_attributes();
        let Some(first) = known.first() else {
            return Ok(Vec::new());
        };
        let descriptors = matches!(
            self.model().spec().task_similarity,
            TaskSimilarity::Descriptors { .. }
        );
        if given.is_empty() && !descriptors {
            return Ok(vec![0.0; first.len()]);
        }
        if given.len() != first.len() {
            return Err(GpError::DimensionMismatch {
                what: "attributes".into(),
                expected: first.len(),
                got: given.len(),
            });
        }
        check_finite("attributes", given)?;
        Ok(given.to_vec())
    }
}

/// `log p(y_new | y_old)` of a new task's rows as a function of its features (normalized units),
/// with its gradient: the objective [`Posterior::adapt`] maximizes.
pub(crate) struct NewTaskObjective<'a> {
    gp: &'a FactoredGp,
    pieces: SchurPieces,
    /// The new task's attributes as the child stores them.
    attributes: Vec<f64>,
    /// The known tasks' features (empty when the kernel has none).
    known: Vec<Vec<f64>>,
}

impl<'a> NewTaskObjective<'a> {
    /// The objective of `task`'s rows against `posterior`'s factor. Errors on rows or attributes
    /// that do not fit the model.
    pub(crate) fn new(posterior: &'a Posterior, task: &NewTask) -> Result<Self, GpError> {
        let (x, y) = posterior.checked_rows(&task.name, &task.inputs, &task.outputs)?;
        let gp = &posterior.parts()[0];
        let attributes = posterior.new_task_attributes(&task.attributes)?;
        // The new task borrows the shared noise (its few rows cannot estimate their own).
        let pieces = SchurPieces::new(gp, &x, &y, &vec![gp.h.noise_variance; y.len()]);
        let known = gp.h.task_features.clone().unwrap_or_default();
        Ok(Self {
            gp,
            pieces,
            attributes,
            known,
        })
    }

    /// The dimension `D_φ` of the task features (0 when the kernel has none).
    fn dim(&self) -> usize {
        self.known.first().map_or(0, Vec::len)
    }

    /// The new task's task-kernel row and self-similarity with features `phi` (ignored when the
    /// kernel has no features).
    fn row(&self, phi: &[f64]) -> Result<(Vec<f64>, f64), GpError> {
        unseen_task_row(self.gp, &self.attributes, (self.dim() > 0).then_some(phi))
    }

    /// `log p(y_new | y_old)` at features `phi` and its gradient with respect to them, through
    /// `∂c_m/∂φ = −c_m (φ − φ_m)` (the task kernel is a product with `exp(−½‖φ − φ_m‖²)`).
    pub(crate) fn evaluate(&self, phi: &[f64]) -> Result<(f64, Vec<f64>), GpError> {
        let (c, c_self) = self.row(phi)?;
        let e = self.pieces.evaluate(&c, c_self)?;
        let gradient = (0..phi.len())
            .map(|d| {
                (0..self.known.len())
                    .map(|m| -e.gradient[m] * c[m] * (phi[d] - self.known[m][d]))
                    .sum()
            })
            .collect();
        Ok((e.value, gradient))
    }
}
