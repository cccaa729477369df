//! The serializable fitted-model description, the split of a model into the GPs it consists of,
//! and the checks both `fit` and [`FittedModel::new`] apply. Its factorization into a posterior
//! is in `predict.rs`.

use serde::{Deserialize, Serialize};

use crate::covariance;
use crate::error::GpError;
use crate::hyperparameters::{Hyperparameters, ModelHyperparameters};
use crate::layout::Layout;
use crate::normalize::Normalization;
use crate::spec::{ModelKind, ModelSpec, NoiseModel, TaskSimilarity};
use crate::training_data::{TrainingData, check_finite};

/// A serializable description of a fitted model of one output, from which the factor is rebuilt
/// exactly: spec, training rows (original units), normalization, hyperparameters (original units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedModel {
    spec: ModelSpec,
    data: TrainingData,
    normalization: Normalization,
    hyperparameters: ModelHyperparameters,
}

impl FittedModel {
    /// A model at given hyperparameters (original units), without optimizing. The normalization
    /// constants are computed from `data` as [`crate::fit`] would.
    ///
    /// Errors: the checks of [`crate::fit`], and hyperparameters of the wrong kind or shape,
    /// non-finite or non-positive variances.
    pub fn new(
        spec: ModelSpec,
        data: TrainingData,
        hyperparameters: ModelHyperparameters,
    ) -> Result<Self, GpError> {
        validate(&spec, &data)?;
        let normalization = Normalization::for_spec(&data, spec.kernel, spec.options.normalize);
        let model = Self::from_parts(spec, data, normalization, hyperparameters);
        let parts = model.parts()?;
        for (part, h) in parts.iter().zip(model.part_hyperparameters()?) {
            check_hyperparameters(&h)?;
            Layout::new(&part.spec, &part.data)?.to_theta(&h)?;
        }
        Ok(model)
    }

    /// A model from all its pieces (no checks: the pieces come from a fit or an adaptation).
    pub(crate) fn from_parts(
        spec: ModelSpec,
        data: TrainingData,
        normalization: Normalization,
        hyperparameters: ModelHyperparameters,
    ) -> Self {
        Self {
            spec,
            data,
            normalization,
            hyperparameters,
        }
    }

    /// The spec it was fitted with.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    /// Its training rows, original units.
    pub fn data(&self) -> &TrainingData {
        &self.data
    }
    /// The normalization constants.
    pub fn normalization(&self) -> &Normalization {
        &self.normalization
    }
    /// Hyperparameters, original units.
    pub fn hyperparameters(&self) -> &ModelHyperparameters {
        &self.hyperparameters
    }
    /// The task similarity matrix `K_t` (`M × M`, row by row); for `pooled` all ones, for
    /// `independent` the identity.
    pub fn task_similarity(&self) -> Vec<Vec<f64>> {
        let m = self.data.task_count();
        let k = match (&self.spec.kind, &self.hyperparameters) {
            (ModelKind::Multitask, ModelHyperparameters::Shared(h)) => {
                let h = self.normalization.hyperparameters_to_normalized(h);
                covariance::task_matrix(&self.spec, &self.data, &h)
            }
            (ModelKind::Pooled, _) => faer::Mat::from_fn(m, m, |_, _| 1.0),
            _ => faer::Mat::identity(m, m),
        };
        (0..m)
            .map(|a| (0..m).map(|b| k[(a, b)]).collect())
            .collect()
    }
    /// Task features per task (feature-based similarities only).
    pub fn task_features(&self) -> Option<Vec<Vec<f64>>> {
        let ModelHyperparameters::Shared(h) = &self.hyperparameters else {
            return None;
        };
        match (&self.spec.kind, &self.spec.task_similarity) {
            (ModelKind::Multitask, TaskSimilarity::Features { .. }) => h.task_features.clone(),
            (ModelKind::Multitask, TaskSimilarity::FixedFeatures { features }) => {
                Some(h.task_features.clone().unwrap_or_else(|| features.clone()))
            }
            (ModelKind::Multitask, TaskSimilarity::Descriptors { extra_features })
                if *extra_features > 0 =>
            {
                h.task_features.clone()
            }
            _ => None,
        }
    }
    /// The GPs this model consists of, in normalized units.
    pub(crate) fn parts(&self) -> Result<Vec<Part>, GpError> {
        split(&self.spec, &self.normalization.apply(&self.data)?)
    }

    /// Hyperparameters per part, normalized units.
    pub(crate) fn part_hyperparameters(&self) -> Result<Vec<Hyperparameters>, GpError> {
        let m = self.data.task_count();
        let norm = |h: &Hyperparameters| self.normalization.hyperparameters_to_normalized(h);
        match (self.spec.kind, &self.hyperparameters) {
            (ModelKind::Independent, ModelHyperparameters::PerTask(v)) if v.len() == m => {
                Ok(v.iter().map(norm).collect())
            }
            (ModelKind::Independent, ModelHyperparameters::PerTask(v)) => {
                Err(GpError::DimensionMismatch {
                    what: "hyperparameters (one set per task)".into(),
                    expected: m,
                    got: v.len(),
                })
            }
            (ModelKind::Independent, ModelHyperparameters::Shared(_)) => Err(invalid_kind()),
            (_, ModelHyperparameters::Shared(h)) => Ok(vec![norm(h)]),
            (_, ModelHyperparameters::PerTask(_)) => Err(invalid_kind()),
        }
    }
}

fn invalid_kind() -> GpError {
    GpError::InvalidSpec {
        field: "hyperparameters".into(),
        message: "independent models take one set per task (per_task), other kinds one (shared)"
            .into(),
    }
}

/// One GP of a model.
#[derive(Debug, Clone)]
pub(crate) struct Part {
    /// Its spec (for `independent`, a single-task spec with shared noise).
    pub spec: ModelSpec,
    /// Its rows, normalized units.
    pub data: TrainingData,
    /// For `independent`, the model's task index this part is.
    pub task: Option<usize>,
}

/// Splits a model into its GPs: one for `multitask` and `pooled`; one per task, on that task's
/// rows alone, for `independent`.
pub(crate) fn split(spec: &ModelSpec, data: &TrainingData) -> Result<Vec<Part>, GpError> {
    if spec.kind != ModelKind::Independent {
        return Ok(vec![Part {
            spec: spec.clone(),
            data: data.clone(),
            task: None,
        }]);
    }
    let mut part_spec = spec.clone();
    part_spec.noise = NoiseModel::Shared;
    part_spec.task_similarity = TaskSimilarity::Features { dim: 1 };
    let dim = data.dim();
    (0..data.task_count())
        .map(|t| {
            let rows: Vec<usize> = (0..data.len()).filter(|&i| data.tasks()[i] == t).collect();
            let inputs = rows.iter().flat_map(|&i| data.input(i)).copied().collect();
            let outputs = rows.iter().map(|&i| data.outputs()[i]).collect();
            let part_data = TrainingData::new(
                inputs,
                dim,
                vec![0; rows.len()],
                outputs,
                vec![data.task_names()[t].clone()],
                Vec::new(),
            )
            .map_err(|e| match e {
                GpError::EmptyData => GpError::EmptyTask {
                    task: data.task_names()[t].clone(),
                },
                e => e,
            })?;
            Ok(Part {
                spec: part_spec.clone(),
                data: part_data,
                task: Some(t),
            })
        })
        .collect()
}

/// The checks that need the data: [`ModelSpec::validate`], fixed features of the right count,
/// attributes for `descriptors`, and no task without rows (except under `descriptors`, which can
/// predict a task from its attributes alone).
pub(crate) fn validate(spec: &ModelSpec, data: &TrainingData) -> Result<(), GpError> {
    spec.validate()?;
    let m = data.task_count();
    let multitask = spec.kind == ModelKind::Multitask;
    match &spec.task_similarity {
        TaskSimilarity::FixedFeatures { features } if multitask => {
            if features.len() != m {
                return Err(GpError::DimensionMismatch {
                    what: "task_similarity.features (one per task)".into(),
                    expected: m,
                    got: features.len(),
                });
            }
            for f in features {
                check_finite("task_similarity.features", f)?;
            }
        }
        TaskSimilarity::Descriptors { .. } if multitask && data.task_attributes().is_empty() => {
            return Err(GpError::InvalidSpec {
                field: "task_similarity".into(),
                message: "descriptors need task attributes".into(),
            });
        }
        _ => {}
    }
    let zero_shot = multitask && matches!(spec.task_similarity, TaskSimilarity::Descriptors { .. });
    if !zero_shot && let Some(t) = data.rows_per_task().iter().position(|&c| c == 0) {
        return Err(GpError::EmptyTask {
            task: data.task_names()[t].clone(),
        });
    }
    Ok(())
}

/// Finite values and positive variances.
fn check_hyperparameters(h: &Hyperparameters) -> Result<(), GpError> {
    let check = check_finite;
    check("hyperparameters.signal_variance", &[h.signal_variance])?;
    check("hyperparameters.lengthscales", &h.lengthscales)?;
    check("hyperparameters.noise_variance", &[h.noise_variance])?;
    let positive = |field: &str, v: &[f64]| {
        if v.iter().all(|&x| x > 0.0) {
            Ok(())
        } else {
            Err(GpError::InvalidSpec {
                field: format!("hyperparameters.{field}"),
                message: "must be positive".into(),
            })
        }
    };
    positive("signal_variance", &[h.signal_variance])?;
    positive("lengthscales", &h.lengthscales)?;
    positive("noise_variance", &[h.noise_variance])?;
    if let Some(v) = &h.task_noise_variances {
        check("hyperparameters.task_noise_variances", v)?;
        positive("task_noise_variances", v)?;
    }
    for (what, rows) in [
        ("hyperparameters.task_features", &h.task_features),
        ("hyperparameters.task_covariance", &h.task_covariance),
    ] {
        for row in rows.iter().flatten() {
            check(what, row)?;
        }
    }
    if let Some(v) = &h.descriptor_lengthscales {
        check("hyperparameters.descriptor_lengthscales", v)?;
        positive("descriptor_lengthscales", v)?;
    }
    Ok(())
}
