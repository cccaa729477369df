//! Request and response bodies of the dataset use cases (serde, with OpenAPI schemas and examples).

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
// Rows of the simulator's `small` preset, every column of the dataset example's.
#[schema(example = json!({"observations": [{"task": "0g", "values": {"p1": 0.0, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.1127, "c2": 0.2191, "c3": 0.2193, "c4": 0.2282, "c5": 0.3242, "c6": 0.3245}},
    {"task": "0g", "values": {"p1": 0.6, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.1894, "c2": 0.2174, "c3": 0.2184, "c4": 0.3029, "c5": 0.3247, "c6": 0.3256}},
    {"task": "0g", "values": {"p1": 1.2, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.217, "c2": 0.2186, "c3": 0.2182, "c4": 0.3296, "c5": 0.326, "c6": 0.3248}},
    {"task": "430g", "values": {"p1": 0.27, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.1634, "c2": 0.2165, "c3": 0.2169, "c4": 0.2799, "c5": 0.3186, "c6": 0.3185}},
    {"task": "430g", "values": {"p1": 0.87, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.2105, "c2": 0.2172, "c3": 0.2169, "c4": 0.3298, "c5": 0.3194, "c6": 0.3189}},
    {"task": "430g", "values": {"p1": 1.47, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.2267, "c2": 0.2153, "c3": 0.2143, "c4": 0.3453, "c5": 0.3189, "c6": 0.3192}}]}))]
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
    #[param(example = true)]
    pub create_tasks: bool,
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
