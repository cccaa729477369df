//! Named hyperparameters <-> the optimizer's flat vector `θ` (log space for positive values),
//! with bounds, and fixed-or-free per parameter. (Owner: objective work.)

use crate::{GpError, Hyperparameters, ModelSpec, TrainingData};

/// The layout of `θ` for one GP of a given spec on given (normalized) data.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    _todo: (),
}

impl Layout {
    /// The layout for `spec` on `data` (one GP: for `independent`, call it per task's data).
    pub fn new(_spec: &ModelSpec, _data: &TrainingData) -> Result<Self, GpError> {
        todo!()
    }
    /// Number of free entries of `θ`.
    pub fn len(&self) -> usize {
        todo!()
    }
    /// Whether `θ` is empty (everything fixed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// A name per entry of `θ`, e.g. `log_lengthscale[0]`, `task_feature[2][1]`.
    pub fn names(&self) -> Vec<String> {
        todo!()
    }
    /// `(lower, upper)` per entry of `θ`.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        todo!()
    }
    /// `θ` of the given hyperparameters (clamped into the bounds).
    pub fn to_theta(&self, _h: &Hyperparameters) -> Result<Vec<f64>, GpError> {
        todo!()
    }
    /// The hyperparameters at `θ` (fixed parameters filled in).
    pub fn from_theta(&self, _theta: &[f64]) -> Hyperparameters {
        todo!()
    }
    /// Sensible defaults for normalized data (the first restart's start when none is given).
    pub fn default_hyperparameters(&self) -> Hyperparameters {
        todo!()
    }
}
