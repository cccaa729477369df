//! The model config of `POST /v1/models`; `validate.rs` checks it against the dataset.

use std::collections::BTreeMap;

use mtgp_gp::{DataKernel, ModelKind, NoiseModel};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::FieldError;

/// `task_similarity`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
#[schema(example = json!({"type": "features", "dim": 2}))]
pub enum TaskSimilarityConfig {
    /// Learned task features (the default, `dim` 2).
    Features {
        /// `D_φ`.
        #[serde(default = "two")]
        dim: usize,
        /// One set of features for all outputs (a `multitask` model): trained on the sum of the
        /// outputs' objectives, each output keeping its own data kernel, signal variance and
        /// noise. Default false: each output learns its own.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        shared: bool,
    },
    /// The task covariance learned directly.
    FreeForm {
        /// `cholesky` (`B = W Wᵀ + diag κ`, default) or `nearest_spd`.
        #[serde(default = "cholesky")]
        parametrization: String,
        /// Rank of `W` (cholesky; default full).
        #[serde(default)]
        rank: Option<usize>,
    },
    /// SE kernel over the named numeric task attributes.
    Descriptors {
        /// Attribute names, e.g. `["load_g"]`.
        attributes: Vec<String>,
        /// Extra learned features (default 0).
        #[serde(default)]
        extra_features: usize,
    },
    /// Task features copied, frozen, from a ready model.
    FeaturesFrom {
        /// The model's id.
        model: String,
    },
}

fn two() -> usize {
    2
}
fn cholesky() -> String {
    "cholesky".into()
}
fn ten() -> usize {
    10
}
fn two_hundred() -> usize {
    200
}
fn yes() -> bool {
    true
}

/// `objective`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
#[schema(example = json!({"type": "marginal_likelihood"}))]
pub enum ObjectiveConfig {
    /// `log p(y | X)`.
    MarginalLikelihood,
    /// Held-out log density over `folds` (default 4) task-stratified folds.
    CrossValidation {
        /// `J ≥ 2`.
        #[serde(default = "four")]
        folds: usize,
    },
}

fn four() -> usize {
    4
}

/// Starting (or, with `optimize: false`, final) hyperparameters of one output, original units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"signal_variance": 1.3, "lengthscales": [0.4], "noise_variance": 1e-4, "task_features": {"0g": [0.0, 0.1], "600g": [1.2, 0.3]}}))]
pub struct HyperparametersConfig {
    /// `σ_f²`.
    pub signal_variance: f64,
    /// One per input (`se_ard`, `matern52`) or one (`se`).
    pub lengthscales: Vec<f64>,
    /// `σ_n²`.
    pub noise_variance: f64,
    /// Task name → `φ` (every task of the model).
    #[serde(default)]
    pub task_features: Option<BTreeMap<String, Vec<f64>>>,
    /// Task name → `σ²_t` (per-task noise).
    #[serde(default)]
    pub task_noise_variances: Option<BTreeMap<String, f64>>,
}

/// `POST /v1/models`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"dataset": "bha-small", "name": "fwd-c4", "inputs": ["p1"], "outputs": ["c4"], "tasks": null, "kind": "multitask", "kernel": "se_ard", "task_similarity": {"type": "features", "dim": 2}, "objective": {"type": "marginal_likelihood"}, "restarts": 10, "seed": 7, "max_iterations": 200, "normalize": true, "hyperparameters": null, "optimize": true}))]
pub struct ModelConfig {
    /// Dataset id or name.
    pub dataset: String,
    /// Optional name.
    #[serde(default)]
    pub name: Option<String>,
    /// Input columns.
    pub inputs: Vec<String>,
    /// Output columns: one MTGP each.
    pub outputs: Vec<String>,
    /// Task subset (default: every task with rows).
    #[serde(default)]
    pub tasks: Option<Vec<String>>,
    /// `multitask` (default), `independent` or `pooled`.
    #[serde(default = "multitask")]
    #[schema(value_type = String, example = "multitask")]
    pub kind: ModelKind,
    /// `se_ard` (default), `se` or `matern52`.
    #[serde(default = "se_ard")]
    #[schema(value_type = String, example = "se_ard")]
    pub kernel: DataKernel,
    /// Default `{"type": "features", "dim": 2}`.
    #[serde(default = "features")]
    pub task_similarity: TaskSimilarityConfig,
    /// `shared` (default) or `per_task`.
    #[serde(default = "shared")]
    #[schema(value_type = String, example = "shared")]
    pub noise: NoiseModel,
    /// Default `{"type": "marginal_likelihood"}` (README, "Model options": as good as 4-fold
    /// cross-validation or better on the simulator, and far cheaper).
    #[serde(default = "marginal_likelihood")]
    pub objective: ObjectiveConfig,
    /// Random restarts, ≥ 1 (default 10).
    #[serde(default = "ten")]
    pub restarts: usize,
    /// Seed (default 0).
    #[serde(default)]
    #[schema(value_type = usize)]
    pub seed: u64,
    /// L-BFGS iterations per restart, ≥ 1 (default 200).
    #[serde(default = "two_hundred")]
    pub max_iterations: usize,
    /// Standardize outputs, scale inputs (default true).
    #[serde(default = "yes")]
    pub normalize: bool,
    /// Per output name: starting values, or final ones with `optimize: false`.
    #[serde(default)]
    pub hyperparameters: Option<BTreeMap<String, HyperparametersConfig>>,
    /// Optimize (default true).
    #[serde(default = "yes")]
    pub optimize: bool,
}

impl ModelConfig {
    /// What can be wrong with `hyperparameters` without looking at the data: per-task noise that
    /// is not a positive number. (Task names and length-scale counts are checked against the
    /// data in `validate.rs`; the length of task features is left to the engine, whose error
    /// fails the job.)
    pub fn hyperparameter_problems(&self) -> Vec<FieldError> {
        let mut errors = Vec::new();
        for (output, h) in self.hyperparameters.iter().flatten() {
            for (task, v) in h.task_noise_variances.iter().flatten() {
                if !(v.is_finite() && *v > 0.0) {
                    errors.push(FieldError::new(
                        format!("hyperparameters.{output}.task_noise_variances.{task}"),
                        "must be a positive number",
                    ));
                }
            }
        }
        errors
    }
}

fn multitask() -> ModelKind {
    ModelKind::Multitask
}
fn se_ard() -> DataKernel {
    DataKernel::SeArd
}
fn features() -> TaskSimilarityConfig {
    TaskSimilarityConfig::Features {
        dim: 2,
        shared: false,
    }
}
fn shared() -> NoiseModel {
    NoiseModel::Shared
}
fn marginal_likelihood() -> ObjectiveConfig {
    ObjectiveConfig::MarginalLikelihood
}
