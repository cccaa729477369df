//! A naive dense MTGP straight from the formulas of docs/design.md §1.2–1.3 with an explicit (LU)
//! inverse, independent of the crate's factored path, and comparisons of results.
#![allow(clippy::needless_range_loop)]

use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;

use crate::hyperparameters::Hyperparameters;
use crate::training_data::TrainingData;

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

/// Dense MTGP in original units with prior mean `mean` (docs/design.md §1.3).
pub struct Dense {
    /// Inputs per row.
    pub x: Vec<Vec<f64>>,
    /// Task per row.
    pub t: Vec<usize>,
    /// Output per row.
    pub y: Vec<f64>,
    /// Hyperparameters in original units.
    pub h: Hyperparameters,
    /// The prior mean.
    pub mean: f64,
    /// `K⁻¹`, by LU.
    pub k_inv: Mat<f64>,
}

impl Dense {
    /// The GP of `data` at `h` (shared noise, `se_ard` with the features kernel).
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
