//! The request body of an adaptation (serde, with an OpenAPI schema and example).

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

use crate::datasets::views::ValuesIn;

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
    /// The rows (also stored in the dataset). Each needs the model's inputs and at least one of
    /// its outputs; any other column may be left out or `null`, and each output adapts from the
    /// rows that carry it (every output needs at least one).
    pub observations: Vec<ValuesIn>,
    /// `new_task` (default), `none` or `all`.
    #[serde(default)]
    pub optimize: AdaptMode,
}
