//! A fitted model's posterior: its factorization, prediction for known tasks (docs/design.md §1.3)
//! and for unseen tasks by their attributes.

use crate::covariance;
use crate::error::GpError;
use crate::factor::{FactoredGp, RawPrediction};
use crate::kronecker::Structure;
use crate::model::FittedModel;
use crate::parallelism::{InverseSplit, Parallelism};
use crate::spec::{ModelKind, TaskSimilarity};
use crate::training_data::{TrainingData, check_finite};

/// What to return besides mean and variances, and on which threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PredictOptions<'a> {
    /// Also the full latent covariance of the points.
    pub full_covariance: bool,
    /// How a prediction of a few points (at most 32) against a large factor reads the kept `L⁻¹`
    /// (by default on the calling thread).
    pub split: InverseSplit<'a>,
}

/// A task of a posterior's model, resolved from its name once by [`Posterior::task`]. Valid for
/// that posterior, for the posteriors of the model's other outputs when they share its task list,
/// and for the children adapted from it (which keep their parent's tasks first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TaskId(usize);

impl TaskId {
    /// The task's index in the model's task names ([`TrainingData::task_names`]).
    pub fn index(self) -> usize {
        self.0
    }
}

/// Predictions at `p` points, original units.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Predictive mean.
    pub mean: Vec<f64>,
    /// Latent variance (≥ 0).
    pub latent_variance: Vec<f64>,
    /// Latent variance plus the task's noise variance.
    pub noisy_variance: Vec<f64>,
    /// Full latent covariance, row-major `p × p`, when asked for.
    pub covariance: Option<Vec<f64>>,
}

impl FittedModel {
    /// Factors the covariance on the calling thread: the ready-to-predict posterior.
    pub fn posterior(&self) -> Result<Posterior, GpError> {
        self.posterior_with(Parallelism::SEQUENTIAL)
    }

    /// [`FittedModel::posterior`] with the factorization on `parallelism`'s threads. The posterior
    /// keeps `parallelism` for the children it refactors ([`Posterior::condition`]).
    pub fn posterior_with(&self, parallelism: Parallelism) -> Result<Posterior, GpError> {
        self.posterior_structured(parallelism, Structure::WhenItPays)
    }

    /// [`FittedModel::posterior_with`] with the rule for when a grid in the rows is used
    /// (docs/design.md §1.10).
    pub(crate) fn posterior_structured(
        &self,
        parallelism: Parallelism,
        structure: Structure,
    ) -> Result<Posterior, GpError> {
        let parts = self
            .parts()?
            .into_iter()
            .zip(self.part_hyperparameters()?)
            .map(|(part, h)| {
                FactoredGp::factor_with(part.spec, part.data, h, parallelism, structure)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Posterior::from_parts(self.clone(), parts, parallelism))
    }

    /// `log p(y | X)` of the raw outputs: the normalized GP's log marginal likelihood with the
    /// Jacobian `−n log s_y` of the output standardization (summed over tasks for `independent`).
    pub fn log_marginal_likelihood(&self) -> Result<f64, GpError> {
        Ok(self.posterior()?.log_marginal_likelihood())
    }
}

/// A fitted model with its covariance factored: cheap to predict from, cheap to extend.
/// `Send + Sync`, so a service can share it behind an `Arc`.
#[derive(Debug, Clone)]
pub struct Posterior {
    model: FittedModel,
    /// One GP (`multitask`, `pooled`) or one per task (`independent`).
    parts: Vec<FactoredGp>,
    /// The threads its factorization had, for the children it refactors.
    parallelism: Parallelism,
}

impl Posterior {
    pub(crate) fn from_parts(
        model: FittedModel,
        parts: Vec<FactoredGp>,
        parallelism: Parallelism,
    ) -> Self {
        Self {
            model,
            parts,
            parallelism,
        }
    }
    pub(crate) fn parts(&self) -> &[FactoredGp] {
        &self.parts
    }
    pub(crate) fn parallelism(&self) -> Parallelism {
        self.parallelism
    }
    /// The model description.
    pub fn model(&self) -> &FittedModel {
        &self.model
    }
    /// The factors `F` with `F Fᵀ = K`, one per GP of the model (one, or one per task for
    /// `independent`), in normalized units, column-major `n × n`, rows in the factor's order: lower
    /// Cholesky factors, or for a grid's structure its eigenbasis factor bordered by the rows off
    /// the grid (docs/design.md §1.10).
    pub fn factors(&self) -> Vec<faer::MatRef<'_, f64>> {
        self.parts.iter().map(|p| p.l.dense()).collect()
    }
    /// Whether each GP of the model is factored in a grid's structure (docs/design.md §1.10).
    pub fn structured(&self) -> Vec<bool> {
        self.parts.iter().map(|p| !p.l.triangular()).collect()
    }
    /// The largest jitter a factorization needed.
    pub fn jitter(&self) -> f64 {
        self.parts.iter().map(|p| p.jitter).fold(0.0, f64::max)
    }
    /// `log p(y | X)` of the raw outputs (with the normalization's Jacobian).
    pub fn log_marginal_likelihood(&self) -> f64 {
        let normalized: f64 = self.parts.iter().map(|p| p.log_marginal_likelihood()).sum();
        self.model
            .normalization()
            .log_density_to_original(normalized, self.model.data().len())
    }

    /// The task called `name`, if the model knows it.
    pub fn task(&self, name: &str) -> Option<TaskId> {
        self.model.data().task_index(name).map(TaskId)
    }

    /// The part and its local task index for task `task`.
    #[track_caller]
    pub(crate) fn locate(&self, task: TaskId) -> (usize, usize) {
        assert!(
            task.0 < self.model.data().task_count(),
            "a task of another model"
        );
        match self.model.spec().kind {
            ModelKind::Independent => (task.0, 0),
            _ => (0, task.0),
        }
    }

    /// Normalized, checked inputs.
    pub(crate) fn normalized_inputs(&self, inputs: &[f64]) -> Result<Vec<f64>, GpError> {
        check_finite("inputs", inputs)?;
        self.model.normalization().inputs(inputs)
    }

    /// Predicts task `task` at row-major `inputs`.
    ///
    /// Errors: [`GpError::DimensionMismatch`] for rows not of the model's input dimension,
    /// [`GpError::NonFinite`].
    pub fn predict(
        &self,
        task: TaskId,
        inputs: &[f64],
        options: PredictOptions<'_>,
    ) -> Result<Prediction, GpError> {
        let (part, local) = self.locate(task);
        let x = self.normalized_inputs(inputs)?;
        let gp = &self.parts[part];
        let raw = gp.predict(
            gp.known_terms(local),
            gp.noise(local),
            &x,
            options.full_covariance,
            options.split,
        );
        Ok(self.to_original(raw))
    }

    /// Predicts an unseen task given its attributes (`descriptors` only). Its task-kernel row is
    /// the attribute kernel against every known task; with extra learned features, the unseen
    /// task takes the centroid of the known tasks' features (it has no rows to learn its own from;
    /// [`Posterior::adapt`] learns them once it has). Noise: the shared noise variance.
    pub fn predict_attributes(
        &self,
        attributes: &[f64],
        inputs: &[f64],
        options: PredictOptions<'_>,
    ) -> Result<Prediction, GpError> {
        let (gp, c, c_self) = self.unseen_task(attributes)?;
        let x = self.normalized_inputs(inputs)?;
        let raw = gp.predict(
            &gp.task_terms(c, c_self),
            gp.h.noise_variance,
            &x,
            options.full_covariance,
            options.split,
        );
        Ok(self.to_original(raw))
    }

    /// The GP and the task-kernel row of a task without rows, given its attributes: what
    /// [`Posterior::predict_attributes`] predicts with. Errors: a model that is not a multitask
    /// `descriptors` one, attributes not finite or of the wrong count.
    pub(crate) fn unseen_task(
        &self,
        attributes: &[f64],
    ) -> Result<(&FactoredGp, Vec<f64>, f64), GpError> {
        let spec = self.model.spec();
        if spec.kind != ModelKind::Multitask
            || !matches!(spec.task_similarity, TaskSimilarity::Descriptors { .. })
        {
            return Err(GpError::InvalidSpec {
                field: "task_similarity".into(),
                message: "predicting from attributes needs a multitask descriptors model".into(),
            });
        }
        check_finite("attributes", attributes)?;
        let gp = &self.parts[0];
        let (c, c_self) = unseen_task_row(gp, attributes, None)?;
        Ok((gp, c, c_self))
    }

    fn to_original(&self, raw: RawPrediction) -> Prediction {
        let n = self.model.normalization();
        let p = raw.mean.len();
        let (mut mean, mut latent, mut noisy) = (raw.mean, raw.latent, raw.noisy);
        mean.iter_mut().for_each(|m| *m = n.mean_to_original(*m));
        for v in latent.iter_mut().chain(noisy.iter_mut()) {
            *v = n.variance_to_original(*v);
        }
        Prediction {
            mean,
            latent_variance: latent,
            noisy_variance: noisy,
            covariance: raw.covariance.map(|c| {
                (0..p * p)
                    .map(|k| n.variance_to_original(c[(k / p, k % p)]))
                    .collect()
            }),
        }
    }

    /// Makes now, on the caller's thread, what the first predictions and the first adaptation
    /// would otherwise make on their request (the kept `L⁻¹` of each triangular factor, and each
    /// known task's terms): a service prepares a model before the first request asks.
    /// Predictions are the same either way.
    pub fn prepare(&self) {
        self.parts.iter().for_each(FactoredGp::prepare);
    }

    /// Whether [`Posterior::prepare`] has nothing left to make that costs more than the
    /// prediction asking for it (a task's terms are within a prediction's [`Posterior::point_cost`]).
    pub fn prepared(&self) -> bool {
        self.parts.iter().all(FactoredGp::prepared)
    }

    /// Multiply-adds of predicting one point without the full covariance, at most (an
    /// `independent` model counts every task's GP, of which a prediction reads one): lets a
    /// caller tell a prediction too small to be worth a hand-off to another thread.
    pub fn point_cost(&self) -> usize {
        self.parts.iter().map(FactoredGp::point_cost).sum()
    }

    /// Bytes held (for a bounded cache).
    pub fn memory_bytes(&self) -> usize {
        let parts: usize = self.parts.iter().map(FactoredGp::memory_bytes).sum();
        std::mem::size_of::<Self>() + parts + self.model.data().memory_bytes()
    }
}

/// The task-kernel row `K_t[new, ·]` over the known tasks and `K_t[new, new]` of a task that is not
/// among `gp`'s tasks, with attributes `attributes` (empty when the model has none) and task
/// features `features` (None: the centroid of the known features, when the kernel has features).
pub(crate) fn unseen_task_row(
    gp: &FactoredGp,
    attributes: &[f64],
    features: Option<&[f64]>,
) -> Result<(Vec<f64>, f64), GpError> {
    let m = gp.data.task_count();
    if gp.spec.kind == ModelKind::Pooled {
        return Ok((vec![1.0; m], 1.0));
    }
    let known_attributes = gp.data.task_attributes();
    let mut attrs = known_attributes.to_vec();
    if !known_attributes.is_empty() {
        if attributes.len() != known_attributes[0].len() {
            return Err(GpError::DimensionMismatch {
                what: "attributes".into(),
                expected: known_attributes[0].len(),
                got: attributes.len(),
            });
        }
        attrs.push(attributes.to_vec());
    }
    let mut h = gp.h.clone();
    if let Some(known) = &gp.h.task_features {
        let dim = known.first().map_or(0, Vec::len);
        let new = match features {
            Some(f) => f.to_vec(),
            None => (0..dim)
                .map(|d| known.iter().map(|f| f[d]).sum::<f64>() / known.len().max(1) as f64)
                .collect(),
        };
        let mut all = known.clone();
        all.push(new);
        h.task_features = Some(all);
    }
    let mut spec = gp.spec.clone();
    if let TaskSimilarity::FixedFeatures { features } = &mut spec.task_similarity {
        *features = h.task_features.clone().unwrap_or_default();
    }
    // One placeholder row: the task kernel reads only the task count, attributes and `h`.
    let mut names = gp.data.task_names().to_vec();
    names.push(String::new());
    let probe = TrainingData::new(
        vec![0.0; gp.data.dim()],
        gp.data.dim(),
        vec![0],
        vec![0.0],
        names,
        attrs,
    )?;
    let k = covariance::task_matrix(&spec, &probe, &h);
    Ok(((0..m).map(|b| k[(m, b)]).collect(), k[(m, m)]))
}
