//! Request and response bodies of prediction and evaluation (serde, with OpenAPI schemas and examples).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::datasets::views::ValuesIn;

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
