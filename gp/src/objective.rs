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

use faer::{Mat, Par};

use crate::covariance::{assemble_lower, factor_in_place, parallelism, task_matrix};
use crate::kernel::data::{
    balanced_split, gram_lower_into, lengthscale_weight, scale_inputs, sq_dist,
};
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

/// The `n × n` buffers of an evaluation, kept from one evaluation to the next: allocating them
/// anew costs a page fault per 4 KiB touched (a sizeable part of a cross-validation evaluation
/// at n = 1296). Make one per fit and pass it to every [`evaluate_in`].
#[derive(Debug)]
pub struct Workspace {
    /// `K_x`, lower triangle.
    kx: Mat<f64>,
    /// `K`, then its factor, then `G` (marginal likelihood) or `K⁻¹` and `Q diag(d)` (CV).
    k: Mat<f64>,
    /// `L⁻¹`, then `Q` (CV).
    scratch: Mat<f64>,
    /// `G` (CV).
    g: Mat<f64>,
}

impl Default for Workspace {
    fn default() -> Self {
        let empty = || Mat::zeros(0, 0);
        Self {
            kx: empty(),
            k: empty(),
            scratch: empty(),
            g: empty(),
        }
    }
}

impl Workspace {
    /// Sizes every buffer to `n × n` (contents are whatever they were).
    fn ensure(&mut self, n: usize, cross_validation: bool) {
        let fit = |m: &mut Mat<f64>| {
            if m.nrows() != n || m.ncols() != n {
                *m = Mat::zeros(n, n);
            }
        };
        fit(&mut self.kx);
        fit(&mut self.k);
        fit(&mut self.scratch);
        if cross_validation {
            fit(&mut self.g);
        }
    }
}

/// Evaluates `spec.objective` at `θ` on `data` (normalized units). `folds` is the fold index per row
/// (cross-validation only; `None` assigns them with [`folds::assign`] from `spec.options.seed`).
/// Allocates its buffers: repeated evaluations should use [`evaluate_in`].
pub fn evaluate(
    spec: &ModelSpec,
    layout: &Layout,
    data: &TrainingData,
    folds: Option<&[usize]>,
    theta: &[f64],
    with_gradient: bool,
) -> Result<Evaluation, GpError> {
    let mut workspace = Workspace::default();
    evaluate_in(
        &mut workspace,
        spec,
        layout,
        data,
        folds,
        theta,
        with_gradient,
    )
}

/// [`evaluate`] with the `n × n` buffers of `workspace` (sized on first use).
pub fn evaluate_in(
    workspace: &mut Workspace,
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

    let (order, blocks) = match spec.objective {
        Objective::MarginalLikelihood => ((0..n).collect(), Vec::new()),
        Objective::CrossValidation { folds: j } => match folds {
            Some(f) if f.len() != n => return Err(mismatch("folds", n, f.len())),
            Some(f) => fold_blocks(f),
            None => fold_blocks(&folds::assign(
                data.tasks(),
                data.task_count(),
                j,
                spec.options.seed,
            )),
        },
    };
    let dim = data.dim();
    let x: Vec<f64> = order
        .iter()
        .flat_map(|&i| data.input(i).iter().copied())
        .collect();
    let tasks: Vec<usize> = order.iter().map(|&i| data.tasks()[i]).collect();
    let y: Vec<f64> = order.iter().map(|&i| data.outputs()[i]).collect();

    let s = scale_inputs(layout.kernel, &values.lengthscales, &x, dim);
    let par = parallelism(n);
    let cross_validation = matches!(spec.objective, Objective::CrossValidation { .. });
    workspace.ensure(n, cross_validation);
    let Workspace {
        kx,
        k,
        scratch,
        g: g_cv,
    } = workspace;
    gram_lower_into(kx, layout.kernel, &s, dim, threads(par));
    let kx = &*kx;
    let row_noise: Vec<f64> = tasks.iter().map(|&t| values.task_noise[t]).collect();
    let sf2 = values.signal_variance;
    assemble_lower(k, kx, &tasks, &kt, sf2, &row_noise);
    let jitter = factor_in_place(k, par, &mut |k| {
        assemble_lower(k, kx, &tasks, &kt, sf2, &row_noise)
    })?;
    let (value, g) = match spec.objective {
        Objective::MarginalLikelihood => {
            let (value, written) = mll::evaluate(k, scratch, &y, with_gradient, par);
            (value, written.then_some(&*k))
        }
        Objective::CrossValidation { .. } => {
            let (value, written) = cv::evaluate(k, scratch, g_cv, &y, &blocks, with_gradient, par)?;
            (value, written.then_some(&*g_cv))
        }
    };
    if !value.is_finite() {
        return Err(GpError::NotPositiveDefinite { jitter });
    }
    let gradient: Vec<f64> = match g {
        None => Vec::new(),
        Some(g) => {
            let inputs = Inputs {
                g,
                kx,
                s: &s,
                dim,
                tasks: &tasks,
                kt: &kt,
                signal_variance: sf2,
                kernel: layout.kernel,
            };
            let c = contract(&inputs, threads(par));
            full_gradient(layout, &values, data, &kt, &c)?
        }
    };
    if gradient.iter().any(|g| !g.is_finite()) {
        return Err(GpError::NotPositiveDefinite { jitter });
    }
    Ok(Evaluation {
        value,
        gradient,
        jitter,
    })
}

/// Cross-validation sorts the rows by fold so each fold is one contiguous block: the row order
/// and the block of each fold.
fn fold_blocks(fold: &[usize]) -> (Vec<usize>, Vec<std::ops::Range<usize>>) {
    let count = fold.iter().max().map_or(0, |m| m + 1);
    let mut order: Vec<usize> = (0..fold.len()).collect();
    order.sort_by_key(|&i| fold[i]);
    let mut sizes = vec![0; count];
    for &f in fold {
        sizes[f] += 1;
    }
    let mut start = 0;
    let blocks = sizes
        .into_iter()
        .map(|len| {
            start += len;
            start - len..start
        })
        .collect();
    (order, blocks)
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

/// What [`contract`] reads.
struct Inputs<'a> {
    g: &'a Mat<f64>,
    kx: &'a Mat<f64>,
    s: &'a [f64],
    dim: usize,
    tasks: &'a [usize],
    kt: &'a Mat<f64>,
    signal_variance: f64,
    kernel: DataKernel,
}

/// All contractions, on one or two threads (columns split where the lower triangle halves).
fn contract(x: &Inputs<'_>, threads: usize) -> Contraction {
    let n = x.tasks.len();
    let mut c = if threads < 2 || n < 64 {
        contract_columns(x, 0..n)
    } else {
        let split = balanced_split(n);
        let (mut a, b) = std::thread::scope(|scope| {
            let left = scope.spawn(|| contract_columns(x, 0..split));
            let right = contract_columns(x, split..n);
            (left.join().expect("contraction thread"), right)
        });
        a.signal += b.signal;
        a.lengthscale
            .iter_mut()
            .zip(&b.lengthscale)
            .for_each(|(p, q)| *p += q);
        a.diagonal
            .iter_mut()
            .zip(&b.diagonal)
            .for_each(|(p, q)| *p += q);
        a.gt += &b.gt;
        a
    };
    // The accumulated `T[t_i, t_j]` (i ≥ j) becomes the symmetric G_t = (T + Tᵀ)/2.
    let m = c.gt.nrows();
    c.gt = Mat::from_fn(m, m, |p, q| 0.5 * (c.gt[(p, q)] + c.gt[(q, p)]));
    c
}

/// The contractions over columns `cols` of the lower triangle.
fn contract_columns(x: &Inputs<'_>, cols: std::ops::Range<usize>) -> Contraction {
    let (n, m, dim) = (x.tasks.len(), x.kt.nrows(), x.dim);
    let sf2 = x.signal_variance;
    let mut t_acc = Mat::<f64>::zeros(m, m);
    let mut signal = 0.0;
    let mut ls = vec![0.0; dim];
    let mut diagonal = vec![0.0; m];
    for j in cols {
        let (gcol, kcol) = (x.g.col_as_slice(j), x.kx.col_as_slice(j));
        let sj = &x.s[j * dim..(j + 1) * dim];
        let tj = x.tasks[j];
        diagonal[tj] += gcol[j];
        let ktcol = x.kt.col_as_slice(tj);
        for i in j..n {
            // Off-diagonal entries stand for both (i,j) and (j,i).
            let gij = if i == j { gcol[i] } else { 2.0 * gcol[i] };
            let ti = x.tasks[i];
            let gk = gij * sf2 * kcol[i];
            t_acc[(ti, tj)] += gk;
            let ktij = ktcol[ti];
            signal += gk * ktij;
            if i != j {
                let si = &x.s[i * dim..(i + 1) * dim];
                let w = match x.kernel {
                    DataKernel::Matern52 => lengthscale_weight(x.kernel, sq_dist(si, sj), kcol[i]),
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
    Contraction {
        signal,
        lengthscale: ls,
        diagonal,
        gt: t_acc,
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

/// Threads for the `O(n²)` passes: as many as faer gets for the `n³` ones.
fn threads(par: Par) -> usize {
    match par {
        Par::Seq => 1,
        Par::Rayon(t) => t.get(),
    }
}
