//! Response bodies of the model use cases (serde, with OpenAPI schemas and examples).

use std::collections::BTreeMap;

use mtgp_store::ModelStatus;
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

/// A model's status, progress and training report.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"id": "5a1c…", "name": "fwd-c4", "status": "training", "dataset": "0b8e…", "parent": null, "config": {"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4"]}, "progress": {"restart": 3, "restarts": 10, "phase": "polishing", "iteration": 41, "best_objective": 512.3, "outputs_done": 1, "outputs_total": 2, "done": ["c3"], "outputs": [{"output": "c3", "state": "succeeded", "restart": null, "restarts": null, "phase": null, "iteration": null, "best_objective": null}, {"output": "c4", "state": "running", "restart": 3, "restarts": 10, "phase": "polishing", "iteration": 41, "best_objective": 512.3}], "attempts": 1}, "error": null, "training": null, "created_at": "2026-12-14T20:00:00.000Z", "updated_at": "2026-12-14T20:00:02.000Z"}))]
pub struct ModelView {
    /// Id.
    pub id: String,
    /// Name.
    pub name: Option<String>,
    /// queued | training | ready | failed | cancelled.
    #[schema(value_type = String)]
    pub status: ModelStatus,
    /// The dataset's id (null once deleted).
    pub dataset: Option<String>,
    /// The model this one was adapted from.
    pub parent: Option<String>,
    /// The config.
    #[schema(value_type = Object)]
    pub config: Value,
    /// While queued or training: the first running output's restart i of n, phase, iteration and
    /// best objective; `outputs_done` of `outputs_total`, `done` (their names), and `outputs`: each
    /// output's state and own progress (several train at once).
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
    /// The one embedding and similarity every output shares, when the model's task features are
    /// shared (`task_similarity.shared`); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shared: Option<OutputTasks>,
}
