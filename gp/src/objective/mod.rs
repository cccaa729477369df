//! The objectives (marginal likelihood, closed-form block cross-validation) with analytic
//! gradients through the adjoint `G = ∂L/∂K`. (Owner: objective work.)
//!
//! One evaluation: build `K_x` (unit variance, kept for the contractions) and `K`, factor once
//! (jitter ladder), get the value and the lower triangle of `G` from [`mll`] or [`cv`], then one
//! `O(n²)` pass over `G` gives `∂L/∂log σ_f² = ⟨G, K_f⟩`, `∂L/∂log l_d = ⟨G, K_f ⊙ w Δ_d²⟩`,
//! `∂L/∂log σ² = σ² Σ G_ii` and the task-level `G_t`; the task kernel reduces `G_t` (`M × M`) to
//! its own gradient (DESIGN §1 "Gradient recipe").

mod cv;
mod mll;

use faer::Mat;

use crate::covariance::{assemble_lower, factor_in_place, parallelism, task_matrix};
use crate::kernel::data::{gram_lower, lengthscale_weight, scale_inputs, sq_dist};
use crate::kernel::task;
use crate::params::{Role, Values};
use crate::spec::{DataKernel, Objective};
use crate::{GpError, ModelSpec, TrainingData, folds, params::Layout};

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
/// (cross-validation only; `None` assigns them with [`folds::assign`] from `spec.options.seed`).
pub fn evaluate(
    spec: &ModelSpec,
    layout: &Layout,
    data: &TrainingData,
    folds: Option<&[usize]>,
    theta: &[f64],
    with_gradient: bool,
) -> Result<Evaluation, GpError> {
    let mismatch = |what: &str, expected, got| GpError::DimensionMismatch {
        what: what.into(),
        expected,
        got,
    };
    if theta.len() != layout.len() {
        return Err(mismatch("theta", layout.len(), theta.len()));
    }
    crate::data::check_finite("theta", theta)?;
    if data.dim() != layout.dim || data.task_count() != layout.task_count {
        return Err(mismatch("data dimension", layout.dim, data.dim()));
    }
    let n = data.len();
    let values = layout.values(&layout.full(theta));
    let h = values.hyperparameters(layout);
    let kt = task_matrix(spec, data, &h);

    // Row order: cross-validation sorts rows by fold so each fold is one contiguous block.
    let (order, blocks) = match spec.objective {
        Objective::MarginalLikelihood => ((0..n).collect::<Vec<_>>(), Vec::new()),
        Objective::CrossValidation { folds: j } => {
            let assigned;
            let f = match folds {
                Some(f) => f,
                None => {
                    assigned = folds::assign(data.tasks(), data.task_count(), j, spec.options.seed);
                    &assigned
                }
            };
            if f.len() != n {
                return Err(mismatch("folds", n, f.len()));
            }
            let count = f.iter().max().map_or(0, |m| m + 1);
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by_key(|&i| f[i]);
            let mut blocks = Vec::with_capacity(count);
            let mut start = 0;
            for fold in 0..count {
                let len = f.iter().filter(|&&x| x == fold).count();
                blocks.push(start..start + len);
                start += len;
            }
            (order, blocks)
        }
    };
    let dim = data.dim();
    let x: Vec<f64> = order
        .iter()
        .flat_map(|&i| data.input(i).iter().copied())
        .collect();
    let tasks: Vec<usize> = order.iter().map(|&i| data.tasks()[i]).collect();
    let y: Vec<f64> = order.iter().map(|&i| data.outputs()[i]).collect();

    let s = scale_inputs(layout.kernel, &values.lengthscales, &x, dim);
    let kx = gram_lower(layout.kernel, &s, dim);
    let row_noise: Vec<f64> = tasks.iter().map(|&t| values.task_noise[t]).collect();
    let sf2 = values.signal_variance;
    let mut k = Mat::<f64>::zeros(n, n);
    assemble_lower(&mut k, &kx, &tasks, &kt, sf2, &row_noise);
    let par = parallelism(n);
    let jitter = factor_in_place(&mut k, par, &mut |k| {
        assemble_lower(k, &kx, &tasks, &kt, sf2, &row_noise)
    })?;
    let (value, g) = match spec.objective {
        Objective::MarginalLikelihood => mll::evaluate(&k, &y, with_gradient, par),
        Objective::CrossValidation { .. } => cv::evaluate(k, &y, &blocks, with_gradient, par)?,
    };
    if !value.is_finite() {
        return Err(GpError::NotPositiveDefinite { jitter });
    }
    let gradient = match g {
        None => Vec::new(),
        Some(g) => {
            let c = contract(&g, &kx, &s, dim, &tasks, &kt, &values, layout.kernel);
            full_gradient(layout, &values, data, &kt, &c)?
        }
    };
    Ok(Evaluation {
        value,
        gradient,
        jitter,
    })
}

/// The `O(n²)` contractions of `G` (lower triangle) with the derivatives of `K`.
struct Contraction {
    signal: f64,
    /// Per scaled input dimension `d`: `⟨G, K_f ⊙ w Δ_d²⟩`.
    lengthscale: Vec<f64>,
    /// Per task: `Σ_{t_i = t} G_ii`.
    diagonal: Vec<f64>,
    /// `G_t`, symmetric `M × M`.
    gt: Mat<f64>,
}

#[allow(clippy::too_many_arguments)]
fn contract(
    g: &Mat<f64>,
    kx: &Mat<f64>,
    s: &[f64],
    dim: usize,
    tasks: &[usize],
    kt: &Mat<f64>,
    values: &Values,
    kernel: DataKernel,
) -> Contraction {
    let (n, m) = (tasks.len(), kt.nrows());
    let sf2 = values.signal_variance;
    let mut t_acc = Mat::<f64>::zeros(m, m);
    let mut signal = 0.0;
    let mut ls = vec![0.0; dim];
    let mut diagonal = vec![0.0; m];
    for j in 0..n {
        let (gcol, kcol) = (g.col_as_slice(j), kx.col_as_slice(j));
        let sj = &s[j * dim..(j + 1) * dim];
        let tj = tasks[j];
        diagonal[tj] += gcol[j];
        for i in j..n {
            // Off-diagonal entries stand for both (i,j) and (j,i).
            let gij = if i == j { gcol[i] } else { 2.0 * gcol[i] };
            let ti = tasks[i];
            let gk = gij * sf2 * kcol[i];
            t_acc[(ti, tj)] += gk;
            let ktij = kt[(ti, tj)];
            signal += gk * ktij;
            if i != j {
                let si = &s[i * dim..(i + 1) * dim];
                let r2 = sq_dist(si, sj);
                let w = match kernel {
                    DataKernel::Matern52 => lengthscale_weight(kernel, r2, kcol[i]),
                    _ => kcol[i],
                };
                let gw = gij * sf2 * ktij * w;
                for d in 0..dim {
                    let delta = si[d] - sj[d];
                    ls[d] += gw * delta * delta;
                }
            }
        }
    }
    let gt = Mat::from_fn(m, m, |a, b| 0.5 * (t_acc[(a, b)] + t_acc[(b, a)]));
    Contraction {
        signal,
        lengthscale: ls,
        diagonal,
        gt,
    }
}

/// `∂L/∂θ` for every free entry.
fn full_gradient(
    layout: &Layout,
    values: &Values,
    data: &TrainingData,
    kt: &Mat<f64>,
    c: &Contraction,
) -> Result<Vec<f64>, GpError> {
    let task_part = task::gradient(layout, values, data.task_attributes(), kt, &c.gt)?;
    let borrowed: f64 = (0..layout.task_count)
        .filter(|&t| layout.borrows_shared_noise[t])
        .map(|t| c.diagonal[t])
        .sum();
    Ok(layout
        .entries
        .iter()
        .zip(task_part)
        .filter(|(e, _)| e.free)
        .map(|(e, tp)| match e.role {
            Role::Signal => c.signal,
            Role::Lengthscale(d) => match layout.kernel {
                DataKernel::Se => c.lengthscale.iter().sum(),
                _ => c.lengthscale[d],
            },
            Role::Noise => values.noise_variance * borrowed,
            Role::TaskNoise(t) => values.task_noise[t] * c.diagonal[t],
            _ => tp,
        })
        .collect())
}
