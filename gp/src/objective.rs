//! The objectives (marginal likelihood, closed-form block cross-validation; docs/design.md §1.4)
//! with analytic gradients through the adjoint `G = ∂L/∂K` (docs/design.md §1.5).
//!
//! One evaluation: build `K_x` (unit variance, kept for the contractions) and `K`, factor once
//! (jitter ladder), get the value and the lower triangle of `G` from [`mll`] or [`cv`], then one
//! `O(n²)` pass over `G` ([`gradient`]) gives the data-kernel and noise gradients and the
//! task-level `G_t`, which each task kernel reduces to its own gradient.

mod cv;
mod gradient;
mod kronecker;
mod mll;

use faer::Mat;

use crate::covariance::{assemble_lower, factor_in_place, task_matrix};
use crate::error::GpError;
use crate::folds;
use crate::kernel::input::{gram_lower_into, scale_inputs};
pub use crate::kronecker::Structure;
use crate::kronecker::grid::{self, Grid};
use crate::layout::Layout;
use crate::parallelism::Parallelism;
use crate::spec::{DataKernel, ModelSpec, Objective};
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
    /// When a grid in the rows is used (docs/design.md §1.10).
    structure: Structure,
    /// The grid of the rows last evaluated, with those rows' inputs and tasks.
    grid: Option<GridCache>,
    /// Evaluations on each path so far.
    paths: PathCounts,
}

/// The grid found in a set of rows, kept with the rows it was found in.
#[derive(Debug)]
struct GridCache {
    inputs: Vec<f64>,
    tasks: Vec<usize>,
    grid: Option<Grid>,
}

/// How many evaluations of a [`Workspace`] took each path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PathCounts {
    /// On the grid's structure.
    pub kronecker: usize,
    /// Dense.
    pub dense: usize,
}

impl std::ops::Add for PathCounts {
    type Output = Self;
    fn add(self, other: Self) -> Self {
        Self {
            kronecker: self.kronecker + other.kronecker,
            dense: self.dense + other.dense,
        }
    }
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
            structure: Structure::WhenItPays,
            grid: None,
            paths: PathCounts::default(),
        }
    }

    /// This workspace with another rule for when a grid is used (the tests and benchmarks of the
    /// structured path).
    #[cfg_attr(not(feature = "testkit"), allow(dead_code))]
    pub fn with_structure(mut self, structure: Structure) -> Self {
        self.structure = structure;
        self
    }

    /// The threads its evaluations may use.
    pub(crate) fn parallelism(&self) -> Parallelism {
        self.parallelism
    }

    /// The evaluations on each path so far.
    pub fn paths(&self) -> PathCounts {
        self.paths
    }

    /// The grid of `data`'s rows when the rule says to use it (found once per set of rows).
    fn grid(&mut self, data: &TrainingData, kernel: DataKernel) -> Option<&Grid> {
        if self.structure == Structure::Never {
            return None;
        }
        let same = self.grid.as_ref().is_some_and(|c| {
            c.inputs.as_slice() == data.inputs() && c.tasks.as_slice() == data.tasks()
        });
        if !same {
            self.grid = Some(GridCache {
                inputs: data.inputs().to_vec(),
                tasks: data.tasks().to_vec(),
                grid: grid::find(data),
            });
        }
        let pays_only = self.structure == Structure::WhenItPays;
        self.grid
            .as_ref()
            .and_then(|c| c.grid.as_ref())
            .filter(|g| !pays_only || g.pays(kernel))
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

    if spec.objective == Objective::MarginalLikelihood
        && let Some(evaluation) = structured(workspace, layout, data, &values, &kt, with_gradient)?
    {
        workspace.paths.kronecker += 1;
        return Ok(evaluation);
    }
    workspace.paths.dense += 1;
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

/// The marginal likelihood on the grid's structure, when the rows hold a grid that pays and the
/// structure holds at these values (`None`: take the dense path).
fn structured(
    workspace: &mut Workspace,
    layout: &Layout,
    data: &TrainingData,
    values: &crate::layout::Values,
    kt: &Mat<f64>,
    with_gradient: bool,
) -> Result<Option<Evaluation>, GpError> {
    let par = workspace.parallelism.for_rows(data.len());
    let Some(grid) = workspace.grid(data, layout.kernel) else {
        return Ok(None);
    };
    let dim = data.dim();
    let x: Vec<f64> = grid
        .order
        .iter()
        .flat_map(|&i| data.input(i).iter().copied())
        .collect();
    let tasks: Vec<usize> = grid.order.iter().map(|&i| data.tasks()[i]).collect();
    let y: Vec<f64> = grid.order.iter().map(|&i| data.outputs()[i]).collect();
    let s = scale_inputs(layout.kernel, &values.lengthscales, &x, dim);
    let row_noise: Vec<f64> = tasks.iter().map(|&t| values.task_noise[t]).collect();
    let rows = crate::kronecker::blocks::Rows {
        grid,
        s: &s,
        dim,
        tasks: &tasks,
        row_noise: &row_noise,
        kt,
        signal_variance: values.signal_variance,
        kernel: layout.kernel,
    };
    let Some((value, contraction)) = kronecker::evaluate(&rows, &y, with_gradient, par) else {
        return Ok(None);
    };
    let gradient = match contraction {
        Some(c) => full_gradient(layout, values, data, kt, &c)?,
        None => Vec::new(),
    };
    if gradient.iter().any(|g| !g.is_finite()) {
        return Ok(None);
    }
    Ok(Some(Evaluation {
        value,
        gradient,
        jitter: 0.0,
    }))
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
