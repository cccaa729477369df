//! Fixtures for the model tests: synthetic multi-task data and a naive dense GP built straight
//! from DESIGN §1's formulas with an explicit (LU) inverse, independent of the crate's factored
//! path.
#![allow(dead_code, clippy::needless_range_loop)]

pub mod adapt;

use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use mtgp_gp::spec::{DataKernel, ModelKind, ModelSpec, NoiseModel, Objective, TaskSimilarity};
use mtgp_gp::{FitOptions, Hyperparameters, TrainingData};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// `tasks × rows` rows in `dim` inputs on [0, 3]; related sine-shaped tasks with a little noise,
/// offset from zero so normalization matters, and one attribute per task.
pub fn data(tasks: usize, rows: usize, dim: usize, seed: u64) -> TrainingData {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for task in 0..tasks {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| rng.random_range(0.0..3.0)).collect();
            let v = 5.0
                + 2.0 * (1.3 * p[0] + 0.4 * task as f64).sin()
                + 0.5 * p.iter().skip(1).sum::<f64>()
                + 0.05 * rng.random_range(-1.0..1.0);
            x.extend(p);
            t.push(task);
            y.push(v);
        }
    }
    let names = (0..tasks).map(|i| format!("load{i}")).collect();
    let attrs = (0..tasks).map(|i| vec![100.0 * i as f64]).collect();
    TrainingData::new(x, dim, t, y, names, attrs).unwrap()
}

/// A marginal-likelihood spec of `kind` with `features` (dim 2), shared noise.
pub fn spec(kind: ModelKind, normalize: bool) -> ModelSpec {
    ModelSpec {
        kind,
        kernel: DataKernel::SeArd,
        task_similarity: TaskSimilarity::Features { dim: 2 },
        noise: NoiseModel::Shared,
        objective: Objective::MarginalLikelihood,
        options: FitOptions {
            restarts: 2,
            seed: 3,
            max_iterations: 60,
            normalize,
            ..FitOptions::default()
        },
    }
}

/// Hyperparameters in original units for `m` tasks in `dim` inputs.
pub fn hyper(m: usize, dim: usize) -> Hyperparameters {
    Hyperparameters {
        signal_variance: 1.7,
        lengthscales: (0..dim).map(|d| 0.8 + 0.3 * d as f64).collect(),
        noise_variance: 0.02,
        task_features: Some(
            (0..m)
                .map(|p| vec![0.5 * p as f64, 0.3 * (p as f64).sin()])
                .collect(),
        ),
        ..Hyperparameters::default()
    }
}

/// `σ_f² exp(-½ Σ_d (a_d − b_d)²/l_d²)`.
pub fn se_ard(h: &Hyperparameters, a: &[f64], b: &[f64]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .zip(&h.lengthscales)
        .map(|((p, q), l)| ((p - q) / l).powi(2))
        .sum();
    h.signal_variance * (-0.5 * s).exp()
}

/// `exp(-½‖φ_p − φ_q‖²)`, or 1 without features (pooled).
pub fn task_kernel(h: &Hyperparameters, p: usize, q: usize) -> f64 {
    match &h.task_features {
        Some(f) => {
            let d: f64 = f[p].iter().zip(&f[q]).map(|(a, b)| (a - b).powi(2)).sum();
            (-0.5 * d).exp()
        }
        None => 1.0,
    }
}

/// Dense MTGP in original units with prior mean `mean` (DESIGN §1 "Prediction for task l").
pub struct Dense {
    pub x: Vec<Vec<f64>>,
    pub t: Vec<usize>,
    pub y: Vec<f64>,
    pub h: Hyperparameters,
    pub mean: f64,
    pub k_inv: Mat<f64>,
}

impl Dense {
    pub fn new(data: &TrainingData, h: &Hyperparameters, mean: f64) -> Self {
        let n = data.len();
        let x: Vec<Vec<f64>> = (0..n).map(|i| data.input(i).to_vec()).collect();
        let t = data.tasks().to_vec();
        let k = Mat::from_fn(n, n, |i, j| {
            task_kernel(h, t[i], t[j]) * se_ard(h, &x[i], &x[j])
                + if i == j { h.noise_variance } else { 0.0 }
        });
        let k_inv = k.partial_piv_lu().inverse();
        Self {
            x,
            t,
            y: data.outputs().to_vec(),
            h: h.clone(),
            mean,
            k_inv,
        }
    }

    /// `k*` of task `l` at `p`.
    fn k_star(&self, l: usize, p: &[f64]) -> Vec<f64> {
        (0..self.x.len())
            .map(|i| task_kernel(&self.h, l, self.t[i]) * se_ard(&self.h, p, &self.x[i]))
            .collect()
    }

    /// Mean, latent variance and latent covariance of task `l` at points `ps`.
    pub fn predict(&self, l: usize, ps: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>, Mat<f64>) {
        let n = self.x.len();
        let ks: Vec<Vec<f64>> = ps.iter().map(|p| self.k_star(l, p)).collect();
        let r: Vec<f64> = self.y.iter().map(|y| y - self.mean).collect();
        let quad = |a: &[f64], b: &[f64]| -> f64 {
            let mut s = 0.0;
            for i in 0..n {
                for j in 0..n {
                    s += a[i] * self.k_inv[(i, j)] * b[j];
                }
            }
            s
        };
        let mean = ks.iter().map(|k| self.mean + quad(k, &r)).collect();
        let cov = Mat::from_fn(ps.len(), ps.len(), |a, b| {
            task_kernel(&self.h, l, l) * se_ard(&self.h, &ps[a], &ps[b]) - quad(&ks[a], &ks[b])
        });
        let var = (0..ps.len()).map(|a| cov[(a, a)]).collect();
        (mean, var, cov)
    }

    /// `log N(y; mean·1, K)`.
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.x.len();
        let r: Vec<f64> = self.y.iter().map(|y| y - self.mean).collect();
        let mut quad = 0.0;
        for i in 0..n {
            for j in 0..n {
                quad += r[i] * self.k_inv[(i, j)] * r[j];
            }
        }
        // log|K| = −log|K⁻¹|, from the LU of the inverse's determinant.
        let log_det = -self.k_inv.determinant().ln();
        -0.5 * quad - 0.5 * log_det - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln()
    }
}

/// Row-major points → rows.
pub fn rows(x: &[f64], dim: usize) -> Vec<Vec<f64>> {
    x.chunks(dim).map(<[f64]>::to_vec).collect()
}

/// Largest absolute difference.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}
