//! The objectives (marginal likelihood, closed-form block cross-validation; docs/design.md §1.4)
//! with analytic gradients through the adjoint `G = ∂L/∂K` (docs/design.md §1.5).
//!
//! One evaluation: build `K_x` (unit variance, kept for the contractions) and `K`, factor once
//! (jitter ladder), get the value and the lower triangle of `G` from [`mll`] or [`cv`], then one
//! `O(n²)` pass over `G` ([`gradient`]) gives the data-kernel and noise gradients and the
//! task-level `G_t`, which each task kernel reduces to its own gradient.

mod cv;
mod gradient;
mod mll;

use faer::Mat;

use crate::covariance::{assemble_lower, factor_in_place, task_matrix};
use crate::error::GpError;
use crate::folds;
use crate::kernel::input::{gram_lower_into, scale_inputs};
use crate::layout::Layout;
use crate::parallelism::Parallelism;
use crate::spec::{ModelSpec, Objective};
use crate::training_data::{TrainingData, check_finite};

use gradient::{Inputs, contract, full_gradient, threads};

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

/// What an evaluation computes with: the threads its caller allows it, and the `n × n` buffers,
/// kept from one evaluation to the next (allocating them anew costs a page fault per 4 KiB
/// touched, a sizeable part of a cross-validation evaluation at large `n`). Make one per fit and
/// pass it to every [`evaluate_in`].
#[derive(Debug)]
pub struct Workspace {
    parallelism: Parallelism,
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
        Self::new(Parallelism::SEQUENTIAL)
    }
}

impl Workspace {
    /// Empty buffers, and `parallelism` for the evaluations.
    pub fn new(parallelism: Parallelism) -> Self {
        let empty = || Mat::zeros(0, 0);
        Self {
            parallelism,
            kx: empty(),
            k: empty(),
            scratch: empty(),
            g: empty(),
        }
    }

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

#[cfg(feature = "testkit")]
/// Evaluates `spec.objective` at `θ` on `data` (normalized units). `folds` is the fold index per row
/// (cross-validation only; `None` assigns them with [`folds::assign`] from `spec.options.seed`).
/// Allocates its buffers and runs on the calling thread: repeated evaluations should use
/// [`evaluate_in`].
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

/// [`evaluate`] with the `n × n` buffers (sized on first use) and the parallelism of `workspace`.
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
    check_finite("theta", theta)?;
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
    let par = workspace.parallelism.for_rows(n);
    let cross_validation = matches!(spec.objective, Objective::CrossValidation { .. });
    workspace.ensure(n, cross_validation);
    let Workspace {
        kx,
        k,
        scratch,
        g: g_cv,
        ..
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
