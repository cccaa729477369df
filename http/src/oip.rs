//! The Open Inference Protocol (KServe V2) view of a ready model: input tensor `x` FP64 `[n, D]`,
//! the task in `parameters.task`; outputs `mean`, `variance` (latent) and `predictive_variance`
//! FP64 `[n]` (or `[n, K]` for K outputs, columns in `parameters.outputs` order).

use axum::extract::State;
use mtgp_core::models::ModelStatus;
use mtgp_core::predict::{Prediction, Predictions};
use mtgp_core::{CoreError, Health, Models, Predictor};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::AppState;
use super::error::{OipError, OipErrorBody};
use super::extract::{OipJson, Path};

/// The routes of this file.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(live))
        .routes(routes!(ready))
        .routes(routes!(server_metadata))
        .routes(routes!(model_metadata))
        .routes(routes!(model_ready))
        .routes(routes!(infer))
}

/// A tensor's name, type and shape.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"name": "x", "datatype": "FP64", "shape": [-1, 1]}))]
pub struct TensorMetadata {
    /// Name.
    pub name: String,
    /// Element type.
    pub datatype: String,
    /// Shape; -1 is any size.
    pub shape: Vec<i64>,
}

/// `GET /v2/models/{id}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"name": "5a1c…", "versions": [], "platform": "mtgp", "inputs": [{"name": "x", "datatype": "FP64", "shape": [-1, 1]}], "outputs": [{"name": "mean", "datatype": "FP64", "shape": [-1]}]}))]
pub struct ModelMetadata {
    /// The model id.
    pub name: String,
    /// Versions (none: models are immutable).
    pub versions: Vec<String>,
    /// `mtgp`.
    pub platform: String,
    /// `x`.
    pub inputs: Vec<TensorMetadata>,
    /// `mean`, `variance`, `predictive_variance`.
    pub outputs: Vec<TensorMetadata>,
}

/// An input tensor.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[schema(example = json!({"name": "x", "datatype": "FP64", "shape": [2, 1], "data": [0.3, 0.6]}))]
pub struct InferInput {
    /// `x`.
    #[allow(dead_code)]
    // accepted as the protocol sends it; the one tensor is `x` whatever its name
    pub name: String,
    /// `[n, D]`.
    pub shape: Vec<i64>,
    /// `FP64` (or `FP32`).
    pub datatype: String,
    /// Per-tensor parameters (`task` is also read here).
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub parameters: Option<Map<String, Value>>,
    /// Row-major values, flat or nested.
    #[schema(value_type = Vec<f64>)]
    pub data: Value,
}

/// `POST /v2/models/{id}/infer`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[schema(example = json!({"id": "r1", "parameters": {"task": "430g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [2, 1], "data": [0.3, 0.6]}]}))]
pub struct InferRequest {
    /// Echoed back.
    #[serde(default)]
    pub id: Option<String>,
    /// `{"task": "<name>"}`.
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub parameters: Option<Map<String, Value>>,
    /// One tensor, `x`.
    pub inputs: Vec<InferInput>,
    /// Requested outputs (all are returned).
    #[serde(default)]
    #[allow(dead_code)] // accepted as the protocol sends it; every output is returned
    pub outputs: Option<Vec<RequestedOutput>>,
}

/// A requested output tensor (every output is returned whatever is requested).
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[schema(example = json!({"name": "mean"}))]
#[allow(dead_code)] // accepted as the protocol sends it; every output is returned
pub struct RequestedOutput {
    /// `mean`, `variance` or `predictive_variance`.
    pub name: String,
    /// Per-tensor parameters.
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub parameters: Option<Map<String, Value>>,
}

/// An output tensor.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"name": "mean", "datatype": "FP64", "shape": [2], "data": [0.161, 0.158]}))]
pub struct InferOutput {
    /// `mean`, `variance` or `predictive_variance`.
    pub name: String,
    /// Element type.
    pub datatype: String,
    /// `[n]` or `[n, K]`.
    pub shape: Vec<usize>,
    /// `{"outputs": [...]}`: the output column of each tensor column.
    #[schema(value_type = Object)]
    pub parameters: Value,
    /// Row-major values.
    pub data: Vec<f64>,
}

/// The inference response.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"model_name": "5a1c…", "id": "r1", "outputs": [{"name": "mean", "datatype": "FP64", "shape": [2], "parameters": {"outputs": ["c4"]}, "data": [0.161, 0.158]}]}))]
pub struct InferResponse {
    /// The model id.
    pub model_name: String,
    /// The request's id.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// The tensors.
    pub outputs: Vec<InferOutput>,
}

/// Liveness.
#[utoipa::path(get, path = "/v2/health/live", tag = "oip", responses((status = 200, description = "the process is up", body = Object, example = json!({"live": true}))))]
async fn live() -> axum::Json<Value> {
    axum::Json(json!({"live": true}))
}

/// Readiness.
#[utoipa::path(get, path = "/v2/health/ready", tag = "oip", responses((status = 200, description = "whether the service takes requests", body = Object, example = json!({"ready": true}))))]
async fn ready(State(s): State<Health>) -> axum::Json<Value> {
    axum::Json(json!({"ready": s.ready().await}))
}

/// Server metadata.
#[utoipa::path(get, path = "/v2", tag = "oip", responses((status = 200, description = "the server's name, version and extensions", body = Object, example = json!({"name": "mtgp", "version": "0.1.0", "extensions": []}))))]
async fn server_metadata() -> axum::Json<Value> {
    axum::Json(json!({"name": "mtgp", "version": env!("CARGO_PKG_VERSION"), "extensions": []}))
}

/// A ready model's tensors.
#[utoipa::path(get, path = "/v2/models/{id}", tag = "oip", params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "the model's input and output tensors", body = ModelMetadata), (status = 404, description = "no model has that id", body = OipErrorBody), (status = 409, description = "the model is not ready", body = OipErrorBody)))]
async fn model_metadata(
    State(s): State<Predictor>,
    Path(id): Path<String>,
) -> Result<axum::Json<ModelMetadata>, OipError> {
    let (inputs, outputs) = s.signature(&id).await?;
    let shape = if outputs.len() == 1 {
        vec![-1]
    } else {
        vec![-1, outputs.len() as i64]
    };
    let tensor = |name: &str, shape: Vec<i64>| TensorMetadata {
        name: name.into(),
        datatype: "FP64".into(),
        shape,
    };
    Ok(axum::Json(ModelMetadata {
        name: id,
        versions: vec![],
        platform: "mtgp".into(),
        inputs: vec![tensor("x", vec![-1, inputs.len() as i64])],
        outputs: ["mean", "variance", "predictive_variance"]
            .iter()
            .map(|n| tensor(n, shape.clone()))
            .collect(),
    }))
}

/// Whether a model is ready.
#[utoipa::path(get, path = "/v2/models/{id}/ready", tag = "oip", params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "whether the model is ready", body = Object, example = json!({"name": "5a1c…", "ready": true})), (status = 404, description = "no model has that id", body = OipErrorBody)))]
async fn model_ready(
    State(s): State<Models>,
    Path(id): Path<String>,
) -> Result<axum::Json<Value>, OipError> {
    let m = s.get(&id).await?;
    Ok(axum::Json(
        json!({"name": id, "ready": m.status == ModelStatus::Ready}),
    ))
}

/// Flattens nested arrays of numbers.
fn flatten(v: &Value, out: &mut Vec<f64>) -> Result<(), CoreError> {
    match v {
        Value::Array(items) => items.iter().try_for_each(|i| flatten(i, out)),
        Value::Number(n) => {
            out.push(n.as_f64().unwrap_or(f64::NAN));
            Ok(())
        }
        _ => Err(CoreError::invalid(
            "inputs[0].data",
            "must contain only numbers",
        )),
    }
}

/// What an inference request asks: the task, the points (row-major) and their width.
struct Query {
    task: String,
    points: Vec<f64>,
    width: i64,
}

impl InferRequest {
    /// The task and the `[n, D]` tensor `x`, checked.
    fn query(&self) -> Result<Query, CoreError> {
        let [x] = self.inputs.as_slice() else {
            return Err(CoreError::invalid(
                "inputs",
                "expected exactly one input tensor, \"x\"",
            ));
        };
        let task = self
            .parameters
            .as_ref()
            .or(x.parameters.as_ref())
            .and_then(|p| p.get("task"))
            .and_then(Value::as_str)
            .ok_or_else(|| {
                CoreError::invalid("parameters.task", "the task to predict is required")
            })?
            .to_owned();
        if !matches!(x.datatype.as_str(), "FP64" | "FP32") {
            return Err(CoreError::invalid("inputs[0].datatype", "must be FP64"));
        }
        let mut points = Vec::new();
        flatten(&x.data, &mut points)?;
        let elements = x
            .shape
            .iter()
            .try_fold(1i64, |a, &b| if b >= 1 { a.checked_mul(b) } else { None });
        if !matches!(x.shape.len(), 1 | 2) || elements != Some(points.len() as i64) {
            return Err(CoreError::invalid(
                "inputs[0].shape",
                "must be [n, D] and match the data",
            ));
        }
        let width = x.shape.get(1).copied().unwrap_or(1);
        Ok(Query {
            task,
            points,
            width,
        })
    }
}

impl InferResponse {
    /// The tensors of every output's predictions: `[n]` for one output, `[n, K]` for `K`.
    fn new(model_name: String, id: Option<String>, predictions: &Predictions) -> Self {
        let k = predictions.len();
        let n = predictions.first().map_or(0, |(_, p)| p.mean.len());
        let names: Vec<&str> = predictions.iter().map(|(n, _)| n.as_str()).collect();
        let shape = if k == 1 { vec![n] } else { vec![n, k] };
        let tensor = |name: &str, pick: &dyn Fn(&Prediction) -> &Vec<f64>| InferOutput {
            name: name.into(),
            datatype: "FP64".into(),
            shape: shape.clone(),
            parameters: json!({"outputs": names}),
            data: (0..n)
                .flat_map(|i| predictions.iter().map(move |(_, p)| pick(p)[i]))
                .collect(),
        };
        InferResponse {
            model_name,
            id,
            outputs: vec![
                tensor("mean", &|p| &p.mean),
                tensor("variance", &|p| &p.latent_variance),
                tensor("predictive_variance", &|p| &p.noisy_variance),
            ],
        }
    }
}

/// Predict: `x` `[n, D]` and `parameters.task`.
#[utoipa::path(post, path = "/v2/models/{id}/infer", tag = "oip", request_body = InferRequest,
    params(("id" = String, Path, description = "Model id")),
    responses((status = 200, description = "the mean and variances as output tensors", body = InferResponse), (status = 400, description = "the body does not parse", body = OipErrorBody), (status = 404, description = "no model has that id", body = OipErrorBody),
        (status = 409, description = "the model is not ready, or the task is not one it knows", body = OipErrorBody), (status = 413, body = OipErrorBody, description = "body over --body-limit-mb"),
        (status = 422, body = OipErrorBody, description = "invalid, or more points than --max-predict-points"),
        (status = 503, body = OipErrorBody, description = "over --max-concurrent-predictions; retry after Retry-After seconds",
            headers(("Retry-After" = u64, description = "seconds to wait")))))]
async fn infer(
    State(s): State<Predictor>,
    Path(id): Path<String>,
    OipJson(req): OipJson<InferRequest>,
) -> Result<axum::Json<InferResponse>, OipError> {
    let q = req.query()?;
    let predictions = s
        .infer(&id, &q.task, q.points, q.width, "inputs[0].shape")
        .await?;
    Ok(axum::Json(InferResponse::new(id, req.id, &predictions)))
}
