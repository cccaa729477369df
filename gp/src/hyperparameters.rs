//! Named hyperparameters in original units: what a user gives as starting values and what a fitted
//! model reports.

use serde::{Deserialize, Serialize};

/// The hyperparameters of one GP (one output; for `independent`, one task).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Hyperparameters {
    /// `σ_f²`.
    pub signal_variance: f64,
    /// `l` (one for `se`, `D` for `se_ard`/`matern52`), in input units.
    pub lengthscales: Vec<f64>,
    /// `σ_n²` (the shared noise; under per-task noise, the estimate tasks with few rows borrow).
    pub noise_variance: f64,
    /// Per-task `σ²_t` in task-index order (per-task noise only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_noise_variances: Option<Vec<f64>>,
    /// Task features `φ_p` in task-index order (`features`, `fixed_features`, extra descriptor features).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_features: Option<Vec<Vec<f64>>>,
    /// The task covariance `B`, `M × M` row by row (`free_form`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_covariance: Option<Vec<Vec<f64>>>,
    /// Length scales over the task attributes (`descriptors`), in attribute units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descriptor_lengthscales: Option<Vec<f64>>,
}

/// Hyperparameters of a whole model of one output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "hyperparameters")]
pub enum ModelHyperparameters {
    /// `multitask` or `pooled`: one set.
    Shared(Hyperparameters),
    /// `independent`: one set per task, in task-index order.
    PerTask(Vec<Hyperparameters>),
}
