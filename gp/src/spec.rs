//! What to fit: kind, data kernel, task similarity, noise and objective (docs/design.md §1.1,
//! §1.2, §1.4) and the optimizer's settings, as checked types.

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::hyperparameters::ModelHyperparameters;

/// How rows of different tasks relate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// One MTGP over all tasks: `K = K_t[t,t] ⊙ K_x + σ_n² I`.
    Multitask,
    /// One ordinary GP per task on its own rows.
    Independent,
    /// One GP on all rows, the task ignored.
    Pooled,
}

/// The data kernel `k_x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DataKernel {
    /// Squared exponential with one shared length scale.
    Se,
    /// Squared exponential with one length scale per input (automatic relevance determination).
    SeArd,
    /// Matérn 5/2 with one length scale per input.
    Matern52,
}

/// How the task covariance `B` is parametrized in `free_form`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "parametrization")]
pub enum FreeFormParametrization {
    /// `B = W Wᵀ + diag κ`, `W ∈ R^{M×r}`; `rank: None` means full rank `r = M`.
    Cholesky {
        /// The rank `r` of `W`, at most `M`.
        rank: Option<usize>,
    },
    /// Raw symmetric entries projected onto the nearest SPD matrix (Higham 1988) at each evaluation.
    NearestSpd,
}

/// The task kernel `k_t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum TaskSimilarity {
    /// Learned task features `φ_p ∈ R^dim`, `k_t(p,q) = exp(-½‖φ_p − φ_q‖²)`.
    Features {
        /// Feature dimension `D_φ` (default 2).
        dim: usize,
    },
    /// The task covariance learned directly.
    FreeForm {
        /// Its parametrization.
        #[serde(flatten)]
        parametrization: FreeFormParametrization,
    },
    /// SE kernel over the tasks' attribute vectors ([`crate::TrainingData::task_attributes`]) with
    /// one learned length scale per attribute, times an optional learned-features kernel.
    Descriptors {
        /// Dimension of the extra learned features (0 = attributes only).
        extra_features: usize,
    },
    /// Task features given and frozen (another model's features: the thesis's fwd-inv).
    FixedFeatures {
        /// One feature vector per task, in task-index order.
        features: Vec<Vec<f64>>,
    },
}

/// Observation noise on the diagonal of `K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseModel {
    /// One `σ_n²` for all rows.
    Shared,
    /// One `σ²_t` per task; tasks with fewer than [`crate::spec::PER_TASK_NOISE_MIN_ROWS`] rows use
    /// the shared one.
    PerTask,
}

/// Tasks with fewer rows than this borrow the shared noise under [`NoiseModel::PerTask`].
pub const PER_TASK_NOISE_MIN_ROWS: usize = 3;

/// The objective the optimizer maximizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum Objective {
    /// `log p(y | X)`.
    MarginalLikelihood,
    /// Sum of held-out log predictive densities over `folds` task-stratified folds.
    CrossValidation {
        /// Number of folds `J ≥ 2` (default 4).
        folds: usize,
    },
}

/// Optimizer and preprocessing settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Random restarts (≥ 1; default 10). The first start is the given or default hyperparameters.
    pub restarts: usize,
    /// Seed for starts and folds; the same seed gives bit-identical results.
    pub seed: u64,
    /// L-BFGS iterations per restart (≥ 1; default 200).
    pub max_iterations: usize,
    /// Standardize outputs and scale inputs (default true).
    pub normalize: bool,
    /// Optimize (true) or take `initial` as the final hyperparameters (false).
    pub optimize: bool,
    /// Starting values (or final values when `optimize` is false), in original units.
    pub initial: Option<ModelHyperparameters>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            restarts: 10,
            seed: 0,
            max_iterations: 200,
            normalize: true,
            optimize: true,
            initial: None,
        }
    }
}

/// The whole model config for one output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// multitask, independent or pooled.
    pub kind: ModelKind,
    /// The data kernel.
    pub kernel: DataKernel,
    /// The task kernel (used by `multitask` only).
    pub task_similarity: TaskSimilarity,
    /// Shared or per-task noise.
    pub noise: NoiseModel,
    /// MLL or CV.
    pub objective: Objective,
    /// Optimizer settings.
    pub options: FitOptions,
}

impl Default for ModelSpec {
    fn default() -> Self {
        Self {
            kind: ModelKind::Multitask,
            kernel: DataKernel::SeArd,
            task_similarity: TaskSimilarity::Features { dim: 2 },
            noise: NoiseModel::Shared,
            objective: Objective::MarginalLikelihood,
            options: FitOptions::default(),
        }
    }
}

impl ModelSpec {
    /// Range checks that do not need the data: restarts ≥ 1, folds ≥ 2, dim ≥ 1, iterations ≥ 1.
    pub fn validate(&self) -> Result<(), GpError> {
        let bad = |field: &str, message: &str| {
            Err(GpError::InvalidSpec {
                field: field.into(),
                message: message.into(),
            })
        };
        if self.options.restarts < 1 {
            return bad("restarts", "must be at least 1");
        }
        if self.options.max_iterations < 1 {
            return bad("max_iterations", "must be at least 1");
        }
        if let Objective::CrossValidation { folds } = self.objective
            && folds < 2
        {
            return bad("objective.folds", "must be at least 2");
        }
        match &self.task_similarity {
            TaskSimilarity::Features { dim: 0 } => bad("task_similarity.dim", "must be at least 1"),
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::Cholesky { rank: Some(0) },
            } => bad("task_similarity.rank", "must be at least 1"),
            _ => Ok(()),
        }
    }
}
