//! The objectives (marginal likelihood, closed-form block cross-validation) with analytic
//! gradients through the adjoint `G = ∂L/∂K`. (Owner: objective work.)

use crate::{GpError, ModelSpec, TrainingData, params::Layout};

/// Value (to be maximized) and gradient with respect to `θ`.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The objective at `θ`.
    pub value: f64,
    /// `∂value/∂θ` (empty when not requested).
    pub gradient: Vec<f64>,
    /// The jitter the factorization needed.
    pub jitter: f64,
}

/// Evaluates `spec.objective` at `θ` on `data` (normalized units). `folds` is the fold index per row
/// (cross-validation only).
pub fn evaluate(
    _spec: &ModelSpec,
    _layout: &Layout,
    _data: &TrainingData,
    _folds: Option<&[usize]>,
    _theta: &[f64],
    _with_gradient: bool,
) -> Result<Evaluation, GpError> {
    todo!()
}
