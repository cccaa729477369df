//! The one prediction pipeline, for `/v1` predict and evaluate, the Open Inference Protocol and
//! the dashboard: a ready model from memory (no database call when cached), the task resolved
//! once for every output, and the points predicted off the runtime. Concurrent small predictions
//! of one model share a solve (`batch`); a large one, or one with the full covariance, is solved
//! on its own.

mod batch;
mod compute;
pub mod views;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

pub use mtgp_gp::Prediction;
use mtgp_gp::{HelperThread, InverseSplit, PredictOptions, TaskId};
use mtgp_store::Store;

use crate::datasets::ingest::{RowColumns, read_rows};
use crate::loaded::LoadedModel;
use crate::{CoreError, CoreResult, FieldError, Limits, LoadedModels, blocking};
use batch::Batcher;
use views::{
    EvaluateRequest, EvaluateResponse, OutputMetrics, OutputPrediction, PredictRequest,
    PredictResponse,
};

/// Most points with `full_covariance` (the answer holds `p²` numbers).
pub const MAX_COVARIANCE_POINTS: usize = 2_000;

/// A prediction of a few points reads the kept `L⁻¹` of a factor of at least this many rows in
/// two halves at once: below it, on two cores, one thread finishes before a second is woken
/// (docs/performance.md).
const SPLIT_FROM_ROWS: usize = 640;

/// How a prediction reads the kept inverse: on rayon's pool when `concurrent` with other
/// predictions (a batch's outputs on two threads), else with the kept `helper` when there is one.
fn split(helper: Option<&HelperThread>, concurrent: bool) -> InverseSplit<'_> {
    match (concurrent, helper) {
        (true, _) => InverseSplit::Rayon {
            min_rows: SPLIT_FROM_ROWS,
        },
        (false, Some(helper)) => InverseSplit::Helper {
            helper,
            min_rows: SPLIT_FROM_ROWS,
        },
        (false, None) => InverseSplit::Sequential,
    }
}

/// Predictions of every output, by output name, in the model's output order.
pub type Predictions = Vec<(String, Prediction)>;

/// What a prediction's task is to the model.
pub(crate) enum TaskRef {
    /// One of its tasks (the same in every output).
    Known(TaskId),
    /// A task it has no rows of, predicted from its attributes (`descriptors` models).
    Unseen(Vec<f64>),
}

/// The prediction use cases; a copy shares them (one reference count: every prediction request
/// takes one).
#[derive(Clone)]
pub struct Predictor(Arc<Inner>);

struct Inner {
    store: Store,
    loaded: LoadedModels,
    batcher: Arc<Batcher>,
    /// Reads half of a few-point prediction of a large one-output model; a prediction alone
    /// answers fastest with a thread already awake.
    helper: Option<Arc<HelperThread>>,
    limits: Limits,
}

/// Checks the points' shape and finiteness, into a row-major vector; `field` names them in errors.
pub(crate) fn flatten_points(field: &str, inputs: &[Vec<f64>], dim: usize) -> CoreResult<Vec<f64>> {
    if inputs.is_empty() {
        return Err(CoreError::invalid(field, "must contain at least one point"));
    }
    let mut errors = Vec::new();
    let mut flat = Vec::with_capacity(inputs.len() * dim);
    for (i, row) in inputs.iter().enumerate() {
        if row.len() != dim {
            errors.push(FieldError::new(
                format!("{field}[{i}]"),
                format!("expected {dim} values, got {}", row.len()),
            ));
        } else if row.iter().any(|x| !x.is_finite()) {
            errors.push(FieldError::new(
                format!("{field}[{i}]"),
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
        Err(CoreError::Invalid(errors))
    }
}

impl Predictor {
    pub(crate) fn new(store: Store, loaded: LoadedModels, limits: &Limits) -> Self {
        let helper = match HelperThread::start() {
            Ok(helper) => Some(Arc::new(helper)),
            Err(e) => {
                tracing::warn!(error = %e, "no prediction helper thread: predictions run on one");
                None
            }
        };
        Self(Arc::new(Inner {
            store,
            loaded,
            batcher: Arc::new(Batcher::new(helper.clone())),
            helper,
            limits: limits.clone(),
        }))
    }

    /// `POST /v1/models/{id}/predict`.
    pub async fn predict(&self, id: &str, req: PredictRequest) -> CoreResult<PredictResponse> {
        self.0.limits.check_points("inputs", req.inputs.len())?;
        let model = self.0.loaded.get(id).await?;
        let points = flatten_points("inputs", &req.inputs, model.inputs().len())?;
        if req.full_covariance && req.inputs.len() > MAX_COVARIANCE_POINTS {
            return Err(CoreError::invalid(
                "full_covariance",
                format!("at most {MAX_COVARIANCE_POINTS} points with the full covariance"),
            ));
        }
        let p = req.inputs.len();
        let predictions = self
            .predict_task(model, &req.task, "task", points, req.full_covariance)
            .await?;
        // Inserted one by one: collecting into the map would first gather and sort a vector,
        // an allocation more for the usual one output.
        let mut outputs = BTreeMap::new();
        for (name, pr) in predictions {
            let variance = if req.include_noise {
                pr.noisy_variance
            } else {
                pr.latent_variance
            };
            let covariance = pr
                .covariance
                .map(|c| c.chunks(p).map(<[f64]>::to_vec).collect());
            outputs.insert(
                name,
                OutputPrediction {
                    mean: pr.mean,
                    variance,
                    covariance,
                },
            );
        }
        Ok(PredictResponse {
            task: req.task,
            outputs,
        })
    }

    /// Predictions (latent and noisy variances) of task `task` at `points` (row-major, `width`
    /// values per point, which must be the model's input count): the Open Inference Protocol's
    /// view. `shape_field` names the tensor shape in errors.
    pub async fn infer(
        &self,
        id: &str,
        task: &str,
        points: Vec<f64>,
        width: i64,
        shape_field: &str,
    ) -> CoreResult<Predictions> {
        let rows = if width > 0 {
            points.len() / width as usize
        } else {
            0
        };
        self.0.limits.check_points(shape_field, rows)?;
        let model = self.0.loaded.get(id).await?;
        let d = model.inputs().len();
        if width != d as i64 || points.is_empty() || points.len() % d != 0 {
            return Err(CoreError::invalid(
                "inputs",
                format!("expected n × {d} values"),
            ));
        }
        if points.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::invalid("inputs", "must be finite numbers"));
        }
        self.predict_task(model, task, "parameters.task", points, false)
            .await
    }

    /// The one pipeline: task `task` (named in errors as `field`) of a loaded model at `points`
    /// (row-major, the model's input width, already checked), every output; the full latent
    /// covariance of the points too when `full_covariance`.
    pub async fn predict_task(
        &self,
        model: Arc<LoadedModel>,
        task: &str,
        field: &str,
        points: Vec<f64>,
        full_covariance: bool,
    ) -> CoreResult<Predictions> {
        let task = self.resolve(&model, task, field).await?;
        if let TaskRef::Known(t) = task
            && !full_covariance
            && batch::tiny(&model, &points)
            && !self.0.batcher.paused()
        {
            // A panic answers this request with an error, as on the blocking pool.
            return catch_unwind(AssertUnwindSafe(|| {
                compute::known(&model, t, &points, PredictOptions::default())
            }))
            .unwrap_or_else(|_| {
                Err(CoreError::Internal(anyhow::anyhow!(
                    "a prediction panicked"
                )))
            });
        }
        if let TaskRef::Known(t) = task
            && batch::fits(&model, &points, full_covariance)
        {
            return self.0.batcher.predict(model, t, points).await;
        }
        let helper = self.0.helper.clone();
        blocking(move || {
            let options = PredictOptions {
                full_covariance,
                split: split(helper.as_deref(), false),
            };
            match task {
                TaskRef::Known(t) => compute::known(&model, t, &points, options),
                TaskRef::Unseen(attributes) => {
                    compute::unseen(&model, &attributes, &points, options)
                }
            }
        })
        .await?
    }

    /// A task the model knows, or (for a `descriptors` model) one of its dataset's tasks with the
    /// model's attributes; anything else is a 422 naming `field`.
    pub(crate) async fn resolve(
        &self,
        model: &LoadedModel,
        task: &str,
        field: &str,
    ) -> CoreResult<TaskRef> {
        if let Some(t) = model.task(task) {
            return Ok(TaskRef::Known(t));
        }
        let (Some(names), Some(dataset)) = (model.descriptors(), model.dataset_id()) else {
            return Err(unknown_task(field, task));
        };
        // Boxed: the store's future would otherwise sit in every prediction's future.
        let Some(stored) = Box::pin(self.0.store.tasks(dataset))
            .await?
            .into_iter()
            .find(|t| t.name == task)
        else {
            return Err(unknown_task(field, task));
        };
        let attributes: Option<Vec<f64>> = names
            .iter()
            .map(|a| stored.attributes.get(a).and_then(serde_json::Value::as_f64))
            .collect();
        match attributes {
            Some(a) => Ok(TaskRef::Unseen(a)),
            None => Err(CoreError::invalid(
                field,
                format!(
                    "the model does not know task {task:?}, and the dataset gives it no numeric \
                     {} to predict it from",
                    names.join(", ")
                ),
            )),
        }
    }

    /// `POST /v1/models/{id}/evaluate`: held-out nLL and RMSE per output.
    pub async fn evaluate(&self, id: &str, req: EvaluateRequest) -> CoreResult<EvaluateResponse> {
        self.0
            .limits
            .check_points("observations", req.observations.len())?;
        let model = self.0.loaded.get(id).await?;
        if req.observations.is_empty() {
            return Err(CoreError::invalid("observations", "must not be empty"));
        }
        let task = model
            .task(&req.task)
            .ok_or_else(|| unknown_task("task", &req.task))?;
        let helper = self.0.helper.clone();
        let mut used = model.inputs().to_vec();
        used.extend(model.output_names());
        // The robot sends whole rows of its dataset, as to adapt: the columns the model does not
        // use are skipped; a key that is no column of the dataset is still refused.
        // The dataset is read only when a row has a key the model does not use.
        let extra = req
            .observations
            .iter()
            .any(|o| o.values.keys().any(|k| !used.contains(k)));
        let dataset = match model.dataset_id().filter(|_| extra) {
            Some(dataset) => match self.0.store.dataset(dataset).await {
                Ok(dataset) => Some(dataset),
                Err(mtgp_store::StoreError::NotFound(_)) => None,
                Err(e) => return Err(e.into()),
            },
            None => None,
        };
        let columns = RowColumns {
            required: &used,
            ignored: dataset.as_ref().map_or(&[][..], |d| &d.columns[..]),
            dataset: dataset.as_ref().map(|d| d.name.as_str()),
        };
        let rows = read_rows(&req.observations, &columns, Vec::new())?;
        let d = model.inputs().len();
        let points: Vec<f64> = rows.iter().flat_map(|r| r[..d].to_vec()).collect();
        let n = rows.len();
        // Prediction and metrics in one hop to the blocking pool.
        let outputs = blocking(move || -> CoreResult<BTreeMap<String, OutputMetrics>> {
            let options = PredictOptions {
                full_covariance: false,
                split: split(helper.as_deref(), false),
            };
            let predictions = compute::known(&model, task, &points, options)?;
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

    /// The input columns and output names of a ready model.
    pub async fn signature(&self, id: &str) -> CoreResult<(Vec<String>, Vec<String>)> {
        let model = self.0.loaded.get(id).await?;
        Ok((model.inputs().to_vec(), model.output_names()))
    }

    /// The ready model `id` (for callers that predict several tasks of it, like the dashboard).
    pub async fn model(&self, id: &str) -> CoreResult<Arc<LoadedModel>> {
        self.0.loaded.get(id).await
    }

    /// Holds every batch back until the guard drops (requests queue up meanwhile): lets a test
    /// or a diagnosis hold predictions in flight.
    pub fn pause(&self) -> batch::Pause<'_> {
        self.0.batcher.pause()
    }

    /// Requests of model `id` waiting for a batch (not counting one being solved).
    pub fn queued(&self, id: &str) -> usize {
        self.0.batcher.queued(id)
    }
}

fn unknown_task(field: &str, task: &str) -> CoreError {
    CoreError::invalid(field, format!("the model does not know task {task:?}"))
}
