//! A start for learned task features from a cheap estimate of how alike the tasks are
//! (docs/design.md §1.6, "Restarts"): every task's outputs smoothed onto common reference inputs,
//! their correlations `ρ_pq`, and the features whose kernel `exp(−½‖φ_p − φ_q‖²)` is those
//! correlations as nearly as `D_φ` dimensions allow (classical multidimensional scaling of the
//! squared distances `−2 log ρ_pq`).
//!
//! The smoother is Nadaraya–Watson with a Gaussian weight at the start's length scales, on at
//! most [`REFERENCE_ROWS`] of the rows as reference inputs; it costs `O(n · REFERENCE_ROWS · D)`,
//! nothing beside one evaluation of an objective.

use faer::{Mat, Side};

use crate::hyperparameters::Hyperparameters;
use crate::kernel::input::{scale_inputs, sq_dist};
use crate::spec::DataKernel;
use crate::training_data::TrainingData;

/// Reference inputs at most (every `⌈n / REFERENCE_ROWS⌉`-th row).
const REFERENCE_ROWS: usize = 200;
/// Correlations are clamped into `[RHO_MIN, RHO_MAX]` before their distances are taken: a
/// correlation of 1 would put two tasks at one point (a saddle of every objective), and one at or
/// below 0 at infinity.
const RHO_MIN: f64 = 1e-3;
const RHO_MAX: f64 = 1.0 - 1e-6;

/// `start` with task features of dimension `dim` placed by the tasks' output correlations, when
/// every task has rows and the smoothed outputs vary; `data` in normalized units.
pub(super) fn features_start(
    data: &TrainingData,
    kernel: DataKernel,
    start: &Hyperparameters,
    dim: usize,
) -> Option<Hyperparameters> {
    let m = data.task_count();
    let rows = data.rows_per_task();
    if m < 2 || rows.contains(&0) {
        return None;
    }
    let d = data.dim();
    let s = scale_inputs(kernel, &start.lengthscales, data.inputs(), d);
    let step = data.len().div_ceil(REFERENCE_ROWS);
    let reference: Vec<usize> = (0..data.len()).step_by(step).collect();
    // Smoothed outputs of every task at every reference input.
    let mut smoothed = vec![vec![0.0; reference.len()]; m];
    for (r, &at) in reference.iter().enumerate() {
        let sr = &s[at * d..(at + 1) * d];
        let mut num = vec![0.0; m];
        let mut den = vec![0.0; m];
        for i in 0..data.len() {
            let w = (-0.5 * sq_dist(&s[i * d..(i + 1) * d], sr)).exp();
            let t = data.tasks()[i];
            num[t] += w * data.outputs()[i];
            den[t] += w;
        }
        for t in 0..m {
            smoothed[t][r] = if den[t] > 0.0 { num[t] / den[t] } else { 0.0 };
        }
    }
    let centred: Vec<Vec<f64>> = smoothed
        .iter()
        .map(|v| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            v.iter().map(|x| x - mean).collect()
        })
        .collect();
    let norms: Vec<f64> = centred
        .iter()
        .map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
        .collect();
    if norms.iter().any(|&n| !(n > 0.0 && n.is_finite())) {
        return None;
    }
    // Squared distances −2 log ρ, double-centred: B = −½ J D² J.
    let d2 = Mat::from_fn(m, m, |p, q| {
        if p == q {
            return 0.0;
        }
        let dot: f64 = centred[p].iter().zip(&centred[q]).map(|(a, b)| a * b).sum();
        let rho = (dot / (norms[p] * norms[q])).clamp(RHO_MIN, RHO_MAX);
        -2.0 * rho.ln()
    });
    let row_mean: Vec<f64> = (0..m)
        .map(|p| (0..m).map(|q| d2[(p, q)]).sum::<f64>() / m as f64)
        .collect();
    let all_mean = row_mean.iter().sum::<f64>() / m as f64;
    let b = Mat::from_fn(m, m, |p, q| {
        -0.5 * (d2[(p, q)] - row_mean[p] - row_mean[q] + all_mean)
    });
    let eig = b.self_adjoint_eigen(Side::Lower).ok()?;
    let (u, lambda) = (eig.U(), eig.S().column_vector());
    // Eigenvalues ascending: the largest `dim` last.
    let features: Vec<Vec<f64>> = (0..m)
        .map(|p| {
            (0..dim)
                .map(|k| {
                    let j = m.checked_sub(1 + k);
                    j.map_or(0.0, |j| u[(p, j)] * lambda[j].max(0.0).sqrt())
                })
                .collect()
        })
        .collect();
    if features.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    Some(Hyperparameters {
        task_features: Some(features),
        ..start.clone()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three tasks: two the same curve (a little noise apart), one its negative.
    fn three_tasks() -> TrainingData {
        let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for task in 0..3 {
            for i in 0..40 {
                let p = f64::from(i) * 0.1;
                let wiggle = 0.01 * f64::from((i * 7 + task) % 5);
                x.push(p);
                t.push(task as usize);
                y.push(if task == 2 {
                    -p.sin()
                } else {
                    p.sin() + wiggle
                });
            }
        }
        let names = (0..3).map(|i| format!("t{i}")).collect();
        TrainingData::new(x, 1, t, y, names, vec![]).unwrap()
    }

    #[test]
    fn alike_tasks_start_close_and_unlike_ones_far() {
        let data = three_tasks();
        let start = Hyperparameters {
            signal_variance: 1.0,
            lengthscales: vec![0.3],
            noise_variance: 0.01,
            ..Hyperparameters::default()
        };
        let h = features_start(&data, DataKernel::SeArd, &start, 2).unwrap();
        let f = h.task_features.unwrap();
        let dist = |p: usize, q: usize| -> f64 {
            f[p].iter()
                .zip(&f[q])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        assert!(dist(0, 1) < 0.3 * dist(0, 2), "{f:?}");
        assert!(dist(0, 1) > 0.0, "{f:?}");
        // The correlation of the first two is near 1: their kernel value is.
        assert!((-0.5 * dist(0, 1).powi(2)).exp() > 0.9);
        assert_eq!(h.lengthscales, start.lengthscales);
    }

    #[test]
    fn a_task_without_rows_or_constant_outputs_give_no_start() {
        let data = three_tasks();
        let start = Hyperparameters {
            lengthscales: vec![0.3],
            ..Hyperparameters::default()
        };
        let flat = TrainingData::new(
            data.inputs().to_vec(),
            1,
            data.tasks().to_vec(),
            vec![1.0; data.len()],
            data.task_names().to_vec(),
            vec![],
        )
        .unwrap();
        assert!(features_start(&flat, DataKernel::SeArd, &start, 2).is_none());
        let mut names = data.task_names().to_vec();
        names.push("empty".into());
        let missing = TrainingData::new(
            data.inputs().to_vec(),
            1,
            data.tasks().to_vec(),
            data.outputs().to_vec(),
            names,
            vec![],
        )
        .unwrap();
        assert!(features_start(&missing, DataKernel::SeArd, &start, 2).is_none());
    }
}
