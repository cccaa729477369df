//! Predict and evaluate against a cached posterior. A cached model costs no database call.
//!
//! Every prediction, however small, runs on the blocking pool (`spawn_blocking`): the runtime's
//! worker threads only parse, route and answer, so one large request never delays the others.
//! Concurrent small predictions of one model share a solve (`batch`).

use std::collections::BTreeMap;
use std::sync::Arc;

use mtgp_gp::{PredictOptions, Prediction};

use super::cache::LoadedModel;
use super::ingest::read_values;
use super::types::{
    EvaluateRequest, EvaluateResponse, OutputMetrics, OutputPrediction, PredictRequest,
    PredictResponse,
};
use super::{FieldError, Service, ServiceError, ServiceResult, blocking};

/// Most points with `full_covariance` (the answer holds `p²` numbers).
pub const MAX_COVARIANCE_POINTS: usize = 2_000;

/// The task's index in every output of `model`, or a 422 naming `field`.
fn task_index(model: &LoadedModel, task: &str, field: &str) -> ServiceResult<usize> {
    let (_, first) = model
        .outputs
        .first()
        .ok_or_else(|| ServiceError::Internal(anyhow::anyhow!("a ready model without outputs")))?;
    first.model().data().task_index(task).ok_or_else(|| {
        ServiceError::invalid(field, format!("the model does not know task {task:?}"))
    })
}

/// Predicts `points` (row-major, `model.inputs.len()` wide) of task `task` for every output.
pub async fn predict_points(
    model: Arc<LoadedModel>,
    task: usize,
    points: Vec<f64>,
    options: PredictOptions,
) -> ServiceResult<Vec<(String, Prediction)>> {
    blocking(move || predict_each(&model, task, &points, options)).await?
}

/// The predictions of every output, on the calling thread (call it off the runtime).
fn predict_each(
    model: &LoadedModel,
    task: usize,
    points: &[f64],
    options: PredictOptions,
) -> ServiceResult<Vec<(String, Prediction)>> {
    model
        .outputs
        .iter()
        .map(|(name, post)| Ok((name.clone(), post.predict(task, points, options)?)))
        .collect()
}

/// Checks the points' shape and finiteness, into a row-major vector (their count is checked
/// against the configured limit by the caller).
pub fn flatten_points(inputs: &[Vec<f64>], dim: usize) -> ServiceResult<Vec<f64>> {
    if inputs.is_empty() {
        return Err(ServiceError::invalid(
            "inputs",
            "must contain at least one point",
        ));
    }
    let mut errors = Vec::new();
    let mut flat = Vec::with_capacity(inputs.len() * dim);
    for (i, row) in inputs.iter().enumerate() {
        if row.len() != dim {
            errors.push(FieldError::new(
                format!("inputs[{i}]"),
                format!("expected {dim} values, got {}", row.len()),
            ));
        } else if row.iter().any(|x| !x.is_finite()) {
            errors.push(FieldError::new(
                format!("inputs[{i}]"),
                "must be finite numbers",
            ));
        }
        flat.extend_from_slice(row);
        if errors.len() >= 20 {
            break;
        }
    }
    if errors.is_empty() {
        Ok(flat)
    } else {
        Err(ServiceError::Invalid(errors))
    }
}

impl Service {
    /// `POST /v1/models/{id}/predict`.
    pub async fn predict(&self, id: &str, req: PredictRequest) -> ServiceResult<PredictResponse> {
        let model = self.loaded(id).await?;
        let points = flatten_points(&req.inputs, model.inputs.len())?;
        if req.full_covariance && req.inputs.len() > MAX_COVARIANCE_POINTS {
            return Err(ServiceError::invalid(
                "full_covariance",
                format!("at most {MAX_COVARIANCE_POINTS} points with the full covariance"),
            ));
        }
        let options = PredictOptions {
            full_covariance: req.full_covariance,
            ..PredictOptions::default()
        };
        let p = req.inputs.len();
        let predictions = match task_index(&model, &req.task, "task") {
            Ok(task) => self.batcher.predict(model, task, points, options).await?,
            Err(unknown) => self
                .predict_unseen(model, &req.task, points, options)
                .await
                .map_err(|_| unknown)?,
        };
        let outputs = predictions
            .into_iter()
            .map(|(name, pr)| {
                let variance = if req.include_noise {
                    pr.noisy_variance
                } else {
                    pr.latent_variance
                };
                let covariance = pr
                    .covariance
                    .map(|c| c.chunks(p).map(<[f64]>::to_vec).collect());
                (
                    name,
                    OutputPrediction {
                        mean: pr.mean,
                        variance,
                        covariance,
                    },
                )
            })
            .collect();
        Ok(PredictResponse {
            task: req.task,
            outputs,
        })
    }

    /// `POST /v1/models/{id}/evaluate`: held-out nLL and RMSE per output.
    pub async fn evaluate(
        &self,
        id: &str,
        req: EvaluateRequest,
    ) -> ServiceResult<EvaluateResponse> {
        let model = self.loaded(id).await?;
        if req.observations.is_empty() {
            return Err(ServiceError::invalid("observations", "must not be empty"));
        }
        let task = task_index(&model, &req.task, "task")?;
        let mut columns = model.inputs.clone();
        columns.extend(model.outputs.iter().map(|(n, _)| n.clone()));
        let mut errors = Vec::new();
        let rows: Vec<Vec<f64>> = req
            .observations
            .iter()
            .enumerate()
            .map(|(i, o)| {
                read_values(
                    &format!("observations[{i}].values"),
                    &o.values,
                    &columns,
                    &mut errors,
                )
            })
            .collect();
        if !errors.is_empty() {
            errors.truncate(20);
            return Err(ServiceError::Invalid(errors));
        }
        let d = model.inputs.len();
        let points: Vec<f64> = rows.iter().flat_map(|r| r[..d].to_vec()).collect();
        let n = rows.len();
        // Prediction and metrics in one hop to the blocking pool.
        let outputs = blocking(move || -> ServiceResult<BTreeMap<String, OutputMetrics>> {
            let predictions = predict_each(&model, task, &points, PredictOptions::default())?;
            let mut outputs = BTreeMap::new();
            for (k, (name, pr)) in predictions.into_iter().enumerate() {
                let y: Vec<f64> = rows.iter().map(|r| r[d + k]).collect();
                outputs.insert(
                    name,
                    OutputMetrics {
                        nll: mtgp_gp::nll(&pr, &y),
                        rmse: mtgp_gp::rmse(&pr, &y),
                        n,
                    },
                );
            }
            Ok(outputs)
        })
        .await??;
        Ok(EvaluateResponse {
            task: req.task,
            outputs,
        })
    }
}

impl Service {
    /// Zero-shot prediction of a task the model has no rows of, from its attributes in the
    /// dataset (`descriptors` models only).
    async fn predict_unseen(
        &self,
        model: Arc<LoadedModel>,
        task: &str,
        points: Vec<f64>,
        options: PredictOptions,
    ) -> ServiceResult<Vec<(String, Prediction)>> {
        let (Some(names), Some(dataset)) = (&model.descriptors, &model.dataset_id) else {
            return Err(ServiceError::invalid("task", "unknown task"));
        };
        let attrs = self
            .store
            .tasks(dataset)
            .await?
            .into_iter()
            .find(|t| t.name == task);
        let attributes: Vec<f64> = names
            .iter()
            .map(|a| {
                attrs
                    .as_ref()
                    .and_then(|t| t.attributes.get(a))
                    .and_then(serde_json::Value::as_f64)
            })
            .collect::<Option<_>>()
            .ok_or_else(|| ServiceError::invalid("task", "no attributes"))?;
        blocking(move || -> ServiceResult<Vec<(String, Prediction)>> {
            model
                .outputs
                .iter()
                .map(|(name, post)| {
                    Ok((
                        name.clone(),
                        post.predict_attributes(&attributes, &points, options)?,
                    ))
                })
                .collect()
        })
        .await?
    }

    /// Predictions (latent and noisy variances) of task `task` at `points` (row-major, the model's
    /// input width, which `width` must state), per output: the Open Inference Protocol view.
    pub async fn predict_flat(
        &self,
        id: &str,
        task: &str,
        points: Vec<f64>,
        width: i64,
    ) -> ServiceResult<Vec<(String, Prediction)>> {
        let model = self.loaded(id).await?;
        let d = model.inputs.len();
        if width != d as i64 || points.is_empty() || points.len() % d != 0 {
            return Err(ServiceError::invalid(
                "inputs",
                format!("expected n × {d} values"),
            ));
        }
        if points.iter().any(|x| !x.is_finite()) {
            return Err(ServiceError::invalid("inputs", "must be finite numbers"));
        }
        let task = task_index(&model, task, "parameters.task")?;
        self.batcher
            .predict(model, task, points, PredictOptions::default())
            .await
    }

    /// The input columns and output names of a ready model.
    pub async fn model_signature(&self, id: &str) -> ServiceResult<(Vec<String>, Vec<String>)> {
        let model = self.loaded(id).await?;
        Ok((
            model.inputs.clone(),
            model.outputs.iter().map(|(n, _)| n.clone()).collect(),
        ))
    }
}
