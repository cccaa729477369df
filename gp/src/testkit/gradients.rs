//! The battery's gradient checks: a point away from the defaults, central finite differences of
//! an objective, and their comparison with the analytic gradient.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::layout::Layout;
use crate::objective::{Workspace, evaluate_in};
use crate::parallelism::Parallelism;
use crate::spec::ModelSpec;
use crate::training_data::TrainingData;

/// A point away from the defaults (deterministic), inside the bounds.
pub fn test_theta(layout: &Layout, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let start = layout
        .to_theta(&layout.default_hyperparameters())
        .expect("defaults convert");
    start
        .iter()
        .zip(layout.names())
        .map(|(v, name)| {
            let step = if name.contains("noise") { 0.2 } else { 0.3 };
            v + step * rng.random_range(-1.0..1.0)
        })
        .collect()
}

/// Central finite differences of the objective at `theta`, its evaluations on `parallelism`'s
/// threads.
pub fn finite_differences(
    spec: &ModelSpec,
    layout: &Layout,
    data: &TrainingData,
    folds: Option<&[usize]>,
    theta: &[f64],
    parallelism: Parallelism,
) -> Vec<f64> {
    let h = 1e-5;
    (0..theta.len())
        .map(|j| {
            let mut p = theta.to_vec();
            p[j] += h;
            let value = |p: &[f64]| {
                evaluate_in(
                    &mut Workspace::new(parallelism),
                    spec,
                    layout,
                    data,
                    folds,
                    p,
                    false,
                )
                .unwrap()
                .value
            };
            let up = value(&p);
            p[j] -= 2.0 * h;
            let down = value(&p);
            (up - down) / (2.0 * h)
        })
        .collect()
}

/// Asserts `analytic ≈ numeric` to `rel` relative error (floor 1e-2 on the magnitude).
pub fn assert_gradient(label: &str, names: &[String], analytic: &[f64], numeric: &[f64], rel: f64) {
    assert_eq!(analytic.len(), numeric.len(), "{label}: gradient length");
    for (j, (a, n)) in analytic.iter().zip(numeric).enumerate() {
        let err = (a - n).abs() / n.abs().max(1e-2);
        assert!(
            err <= rel,
            "{label}: ∂/∂{} analytic {a:.10e} vs numeric {n:.10e} (rel err {err:.2e})",
            names[j]
        );
    }
}
