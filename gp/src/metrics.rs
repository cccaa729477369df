//! Held-out metrics. (Owner: model work.)

use crate::Prediction;

/// Mean negative log predictive density of `y` under the noisy predictive variance.
pub fn nll(_prediction: &Prediction, _y: &[f64]) -> f64 {
    todo!()
}

/// Root mean squared error of the predictive mean.
pub fn rmse(_prediction: &Prediction, _y: &[f64]) -> f64 {
    todo!()
}
