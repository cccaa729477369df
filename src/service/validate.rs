//! Validation of a [`ModelConfig`] against its dataset: checked GP specs per output and the model's
//! own copy of its training rows (the [`TrainingSnapshot`] its jobs read).

use std::collections::{BTreeMap, HashMap, HashSet};

use mtgp_gp::{
    DataKernel, FitOptions, FreeFormParametrization, Hyperparameters, ModelHyperparameters,
    ModelKind, ModelSpec, Objective, TaskSimilarity, TrainingData,
};

use super::model_config::{ModelConfig, ObjectiveConfig, TaskSimilarityConfig};
use super::{FieldError, Service, ServiceError, ServiceResult};
use crate::jobs::TrainingSnapshot;
use crate::jobs::snapshot::OutputSnapshot;
use crate::store::observations::Observation;
use crate::store::tasks::Task;

/// Checks that `names` are distinct columns of `columns`.
fn check_columns(field: &str, names: &[String], columns: &[String], errors: &mut Vec<FieldError>) {
    if names.is_empty() {
        errors.push(FieldError::new(field, "must name at least one column"));
    }
    let mut seen = HashSet::new();
    for (i, n) in names.iter().enumerate() {
        if !columns.contains(n) {
            errors.push(FieldError::new(
                format!("{field}[{i}]"),
                format!("unknown column {n:?}"),
            ));
        } else if !seen.insert(n) {
            errors.push(FieldError::new(format!("{field}[{i}]"), "duplicate column"));
        }
    }
}

/// The rows of a model: its tasks in order and its rows by task index.
pub struct Selection<'a> {
    /// The tasks.
    pub tasks: Vec<&'a Task>,
    /// `(task index, values)` per row.
    pub rows: Vec<(usize, &'a [f64])>,
}

/// Builds one output's [`TrainingData`] from the selected rows.
pub fn training_data(
    sel: &Selection<'_>,
    input_cols: &[usize],
    output_col: usize,
    attributes: Vec<Vec<f64>>,
) -> Result<TrainingData, mtgp_gp::GpError> {
    let mut inputs = Vec::with_capacity(sel.rows.len() * input_cols.len());
    let mut tasks = Vec::with_capacity(sel.rows.len());
    let mut outputs = Vec::with_capacity(sel.rows.len());
    for (t, values) in &sel.rows {
        inputs.extend(input_cols.iter().map(|&c| values[c]));
        tasks.push(*t);
        outputs.push(values[output_col]);
    }
    let names = sel.tasks.iter().map(|t| t.name.clone()).collect();
    TrainingData::new(inputs, input_cols.len(), tasks, outputs, names, attributes)
}

impl Service {
    /// Validates a config against its dataset into the training snapshot (`dataset id`, snapshot).
    #[tracing::instrument(skip_all)]
    pub async fn validate_config(
        &self,
        cfg: &ModelConfig,
    ) -> ServiceResult<(String, TrainingSnapshot)> {
        let dataset = self.store.dataset(&cfg.dataset).await?;
        let mut errors = Vec::new();
        check_columns("inputs", &cfg.inputs, &dataset.columns, &mut errors);
        check_columns("outputs", &cfg.outputs, &dataset.columns, &mut errors);
        for (i, o) in cfg.outputs.iter().enumerate() {
            if cfg.inputs.contains(o) {
                errors.push(FieldError::new(
                    format!("outputs[{i}]"),
                    format!("{o:?} is also an input"),
                ));
            }
        }
        let base = self.base_spec(cfg, &mut errors);
        if let Some(name) = &cfg.name
            && let Some(p) = super::datasets::name_problem(name)
        {
            errors.push(FieldError::new("name", p));
        }
        if !errors.is_empty() {
            return Err(ServiceError::Invalid(errors));
        }

        let all_tasks = self.store.tasks(&dataset.id).await?;
        let tasks: Vec<&Task> = match &cfg.tasks {
            None => all_tasks
                .iter()
                .filter(|t| t.observation_count > 0)
                .collect(),
            Some(names) => {
                let mut chosen = Vec::new();
                if names.is_empty() {
                    errors.push(FieldError::new("tasks", "must name at least one task"));
                }
                for (i, n) in names.iter().enumerate() {
                    match all_tasks.iter().find(|t| &t.name == n) {
                        None => errors.push(FieldError::new(
                            format!("tasks[{i}]"),
                            format!("unknown task {n:?}"),
                        )),
                        Some(t) if t.observation_count == 0 => errors.push(FieldError::new(
                            format!("tasks[{i}]"),
                            format!("task {n:?} has no rows"),
                        )),
                        Some(t) if chosen.iter().any(|c: &&Task| c.id == t.id) => {
                            errors.push(FieldError::new(format!("tasks[{i}]"), "duplicate task"))
                        }
                        Some(t) => chosen.push(t),
                    }
                }
                chosen
            }
        };
        if let TaskSimilarityConfig::FreeForm {
            rank: Some(rank), ..
        } = &cfg.task_similarity
            && cfg.kind == ModelKind::Multitask
            && *rank > tasks.len().max(1)
        {
            // The engine's bound (`mtgp_gp` params): `W` has at most one column per task.
            errors.push(FieldError::new(
                "task_similarity.rank",
                format!("must be at most the number of tasks ({})", tasks.len()),
            ));
        }
        if errors.is_empty() && tasks.is_empty() {
            errors.push(FieldError::new(
                "dataset",
                "the dataset has no observations",
            ));
        }
        if !errors.is_empty() {
            return Err(ServiceError::Invalid(errors));
        }

        let index: HashMap<&str, usize> = tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.name.as_str(), i))
            .collect();
        let observations: Vec<Observation> = self.store.all_observations(&dataset.id).await?;
        let sel = Selection {
            rows: observations
                .iter()
                .filter_map(|o| {
                    index
                        .get(o.task.as_str())
                        .map(|&t| (t, o.values.as_slice()))
                })
                .collect(),
            tasks,
        };
        let col = |name: &String| dataset.columns.iter().position(|c| c == name).unwrap_or(0);
        let input_cols: Vec<usize> = cfg.inputs.iter().map(col).collect();
        let spec = self.finish_spec(cfg, base, &sel).await?;
        let attributes = descriptor_attributes(cfg, &sel)?;

        let mut outputs = BTreeMap::new();
        for output in &cfg.outputs {
            let data = training_data(&sel, &input_cols, col(output), attributes.clone())?;
            let mut spec = spec.clone();
            spec.options.initial = initial_hyperparameters(cfg, output, &data)?;
            if !spec.options.optimize && spec.options.initial.is_none() {
                return Err(ServiceError::invalid(
                    format!("hyperparameters.{output}"),
                    "required when optimize is false",
                ));
            }
            outputs.insert(output.clone(), OutputSnapshot { spec, data });
        }
        Ok((
            dataset.id,
            TrainingSnapshot {
                inputs: cfg.inputs.clone(),
                outputs,
            },
        ))
    }

    fn base_spec(&self, cfg: &ModelConfig, errors: &mut Vec<FieldError>) -> ModelSpec {
        let objective = match cfg.objective {
            ObjectiveConfig::MarginalLikelihood => Objective::MarginalLikelihood,
            ObjectiveConfig::CrossValidation { folds } => Objective::CrossValidation { folds },
        };
        let task_similarity = match &cfg.task_similarity {
            TaskSimilarityConfig::Features { dim } => TaskSimilarity::Features { dim: *dim },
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

    async fn finish_spec(
        &self,
        cfg: &ModelConfig,
        mut spec: ModelSpec,
        sel: &Selection<'_>,
    ) -> ServiceResult<ModelSpec> {
        let TaskSimilarityConfig::FeaturesFrom { model } = &cfg.task_similarity else {
            return Ok(spec);
        };
        let source = self.store.model(model).await?;
        if source.status != "ready" {
            return Err(ServiceError::NotReady {
                status: source.status,
            });
        }
        let outputs = self.store.model_outputs(model).await?;
        let chosen = outputs
            .iter()
            .find(|o| cfg.outputs.contains(&o.output))
            .or(if outputs.len() == 1 {
                outputs.first()
            } else {
                None
            })
            .ok_or_else(|| {
                ServiceError::invalid(
                    "task_similarity.model",
                    "the model has several outputs and none of this model's",
                )
            })?;
        let fitted: mtgp_gp::FittedModel =
            serde_json::from_str(&chosen.fitted).map_err(|e| ServiceError::Internal(e.into()))?;
        let features = fitted.task_features().ok_or_else(|| {
            ServiceError::invalid(
                "task_similarity.model",
                "the model has no learned task features",
            )
        })?;
        let mut mine = Vec::with_capacity(sel.tasks.len());
        for t in &sel.tasks {
            let i = fitted.data().task_index(&t.name).ok_or_else(|| {
                ServiceError::invalid(
                    "task_similarity.model",
                    format!("the model does not know task {:?}", t.name),
                )
            })?;
            mine.push(features[i].clone());
        }
        spec.task_similarity = TaskSimilarity::FixedFeatures { features: mine };
        Ok(spec)
    }
}

/// The numeric attribute vectors of the selected tasks, for `descriptors` (empty otherwise).
fn descriptor_attributes(cfg: &ModelConfig, sel: &Selection<'_>) -> ServiceResult<Vec<Vec<f64>>> {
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
        Err(ServiceError::Invalid(errors))
    }
}

/// The config's hyperparameters for `output`, with task-keyed values put in task-index order.
fn initial_hyperparameters(
    cfg: &ModelConfig,
    output: &str,
    data: &TrainingData,
) -> ServiceResult<Option<ModelHyperparameters>> {
    let Some(h) = cfg.hyperparameters.as_ref().and_then(|h| h.get(output)) else {
        return Ok(None);
    };
    let field = format!("hyperparameters.{output}");
    let by_task = |what: &str, keys: Vec<&String>| -> ServiceResult<()> {
        for k in &keys {
            if data.task_index(k).is_none() {
                return Err(ServiceError::invalid(
                    format!("{field}.{what}.{k}"),
                    "not a task of this model",
                ));
            }
        }
        if let Some(missing) = data.task_names().iter().find(|t| !keys.contains(t)) {
            return Err(ServiceError::invalid(
                format!("{field}.{what}"),
                format!("missing task {missing:?}"),
            ));
        }
        Ok(())
    };
    if let Some(f) = &h.task_features {
        by_task("task_features", f.keys().collect())?;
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
            return Err(ServiceError::invalid(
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
        return Err(ServiceError::invalid(
            format!("{field}.lengthscales"),
            format!(
                "expected {want} length scale(s) for kernel {:?} on {} input(s)",
                cfg.kernel,
                data.dim()
            ),
        ));
    }
    if h.lengthscales.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
        return Err(ServiceError::invalid(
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
