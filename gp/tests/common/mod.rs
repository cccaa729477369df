//! Shared fixtures: small well-conditioned multi-task problems and central finite differences.
#![allow(dead_code)]

use mtgp_gp::params::Layout;
use mtgp_gp::spec::{
    DataKernel, FreeFormParametrization, ModelKind, ModelSpec, NoiseModel, Objective,
    TaskSimilarity,
};
use mtgp_gp::{TrainingData, objective};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// `tasks` tasks with `rows` rows each in `dim` inputs on [0, 2], smooth related outputs with a
/// little noise, and one attribute per task (for `descriptors`).
pub fn problem(tasks: usize, rows: usize, dim: usize, seed: u64) -> TrainingData {
    let mut rng = StdRng::seed_from_u64(seed);
    let n = tasks * rows;
    let mut x = Vec::with_capacity(n * dim);
    let mut t = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for task in 0..tasks {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| rng.random_range(0.0..2.0)).collect();
            let shift = 0.3 * task as f64;
            let v = (1.5 * p[0] + shift).sin()
                + 0.3 * p.iter().sum::<f64>()
                + 0.05 * rng.random_range(-1.0..1.0);
            x.extend(p);
            t.push(task);
            y.push(v);
        }
    }
    let names = (0..tasks).map(|i| format!("task{i}")).collect();
    let attrs = (0..tasks).map(|i| vec![100.0 * i as f64 + 20.0]).collect();
    TrainingData::new(x, dim, t, y, names, attrs).expect("valid data")
}

/// Every task similarity of the battery for `m` tasks.
pub fn similarities(m: usize) -> Vec<(&'static str, ModelKind, TaskSimilarity)> {
    let fixed: Vec<Vec<f64>> = (0..m)
        .map(|p| vec![0.4 * p as f64, -0.2 * p as f64])
        .collect();
    vec![
        (
            "features",
            ModelKind::Multitask,
            TaskSimilarity::Features { dim: 2 },
        ),
        (
            "cholesky_full",
            ModelKind::Multitask,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::Cholesky { rank: None },
            },
        ),
        (
            "cholesky_rank1",
            ModelKind::Multitask,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::Cholesky { rank: Some(1) },
            },
        ),
        (
            "nearest_spd",
            ModelKind::Multitask,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::NearestSpd,
            },
        ),
        (
            "descriptors",
            ModelKind::Multitask,
            TaskSimilarity::Descriptors { extra_features: 0 },
        ),
        (
            "descriptors_extra",
            ModelKind::Multitask,
            TaskSimilarity::Descriptors { extra_features: 1 },
        ),
        (
            "fixed_features",
            ModelKind::Multitask,
            TaskSimilarity::FixedFeatures { features: fixed },
        ),
        (
            "pooled",
            ModelKind::Pooled,
            TaskSimilarity::Features { dim: 2 },
        ),
    ]
}

pub const KERNELS: [DataKernel; 3] = [DataKernel::Se, DataKernel::SeArd, DataKernel::Matern52];
pub const NOISES: [NoiseModel; 2] = [NoiseModel::Shared, NoiseModel::PerTask];
pub const OBJECTIVES: [Objective; 2] = [
    Objective::MarginalLikelihood,
    Objective::CrossValidation { folds: 3 },
];

pub fn spec(
    kind: ModelKind,
    kernel: DataKernel,
    similarity: TaskSimilarity,
    noise: NoiseModel,
    objective: Objective,
) -> ModelSpec {
    ModelSpec {
        kind,
        kernel,
        task_similarity: similarity,
        noise,
        objective,
        ..ModelSpec::default()
    }
}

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

/// Central finite differences of the objective at `theta`.
pub fn finite_differences(
    spec: &ModelSpec,
    layout: &Layout,
    data: &TrainingData,
    folds: Option<&[usize]>,
    theta: &[f64],
) -> Vec<f64> {
    let h = 1e-5;
    (0..theta.len())
        .map(|j| {
            let mut p = theta.to_vec();
            p[j] += h;
            let up = objective::evaluate(spec, layout, data, folds, &p, false)
                .unwrap()
                .value;
            p[j] -= 2.0 * h;
            let down = objective::evaluate(spec, layout, data, folds, &p, false)
                .unwrap()
                .value;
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
