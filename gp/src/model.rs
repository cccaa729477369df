//! `fit`, and the serializable fitted-model description. (Owner: model work.)

use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::{GpError, ModelHyperparameters, ModelSpec, Normalization, Posterior, TrainingData};

/// Where a fit is, for progress reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The restart running, 1-based.
    pub restart: usize,
    /// Restarts in all (for `independent`, summed over tasks).
    pub restarts: usize,
    /// L-BFGS iteration within the restart.
    pub iteration: usize,
    /// Best objective found so far over all restarts.
    pub best_objective: Option<f64>,
}

/// What one restart did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RestartReport {
    /// For `independent`, the task this restart belongs to.
    pub task: Option<String>,
    /// The start, in original units.
    pub start: crate::Hyperparameters,
    /// The objective reached (None when the restart failed).
    pub final_objective: Option<f64>,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// Whether a convergence criterion was met (not the iteration cap).
    pub converged: bool,
    /// The largest jitter a factorization needed.
    pub jitter: f64,
    /// Why the restart failed, if it did.
    pub error: Option<String>,
}

/// The outcome of a fit besides the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The best objective (in normalized units, as optimized).
    pub objective: f64,
    /// `log p(y | X)` of the raw outputs at the chosen hyperparameters (with the Jacobian of the
    /// output normalization).
    pub log_marginal_likelihood: f64,
    /// Every restart.
    pub restarts: Vec<RestartReport>,
}

/// A fitted model and its report.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The model.
    pub model: FittedModel,
    /// How it was found.
    pub report: FitReport,
}

/// A serializable description of a fitted model of one output, from which the factor is rebuilt
/// exactly: spec, training rows (original units), normalization, hyperparameters (original units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedModel {
    spec: ModelSpec,
    data: TrainingData,
    normalization: Normalization,
    hyperparameters: ModelHyperparameters,
}

impl FittedModel {
    /// A model at given hyperparameters (original units), without optimizing.
    pub fn new(
        _spec: ModelSpec,
        _data: TrainingData,
        _hyperparameters: ModelHyperparameters,
    ) -> Result<Self, GpError> {
        todo!()
    }
    /// The spec it was fitted with.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    /// Its training rows, original units.
    pub fn data(&self) -> &TrainingData {
        &self.data
    }
    /// The normalization constants.
    pub fn normalization(&self) -> &Normalization {
        &self.normalization
    }
    /// Hyperparameters, original units.
    pub fn hyperparameters(&self) -> &ModelHyperparameters {
        &self.hyperparameters
    }
    /// The task similarity matrix `K_t` (`M × M`, row by row); for `pooled` all ones, for
    /// `independent` the identity.
    pub fn task_similarity(&self) -> Vec<Vec<f64>> {
        todo!()
    }
    /// Task features per task (feature-based similarities only).
    pub fn task_features(&self) -> Option<Vec<Vec<f64>>> {
        todo!()
    }
    /// `log p(y | X)` of the raw outputs.
    pub fn log_marginal_likelihood(&self) -> Result<f64, GpError> {
        todo!()
    }
    /// Factor the covariance: the ready-to-predict posterior.
    pub fn posterior(&self) -> Result<Posterior, GpError> {
        todo!()
    }
}

/// Fits `spec` to `data`. `progress` is called at least once per L-BFGS iteration; `cancel` is
/// polled between iterations and ends the fit with [`GpError::Cancelled`].
pub fn fit(
    _data: TrainingData,
    _spec: &ModelSpec,
    _progress: &mut dyn FnMut(&Progress),
    _cancel: &AtomicBool,
) -> Result<Fit, GpError> {
    todo!()
}
