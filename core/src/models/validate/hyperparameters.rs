//! Starting (or final) hyperparameters given in a model config, checked against the model's data.

use mtgp_gp::{DataKernel, Hyperparameters, ModelHyperparameters, ModelKind, TrainingData};

use crate::model_config::{ModelConfig, TaskSimilarityConfig};
use crate::{CoreError, CoreResult};

/// The config's hyperparameters for `output`, with task-keyed values put in task-index order.
pub(super) fn initial_hyperparameters(
    cfg: &ModelConfig,
    output: &str,
    data: &TrainingData,
) -> CoreResult<Option<ModelHyperparameters>> {
    let Some(h) = cfg.hyperparameters.as_ref().and_then(|h| h.get(output)) else {
        return Ok(None);
    };
    let field = format!("hyperparameters.{output}");
    let by_task = |what: &str, keys: Vec<&String>| -> CoreResult<()> {
        for k in &keys {
            if data.task_index(k).is_none() {
                return Err(CoreError::invalid(
                    format!("{field}.{what}.{k}"),
                    "not a task of this model",
                ));
            }
        }
        if let Some(missing) = data.task_names().iter().find(|t| !keys.contains(t)) {
            return Err(CoreError::invalid(
                format!("{field}.{what}"),
                format!("missing task {missing:?}"),
            ));
        }
        Ok(())
    };
    if let Some(f) = &h.task_features {
        by_task("task_features", f.keys().collect())?;
        let dim = match &cfg.task_similarity {
            TaskSimilarityConfig::Features { dim, .. } => Some(*dim),
            TaskSimilarityConfig::Descriptors { extra_features, .. } => Some(*extra_features),
            _ => None,
        };
        for (task, phi) in f {
            if dim.is_some_and(|d| phi.len() != d) {
                return Err(CoreError::invalid(
                    format!("{field}.task_features.{task}"),
                    format!(
                        "expected {} feature(s), got {}",
                        dim.unwrap_or(0),
                        phi.len()
                    ),
                ));
            }
            if phi.iter().any(|v| !v.is_finite()) {
                return Err(CoreError::invalid(
                    format!("{field}.task_features.{task}"),
                    "must be finite numbers",
                ));
            }
        }
    }
    if let Some(n) = &h.task_noise_variances {
        by_task("task_noise_variances", n.keys().collect())?;
    }
    let hyper = Hyperparameters {
        signal_variance: h.signal_variance,
        lengthscales: h.lengthscales.clone(),
        noise_variance: h.noise_variance,
        task_noise_variances: h
            .task_noise_variances
            .as_ref()
            .map(|m| data.task_names().iter().map(|t| m[t]).collect()),
        task_features: h
            .task_features
            .as_ref()
            .map(|m| data.task_names().iter().map(|t| m[t].clone()).collect()),
        task_covariance: None,
        descriptor_lengthscales: None,
    };
    let positive = [
        ("signal_variance", h.signal_variance),
        ("noise_variance", h.noise_variance),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(CoreError::invalid(
                format!("{field}.{name}"),
                "must be a positive number",
            ));
        }
    }
    let want = if cfg.kernel == DataKernel::Se {
        1
    } else {
        data.dim()
    };
    if h.lengthscales.len() != want {
        return Err(CoreError::invalid(
            format!("{field}.lengthscales"),
            format!(
                "expected {want} length scale(s) for kernel {:?} on {} input(s)",
                cfg.kernel,
                data.dim()
            ),
        ));
    }
    if h.lengthscales.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
        return Err(CoreError::invalid(
            format!("{field}.lengthscales"),
            "must be positive numbers",
        ));
    }
    Ok(Some(match cfg.kind {
        // Each task is its own GP with shared noise (`mtgp_gp` splits the model so): its noise
        // is its own `task_noise_variances` entry, and task features do not apply.
        ModelKind::Independent => ModelHyperparameters::PerTask(
            (0..data.task_count())
                .map(|t| Hyperparameters {
                    noise_variance: hyper
                        .task_noise_variances
                        .as_ref()
                        .map_or(hyper.noise_variance, |v| v[t]),
                    task_noise_variances: None,
                    task_features: None,
                    ..hyper.clone()
                })
                .collect(),
        ),
        _ => ModelHyperparameters::Shared(hyper),
    }))
}
