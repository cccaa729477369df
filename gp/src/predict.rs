//! The factored posterior: prediction for known tasks and for unseen tasks by their attributes.
//! (Owner: model work.)

use crate::{FittedModel, GpError};

/// What to return besides mean and variances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PredictOptions {
    /// Also the full latent covariance of the points.
    pub full_covariance: bool,
}

/// Predictions at `p` points, original units.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Predictive mean.
    pub mean: Vec<f64>,
    /// Latent variance (≥ 0).
    pub latent_variance: Vec<f64>,
    /// Latent variance plus the task's noise variance.
    pub noisy_variance: Vec<f64>,
    /// Full latent covariance, row-major `p × p`, when asked for.
    pub covariance: Option<Vec<f64>>,
}

/// A fitted model with its covariance factored: cheap to predict from, cheap to extend.
/// `Send + Sync`, so a service can share it behind an `Arc`.
#[derive(Debug, Clone)]
pub struct Posterior {
    model: FittedModel,
}

impl Posterior {
    /// The model description.
    pub fn model(&self) -> &FittedModel {
        &self.model
    }
    /// Predicts task `task` (index into the model's task names) at row-major `inputs`.
    pub fn predict(
        &self,
        _task: usize,
        _inputs: &[f64],
        _options: PredictOptions,
    ) -> Result<Prediction, GpError> {
        todo!()
    }
    /// Predicts an unseen task given its attributes (`descriptors` only).
    pub fn predict_attributes(
        &self,
        _attributes: &[f64],
        _inputs: &[f64],
        _options: PredictOptions,
    ) -> Result<Prediction, GpError> {
        todo!()
    }
    /// Bytes held (for a bounded cache).
    pub fn memory_bytes(&self) -> usize {
        todo!()
    }
}
