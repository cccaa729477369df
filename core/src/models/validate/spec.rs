//! The GP spec of a model config: objective, task similarity, fit options, frozen features copied
//! from another model, and the descriptor attributes of the selected tasks.

use mtgp_gp::{FitOptions, FreeFormParametrization, ModelSpec, Objective, TaskSimilarity};

use mtgp_store::{ModelStatus, Store};

use super::Selection;
use crate::model_config::{ModelConfig, ObjectiveConfig, TaskSimilarityConfig};
use crate::{CoreError, CoreResult, FieldError};

/// The spec a config asks for, before the data is read; problems are pushed to `errors`.
pub(super) fn base(cfg: &ModelConfig, errors: &mut Vec<FieldError>) -> ModelSpec {
    let objective = match cfg.objective {
        ObjectiveConfig::MarginalLikelihood => Objective::MarginalLikelihood,
        ObjectiveConfig::CrossValidation { folds } => Objective::CrossValidation { folds },
    };
    let task_similarity = match &cfg.task_similarity {
        TaskSimilarityConfig::Features { dim, shared } => {
            if *shared && cfg.kind != mtgp_gp::ModelKind::Multitask {
                errors.push(FieldError::new(
                    "task_similarity.shared",
                    "shared task features need a multitask model",
                ));
            }
            TaskSimilarity::Features { dim: *dim }
        }
        TaskSimilarityConfig::FreeForm {
            parametrization,
            rank,
        } => {
            let p = match parametrization.as_str() {
                "cholesky" => FreeFormParametrization::Cholesky { rank: *rank },
                "nearest_spd" => FreeFormParametrization::NearestSpd,
                _ => {
                    errors.push(FieldError::new(
                        "task_similarity.parametrization",
                        "must be \"cholesky\" or \"nearest_spd\"",
                    ));
                    FreeFormParametrization::NearestSpd
                }
            };
            TaskSimilarity::FreeForm { parametrization: p }
        }
        TaskSimilarityConfig::Descriptors {
            attributes,
            extra_features,
        } => {
            if attributes.is_empty() {
                errors.push(FieldError::new(
                    "task_similarity.attributes",
                    "must name at least one attribute",
                ));
            }
            TaskSimilarity::Descriptors {
                extra_features: *extra_features,
            }
        }
        // Filled in by finish_spec from the other model.
        TaskSimilarityConfig::FeaturesFrom { .. } => {
            TaskSimilarity::FixedFeatures { features: vec![] }
        }
    };
    let spec = ModelSpec {
        kind: cfg.kind,
        kernel: cfg.kernel,
        task_similarity,
        noise: cfg.noise,
        objective,
        options: FitOptions {
            restarts: cfg.restarts,
            seed: cfg.seed,
            max_iterations: cfg.max_iterations,
            normalize: cfg.normalize,
            optimize: cfg.optimize,
            initial: None,
        },
    };
    if let Err(mtgp_gp::GpError::InvalidSpec { field, message }) = spec.validate() {
        errors.push(FieldError::new(field, message));
    }
    errors.extend(cfg.hyperparameter_problems());
    if let Some(h) = &cfg.hyperparameters {
        for k in h.keys() {
            if !cfg.outputs.contains(k) {
                errors.push(FieldError::new(
                    format!("hyperparameters.{k}"),
                    "not an output of this model",
                ));
            }
        }
    }
    spec
}

/// The spec with what needs the database: frozen features copied from another model.
pub(super) async fn finish(
    store: &Store,
    cfg: &ModelConfig,
    mut spec: ModelSpec,
    sel: &Selection<'_>,
) -> CoreResult<ModelSpec> {
    let TaskSimilarityConfig::FeaturesFrom { model } = &cfg.task_similarity else {
        return Ok(spec);
    };
    let source = store.model(model).await?;
    if source.status != ModelStatus::Ready {
        return Err(CoreError::NotReady {
            status: source.status,
        });
    }
    let outputs = store.model_outputs(model).await?;
    let chosen = outputs
        .iter()
        .find(|o| cfg.outputs.contains(&o.output))
        .or(if outputs.len() == 1 {
            outputs.first()
        } else {
            None
        })
        .ok_or_else(|| {
            CoreError::invalid(
                "task_similarity.model",
                "the model has several outputs and none of this model's",
            )
        })?;
    let fitted: mtgp_gp::FittedModel =
        serde_json::from_str(&chosen.fitted).map_err(|e| CoreError::Internal(e.into()))?;
    let features = fitted.task_features().ok_or_else(|| {
        CoreError::invalid(
            "task_similarity.model",
            "the model has no learned task features",
        )
    })?;
    let mut mine = Vec::with_capacity(sel.tasks.len());
    for t in &sel.tasks {
        let i = fitted.data().task_index(&t.name).ok_or_else(|| {
            CoreError::invalid(
                "task_similarity.model",
                format!("the model does not know task {:?}", t.name),
            )
        })?;
        mine.push(features[i].clone());
    }
    spec.task_similarity = TaskSimilarity::FixedFeatures { features: mine };
    Ok(spec)
}

/// The numeric attribute vectors of the selected tasks, for `descriptors` (empty otherwise).
pub(super) fn descriptor_attributes(
    cfg: &ModelConfig,
    sel: &Selection<'_>,
) -> CoreResult<Vec<Vec<f64>>> {
    let TaskSimilarityConfig::Descriptors { attributes, .. } = &cfg.task_similarity else {
        return Ok(vec![]);
    };
    let mut errors = Vec::new();
    let values = sel
        .tasks
        .iter()
        .map(|t| {
            attributes
                .iter()
                .map(|a| match t.attributes.get(a).and_then(|v| v.as_f64()) {
                    Some(x) => x,
                    None => {
                        errors.push(FieldError::new(
                            "task_similarity.attributes",
                            format!("task {:?} has no numeric attribute {a:?}", t.name),
                        ));
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    if errors.is_empty() {
        Ok(values)
    } else {
        Err(CoreError::Invalid(errors))
    }
}
