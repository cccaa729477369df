//! Adaptation to a new task from a few rows against the cached factor (Schur complement), and
//! plain conditioning on appended rows. (Owner: model work.)
//!
//! DESIGN §1 "Adaptation to a new load": the data kernel and every known task's features stay
//! fixed; only the new task's `D_φ` features are optimized on `log p(y_new | y_old)` in the parent's
//! normalized units (the Schur complement of `schur.rs` makes each evaluation independent of the
//! old row count, and stays accurate for nearly identical tasks), from
//! a start at each known task's features and seeded random starts. The child's factor is the
//! parent's extended by the new rows (no refactorization); its description holds the new task and
//! rows, so [`FittedModel::posterior`] rebuilds the same factor.
//!
//! With `optimize: false` the new task takes the features of the known task under which its rows
//! are most likely (the best of the known tasks' features by `log p(y_new | y_old)`).

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::extend::{Extension, NewTaskParts, child};
use crate::factored::task_noise;
use crate::objective::Evaluation;
use crate::optimize::{Settings, maximize};
use crate::predict::unseen_task_row;
use crate::schur::{SchurEvaluation, SchurPieces};
use crate::{FittedModel, GpError, ModelKind, Posterior, TaskSimilarity};

/// How far (per feature dimension) the new task's features may go beyond the known ones.
const FEATURE_MARGIN: f64 = 3.0;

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
        if self.model().data().task_index(&task.name).is_some() {
            return Err(GpError::InvalidSpec {
                field: "task".into(),
                message: format!(
                    "task {:?} is already known; condition on it instead",
                    task.name
                ),
            });
        }
        let (x, y) = self.checked_rows(&task.name, &task.inputs, &task.outputs)?;
        let gp = &self.parts()[0];
        let attributes = self.new_task_attributes(&task.attributes)?;
        let pieces = SchurPieces::new(gp, &x, &y, &vec![gp.h.noise_variance; y.len()]);
        let known = gp.h.task_features.clone().unwrap_or_default();
        let dim = known.first().map_or(0, Vec::len);
        let evaluate = |phi: &[f64]| -> Result<(SchurEvaluation, Vec<f64>, f64), GpError> {
            let (c, c_self) = unseen_task_row(gp, &attributes, (dim > 0).then_some(phi))?;
            let e = pieces.evaluate(&c, c_self)?;
            Ok((e, c, c_self))
        };
        let (phi, starts) = if dim == 0 {
            (Vec::new(), 0)
        } else {
            choose_features(&known, &options, &|phi: &[f64]| {
                let (e, c, _) = evaluate(phi)?;
                // ∂c_m/∂φ = −c_m (φ − φ_m): the task kernel is a product with exp(−½‖φ − φ_m‖²).
                let gradient = (0..dim)
                    .map(|d| {
                        (0..known.len())
                            .map(|m| -e.gradient[m] * c[m] * (phi[d] - known[m][d]))
                            .sum()
                    })
                    .collect();
                Ok(Evaluation {
                    value: e.value,
                    gradient,
                    jitter: 0.0,
                })
            })?
        };
        let (e, c, c_self) = evaluate(&phi)?;
        let (v, l22) = pieces.extension(&c, c_self)?;
        let (model, posterior) = child(
            self,
            Extension {
                part: 0,
                task: self.model().data().task_count(),
                new_task: Some(NewTaskParts {
                    name: task.name,
                    attributes,
                    features: (dim > 0).then_some(phi),
                }),
                inputs: &task.inputs,
                outputs: &task.outputs,
                c,
                c_self,
                v,
                l22,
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

    /// `log p(y_new | y_old)` (normalized units) of `task`'s rows were it a new task with features
    /// `features`, and its gradient with respect to them: the objective [`Posterior::adapt`]
    /// maximizes.
    pub fn adapt_objective(
        &self,
        task: &NewTask,
        features: &[f64],
    ) -> Result<(f64, Vec<f64>), GpError> {
        let (x, y) = self.checked_rows(&task.name, &task.inputs, &task.outputs)?;
        let gp = &self.parts()[0];
        let attributes = self.new_task_attributes(&task.attributes)?;
        let pieces = SchurPieces::new(gp, &x, &y, &vec![gp.h.noise_variance; y.len()]);
        let known = gp.h.task_features.clone().unwrap_or_default();
        let with_features = !known.is_empty();
        let (c, c_self) = unseen_task_row(gp, &attributes, with_features.then_some(features))?;
        let e = pieces.evaluate(&c, c_self)?;
        let gradient = (0..features.len())
            .map(|d| {
                (0..known.len())
                    .map(|m| -e.gradient[m] * c[m] * (features[d] - known[m][d]))
                    .sum()
            })
            .collect();
        Ok((e.value, gradient))
    }

    /// Appends rows to a known task without re-optimizing anything.
    ///
    /// The factor is extended by the rows, except in one case: under per-task noise, when the rows
    /// bring the task to [`crate::spec::PER_TASK_NOISE_MIN_ROWS`] rows, its old rows switch from
    /// the shared to the task's own noise, so the child is refactored from its description.
    pub fn condition(
        &self,
        task: usize,
        inputs: &[f64],
        outputs: &[f64],
    ) -> Result<Adapted, GpError> {
        let (part, local) = self.locate(task)?;
        let name = self.model().data().task_names()[task].clone();
        let (x, y) = self.checked_rows(&name, inputs, outputs)?;
        let gp = &self.parts()[part];
        let before = gp.counts[local];
        let noise = task_noise(&gp.spec, &gp.h, local, before + y.len());
        let (c, c_self) = gp.task_row(local);
        let pieces = SchurPieces::new(gp, &x, &y, &vec![noise; y.len()]);
        let e = pieces.evaluate(&c, c_self)?;
        let (v, l22) = pieces.extension(&c, c_self)?;
        let ext = Extension {
            part,
            task,
            new_task: None,
            inputs,
            outputs,
            v,
            c,
            c_self,
            l22,
        };
        let report = AdaptReport {
            objective: e.value,
            starts: 0,
        };
        if before > 0 && noise != task_noise(&gp.spec, &gp.h, local, before) {
            let model = crate::extend::child_model(self.model(), &ext)?;
            let posterior = model.posterior()?;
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
        crate::data::check_finite("outputs", outputs)?;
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
        crate::data::check_finite("attributes", given)?;
        Ok(given.to_vec())
    }
}

/// The new task's features: the best of the known tasks' features, then (when optimizing) L-BFGS
/// from each known task's features and from seeded random starts in the box the known features
/// span, widened by [`FEATURE_MARGIN`]. Returns the features and the number of starts.
fn choose_features(
    known: &[Vec<f64>],
    options: &AdaptOptions,
    objective: &dyn Fn(&[f64]) -> Result<Evaluation, GpError>,
) -> Result<(Vec<f64>, usize), GpError> {
    let dim = known[0].len();
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut last_error = None;
    let mut consider = |phi: Vec<f64>, value: f64| {
        if best.as_ref().is_none_or(|(_, v)| value > *v) {
            best = Some((phi, value));
        }
    };
    for phi in known {
        match objective(phi) {
            Ok(e) => consider(phi.clone(), e.value),
            Err(e) => last_error = Some(e),
        }
    }
    let mut count = known.len();
    if options.optimize {
        let bounds: Vec<(f64, f64)> = (0..dim)
            .map(|d| {
                let lo = known.iter().map(|f| f[d]).fold(f64::INFINITY, f64::min);
                let hi = known.iter().map(|f| f[d]).fold(f64::NEG_INFINITY, f64::max);
                (lo - FEATURE_MARGIN, hi + FEATURE_MARGIN)
            })
            .collect();
        let mut rng = StdRng::seed_from_u64(options.seed);
        let restarts = options.restarts.max(1);
        let starts: Vec<Vec<f64>> = (0..restarts)
            .map(|i| match known.get(i) {
                Some(f) => f.clone(),
                None => bounds
                    .iter()
                    .map(|&(lo, hi)| rng.random_range(lo..hi))
                    .collect(),
            })
            .collect();
        let settings = Settings {
            max_iterations: options.max_iterations.max(1),
            scale: 1.0,
        };
        for start in &starts {
            let mut f = |phi: &[f64]| objective(phi);
            match maximize(&mut f, start, &bounds, settings, &mut |_, _| Ok(())) {
                Ok(o) => consider(o.theta, o.value),
                Err(e) => last_error = Some(e),
            }
        }
        count = starts.len();
    }
    match best {
        Some((phi, _)) => Ok((phi, count)),
        None => Err(last_error.unwrap_or(GpError::AllRestartsFailed {
            restarts: count,
            last: "no start".into(),
        })),
    }
}
