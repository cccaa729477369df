//! `K = K_t[t,t] ⊙ K_x(X,X) + noise`, cross-covariances for prediction, and Cholesky with a jitter
//! ladder. (Owner: objective work.)

use faer::Mat;

use crate::{GpError, Hyperparameters, ModelSpec, TrainingData};

/// The lower Cholesky factor of a covariance and the jitter that was needed (0 if none).
#[derive(Debug, Clone)]
pub struct Factor {
    /// Lower triangular `L` with `L Lᵀ = K + jitter·I`.
    pub l: Mat<f64>,
    /// The jitter added to the diagonal.
    pub jitter: f64,
}

/// The task covariance `K_t` (`M × M`) of `h`.
pub fn task_matrix(_spec: &ModelSpec, _data: &TrainingData, _h: &Hyperparameters) -> Mat<f64> {
    todo!()
}

/// The `n × n` training covariance including noise.
pub fn train_covariance(_spec: &ModelSpec, _data: &TrainingData, _h: &Hyperparameters) -> Mat<f64> {
    todo!()
}

/// Data-kernel cross covariance `σ_f² k_x(a_i, b_j)` of row-major point sets `a` (`p × D`) and `b`.
pub fn data_cross(
    _spec: &ModelSpec,
    _h: &Hyperparameters,
    _a: &[f64],
    _b: &[f64],
    _dim: usize,
) -> Mat<f64> {
    todo!()
}

/// Cholesky of `k` with the jitter ladder (1e-10·mean diag, ×10 up to 1e-2·mean diag).
pub fn factor(_k: &Mat<f64>) -> Result<Factor, GpError> {
    todo!()
}
