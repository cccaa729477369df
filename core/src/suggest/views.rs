//! The request and answer of a suggestion (serde, with OpenAPI schemas and examples).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

use crate::datasets::views::ValuesIn;

/// What a suggestion lowers (docs/design.md §1.11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
#[schema(example = "integrated_variance")]
pub enum SuggestCriterion {
    /// The mean latent variance over the candidates: each pick the candidate that lowers it most.
    #[default]
    IntegratedVariance,
    /// The largest latent variance over the candidates: each pick the candidate where it is.
    MaxVariance,
}

/// `POST /v1/models/{id}/suggest`: which inputs to measure next for a task. The candidates are
/// given (`candidates`) or a regular grid over `bounds` with `grid` values per input.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"task": "430g", "count": 3, "bounds": {"p1": [0.0, 1.5]}, "grid": 31}))]
pub struct SuggestRequest {
    /// A task the model knows; a new one, with `observations`; or, for a `descriptors` model, a
    /// task without rows, by its `attributes` (or the dataset's attributes of it).
    pub task: String,
    /// How many inputs to suggest (at most the candidates).
    pub count: i64,
    /// Candidate inputs, one row of the model's inputs each (or `bounds`).
    #[serde(default)]
    pub candidates: Option<Vec<Vec<f64>>>,
    /// Per input of the model, `[low, high]`: the candidates are a regular grid over them.
    #[serde(default)]
    #[schema(value_type = Option<Object>, example = json!({"p1": [0.0, 1.5]}))]
    pub bounds: Option<BTreeMap<String, Vec<f64>>>,
    /// Values per input of the grid over `bounds` (default 11; the grid has `grid^inputs` points).
    #[serde(default)]
    pub grid: Option<i64>,
    /// The outputs whose variance counts (default every output).
    #[serde(default)]
    pub outputs: Option<Vec<String>>,
    /// `integrated_variance` (default) or `max_variance`.
    #[serde(default)]
    pub criterion: SuggestCriterion,
    /// Rows of the task already measured (a new task's, as in adapt): the suggestion is for the
    /// model adapted to them, which is not stored.
    #[serde(default)]
    pub observations: Vec<ValuesIn>,
    /// A new task's attributes (for `descriptors` models).
    #[serde(default)]
    #[schema(value_type = Object)]
    pub attributes: Map<String, Value>,
}

/// One output's latent variances over the candidates, in its unit squared.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"mean_variance": 2.1e-7, "max_variance": 6.4e-7}))]
pub struct OutputVariance {
    /// The mean over the candidates.
    pub mean_variance: f64,
    /// The largest over the candidates.
    pub max_variance: f64,
}

/// The criterion and every output's variances at one step.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"criterion": 0.0031, "outputs": {"c4": {"mean_variance": 2.1e-7, "max_variance": 6.4e-7}}}))]
pub struct Standing {
    /// The criterion's value: variances in each output's normalized units (divided by the
    /// variance of its training outputs), summed over outputs.
    pub criterion: f64,
    /// Per output.
    pub outputs: BTreeMap<String, OutputVariance>,
}

/// One suggested input.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"inputs": [0.75], "candidate": 15, "criterion": 0.0012, "outputs": {"c4": {"mean_variance": 8.0e-8, "max_variance": 2.9e-7}}}))]
pub struct Suggested {
    /// The input, in the model's input order.
    pub inputs: Vec<f64>,
    /// Its index among the candidates (or the grid's points, the first input fastest).
    pub candidate: usize,
    /// The criterion once it and the inputs before it are measured.
    pub criterion: f64,
    /// Per output, the variances then.
    pub outputs: BTreeMap<String, OutputVariance>,
}

/// The inputs to measure, in order.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"task": "430g", "criterion": "integrated_variance", "inputs": ["p1"], "candidates": 31, "before": {"criterion": 0.0031, "outputs": {"c4": {"mean_variance": 2.1e-7, "max_variance": 6.4e-7}}}, "suggestions": [{"inputs": [0.75], "candidate": 15, "criterion": 0.0012, "outputs": {"c4": {"mean_variance": 8.0e-8, "max_variance": 2.9e-7}}}]}))]
pub struct SuggestResponse {
    /// The task.
    pub task: String,
    /// The criterion.
    pub criterion: SuggestCriterion,
    /// The model's inputs, the order of every `inputs`.
    pub inputs: Vec<String>,
    /// How many candidates there were.
    pub candidates: usize,
    /// The criterion before any suggested input is measured.
    pub before: Standing,
    /// The inputs to measure, in order.
    pub suggestions: Vec<Suggested>,
}
