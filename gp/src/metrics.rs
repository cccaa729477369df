//! Held-out metrics (docs/design.md §1.9).

use crate::predict::Prediction;

/// Mean negative log predictive density of `y` under the noisy predictive variance:
/// `1/n Σ_i [½ log(2π σ_i²) + (y_i − μ_i)² / (2σ_i²)]`.
///
/// `prediction` must be of the same rows as `y` (a wrong length is a bug of the caller).
#[track_caller]
pub fn nll(prediction: &Prediction, y: &[f64]) -> f64 {
    assert_eq!(
        prediction.mean.len(),
        y.len(),
        "nll: one prediction per row"
    );
    let total: f64 = y
        .iter()
        .zip(&prediction.mean)
        .zip(&prediction.noisy_variance)
        .map(|((y, mu), var)| {
            0.5 * (2.0 * std::f64::consts::PI * var).ln() + (y - mu) * (y - mu) / (2.0 * var)
        })
        .sum();
    total / y.len() as f64
}

/// Root mean squared error of the predictive mean.
#[track_caller]
pub fn rmse(prediction: &Prediction, y: &[f64]) -> f64 {
    assert_eq!(
        prediction.mean.len(),
        y.len(),
        "rmse: one prediction per row"
    );
    let sum: f64 = y
        .iter()
        .zip(&prediction.mean)
        .map(|(y, mu)| (y - mu) * (y - mu))
        .sum();
    (sum / y.len() as f64).sqrt()
}
