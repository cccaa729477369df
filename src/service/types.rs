//! Request and response bodies of the v1 API (serde + OpenAPI schemas with examples).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

/// `POST /v1/datasets`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "bha-small", "columns": ["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"], "description": "simulated trunk, chamber 1 swept"}))]
pub struct CreateDataset {
    /// Unique name (letters, digits, `.`, `_`, `-`).
    pub name: String,
    /// Numeric column names, in row order.
    pub columns: Vec<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
}

/// A dataset.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"id": "0b8e6f2e-4f3c-4d8e-9a55-2f3c1e7d9b10", "name": "bha-small", "columns": ["p1","c4"], "description": null, "task_count": 6, "observation_count": 306, "created_at": "2026-12-14T20:00:00.000Z"}))]
pub struct DatasetView {
    /// Id.
    pub id: String,
    /// Name.
    pub name: String,
    /// Columns.
    pub columns: Vec<String>,
    /// Free text.
    pub description: Option<String>,
    /// Tasks.
    pub task_count: i64,
    /// Rows.
    pub observation_count: i64,
    /// RFC 3339.
    pub created_at: String,
}

/// `GET /v1/datasets`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"datasets": []}))]
pub struct DatasetList {
    /// Oldest first.
    pub datasets: Vec<DatasetView>,
}

/// `POST /v1/datasets/{dataset}/tasks`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"name": "430g", "attributes": {"load_g": 430}}))]
pub struct CreateTask {
    /// Unique in the dataset.
    pub name: String,
    /// Free attributes.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub attributes: Map<String, Value>,
}

/// A task of a dataset.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"name": "430g", "attributes": {"load_g": 430}, "observation_count": 51, "created_at": "2026-12-14T20:00:00.000Z"}))]
pub struct TaskView {
    /// Name.
    pub name: String,
    /// Attributes.
    #[schema(value_type = Object)]
    pub attributes: Map<String, Value>,
    /// Rows.
    pub observation_count: i64,
    /// RFC 3339.
    pub created_at: String,
}

/// `GET /v1/datasets/{dataset}/tasks`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"tasks": [{"name": "0g", "attributes": {}, "observation_count": 51, "created_at": "2026-12-14T20:00:00.000Z"}]}))]
pub struct TaskList {
    /// In creation order.
    pub tasks: Vec<TaskView>,
}

/// One uploaded row.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"task": "430g", "values": {"p1": 0.3, "c4": 0.161}}))]
pub struct ObservationIn {
    /// The task's name.
    pub task: String,
    /// A number for every column.
    #[schema(value_type = Object)]
    pub values: Map<String, Value>,
}

/// `POST /v1/datasets/{dataset}/observations` as JSON (`text/csv` with header `task,<columns>`
/// is the other form).
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"observations": [{"task": "430g", "values": {"p1": 0.3, "c4": 0.161}}]}))]
pub struct ObservationsUpload {
    /// The rows, all stored or none.
    pub observations: Vec<ObservationIn>,
}

/// `{"inserted": N}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"inserted": 306}))]
pub struct Inserted {
    /// Rows stored.
    pub inserted: usize,
}

/// A stored row.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"id": 17, "task": "430g", "values": {"p1": 0.3, "c4": 0.161}}))]
pub struct ObservationView {
    /// Row id.
    pub id: i64,
    /// Task.
    pub task: String,
    /// Column → value.
    pub values: BTreeMap<String, f64>,
}

/// A page of rows.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"observations": [{"id": 17, "task": "430g", "values": {"p1": 0.3, "c4": 0.161}}], "next_cursor": "17"}))]
pub struct ObservationPage {
    /// Rows in insertion order.
    pub observations: Vec<ObservationView>,
    /// Pass as `cursor` for the next page; null on the last.
    pub next_cursor: Option<String>,
}

/// `?task=&limit=&cursor=`.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
pub struct ObservationQuery {
    /// Only this task's rows.
    pub task: Option<String>,
    /// Page size, 1..=1000 (default 100).
    pub limit: Option<i64>,
    /// `next_cursor` of the previous page.
    pub cursor: Option<String>,
}

/// `?create_tasks=true`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
pub struct UploadQuery {
    /// Create tasks the upload names but the dataset lacks.
    #[serde(default)]
    pub create_tasks: bool,
}

/// A model's status, progress and training report.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"id": "5a1c…", "name": "fwd-c4", "status": "training", "dataset": "0b8e…", "parent": null, "config": {"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4"]}, "progress": {"restart": 3, "restarts": 10, "iteration": 41, "best_objective": 512.3, "outputs_done": 0, "outputs_total": 1}, "error": null, "training": null, "created_at": "2026-12-14T20:00:00.000Z", "updated_at": "2026-12-14T20:00:02.000Z"}))]
pub struct ModelView {
    /// Id.
    pub id: String,
    /// Name.
    pub name: Option<String>,
    /// queued | training | ready | failed | cancelled.
    pub status: String,
    /// The dataset's id (null once deleted).
    pub dataset: Option<String>,
    /// The model this one was adapted from.
    pub parent: Option<String>,
    /// The config.
    #[schema(value_type = Object)]
    pub config: Value,
    /// While queued or training: restart i of n, iteration, best objective, outputs done.
    #[schema(value_type = Option<Object>)]
    pub progress: Option<Value>,
    /// Why it failed.
    pub error: Option<String>,
    /// When ready: `{"outputs": {name: {hyperparameters, objective, log_marginal_likelihood, n, seconds, restarts}}}`.
    #[schema(value_type = Option<Object>)]
    pub training: Option<Value>,
    /// RFC 3339.
    pub created_at: String,
    /// RFC 3339.
    pub updated_at: String,
}

/// `GET /v1/models`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"models": []}))]
pub struct ModelList {
    /// Oldest first.
    pub models: Vec<ModelView>,
}

/// One task as a model sees it.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"name": "430g", "features": [0.8, -0.1], "rows": 51}))]
pub struct ModelTask {
    /// Name.
    pub name: String,
    /// Learned features `φ` (feature-based similarities).
    pub features: Option<Vec<f64>>,
    /// Training rows.
    pub rows: usize,
}

/// The tasks of one output.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"tasks": [{"name": "0g", "features": [0.0, 0.1], "rows": 51}, {"name": "600g", "features": [1.2, 0.3], "rows": 51}], "similarity": [[1.0, 0.42], [0.42, 1.0]]}))]
pub struct OutputTasks {
    /// In task-index order.
    pub tasks: Vec<ModelTask>,
    /// `K_t`, row by row.
    pub similarity: Vec<Vec<f64>>,
}

/// `GET /v1/models/{id}/tasks`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"outputs": {"c4": {"tasks": [{"name": "0g", "features": [0.0, 0.1], "rows": 51}], "similarity": [[1.0]]}}}))]
pub struct ModelTasks {
    /// Per output.
    pub outputs: BTreeMap<String, OutputTasks>,
}

/// `POST /v1/models/{id}/predict`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"task": "430g", "inputs": [[0.3], [0.6]], "include_noise": false, "full_covariance": false}))]
pub struct PredictRequest {
    /// A task the model knows.
    pub task: String,
    /// Points, one row of the model's inputs each.
    pub inputs: Vec<Vec<f64>>,
    /// Add the noise variance.
    #[serde(default)]
    pub include_noise: bool,
    /// Also the full covariance.
    #[serde(default)]
    pub full_covariance: bool,
}

/// One output's predictions.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"mean": [0.161, 0.158], "variance": [1.2e-7, 1.4e-7]}))]
pub struct OutputPrediction {
    /// Mean per point.
    pub mean: Vec<f64>,
    /// Variance per point (latent, or noisy with `include_noise`).
    pub variance: Vec<f64>,
    /// Covariance, row by row (with `full_covariance`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<Vec<f64>>>,
}

/// Predictions for every output.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"task": "430g", "outputs": {"c4": {"mean": [0.161, 0.158], "variance": [1.2e-7, 1.4e-7]}}}))]
pub struct PredictResponse {
    /// The task.
    pub task: String,
    /// Per output.
    pub outputs: BTreeMap<String, OutputPrediction>,
}

/// A row for adaptation or evaluation: a value for each of the model's inputs and outputs.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"values": {"p1": 0.3, "c4": 0.161}}))]
pub struct ValuesIn {
    /// Column → value.
    #[schema(value_type = Object)]
    pub values: Map<String, Value>,
}

/// How much an adaptation re-optimizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
#[schema(example = "new_task")]
pub enum AdaptMode {
    /// Optimize only the new task's features (synchronous).
    #[default]
    NewTask,
    /// Only condition on the rows (synchronous).
    None,
    /// Queue a full retrain with the rows added.
    All,
}

/// `POST /v1/models/{id}/adapt`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"task": "250g", "attributes": {"load_g": 250}, "observations": [{"values": {"p1": 0.0, "c4": 0.121}}, {"values": {"p1": 0.75, "c4": 0.17}}, {"values": {"p1": 1.5, "c4": 0.2}}], "optimize": "new_task"}))]
pub struct AdaptRequest {
    /// The task (new, or one the model knows).
    pub task: String,
    /// Its attributes, when it is new.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub attributes: Map<String, Value>,
    /// The rows (also stored in the dataset).
    pub observations: Vec<ValuesIn>,
    /// `new_task` (default), `none` or `all`.
    #[serde(default)]
    pub optimize: AdaptMode,
}

/// `POST /v1/models/{id}/evaluate`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"task": "430g", "observations": [{"values": {"p1": 0.3, "c4": 0.161}}]}))]
pub struct EvaluateRequest {
    /// A task the model knows.
    pub task: String,
    /// Held-out rows.
    pub observations: Vec<ValuesIn>,
}

/// Held-out metrics of one output.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"nll": -5.1, "rmse": 0.0008, "n": 12}))]
pub struct OutputMetrics {
    /// Mean negative log predictive density (noisy variance).
    pub nll: f64,
    /// Root mean squared error.
    pub rmse: f64,
    /// Rows.
    pub n: usize,
}

/// `{"task", "outputs": {name: {nll, rmse, n}}}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"task": "430g", "outputs": {"c4": {"nll": -5.1, "rmse": 0.0008, "n": 12}}}))]
pub struct EvaluateResponse {
    /// The task.
    pub task: String,
    /// Per output.
    pub outputs: BTreeMap<String, OutputMetrics>,
}
