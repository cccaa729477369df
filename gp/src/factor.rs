//! One GP in normalized units with its training covariance factored (docs/design.md §1.2):
//! `L Lᵀ = K + jitter·I`, `α = K⁻¹ y`, the task matrix `K_t` and the per-task noise; the
//! prediction of docs/design.md §1.3 against it and its log marginal likelihood.
//!
//! * [`lower`]: `L`, dense, or a parent's factor bordered by a child's new rows, or the factor of
//!   a grid's block in its eigenbasis bordered by the rows off the grid (docs/design.md §1.10);
//! * [`inverse`]: the kept `L⁻¹` of predictions of a few points, and its pending extension;
//! * [`extend`]: the factor extended by new rows without refactoring.

mod candidates;
mod extend;
mod grid_cross;
mod inverse;
mod lower;
mod task_terms;

use std::sync::{Arc, OnceLock};

use faer::{Mat, Par};

use crate::covariance;
use crate::error::GpError;
use crate::hyperparameters::Hyperparameters;
use crate::kernel::input::{correlations_in_place, scale_inputs, sq_dist};
use crate::kronecker::Structure;
use crate::kronecker::blocks::Rows;
use crate::kronecker::grid::{self, Grid};
use crate::parallelism::{InverseSplit, Parallelism};
use crate::spec::{ModelKind, ModelSpec, TaskSimilarity};
use crate::training_data::TrainingData;

pub(crate) use extend::Border;
use inverse::{BLOCK_ROWS, InverseFactor, PendingExtension};
use lower::LowerFactor;
pub(crate) use task_terms::TaskTerms;

/// Up to this many points a prediction multiplies by the kept `L⁻¹` (see
/// [`FactoredGp::solve_lower`]).
const INVERSE_MAX_POINTS: usize = 32;

/// Multiply-adds one kernel value is counted as beyond its squared distance (the exponential's
/// polynomial and its reduction), for [`FactoredGp::point_cost`].
const KERNEL_VALUE_COST: usize = 20;

/// A factored GP (one part of a model: the whole model, or one task under `independent`).
#[derive(Debug, Clone)]
pub(crate) struct FactoredGp {
    /// The spec of this GP (for `independent`, the per-task spec).
    pub spec: ModelSpec,
    /// Training rows in normalized units, in the factor's order.
    pub data: TrainingData,
    /// The factor's row order as indices into the GP's rows, when it is not theirs (a grid's rows
    /// first; docs/design.md §1.10).
    order: Option<Arc<[usize]>>,
    /// Hyperparameters in normalized units, frozen features filled in.
    pub h: Hyperparameters,
    /// Rows per task.
    pub counts: Vec<usize>,
    /// `K_t`, `M × M`.
    pub task_matrix: Mat<f64>,
    /// Lower Cholesky factor of the training covariance (an adapted child's borders its parent's).
    pub l: Arc<LowerFactor>,
    /// `K⁻¹ y`.
    pub alpha: Vec<f64>,
    /// Training inputs divided by their length scales, row-major (for cheap cross covariances).
    scaled: Vec<f64>,
    /// The jitter the factorization needed.
    pub jitter: f64,
    /// `L⁻¹`, made on the first prediction of a few points.
    inverse: OnceLock<InverseFactor>,
    /// Each known task's [`TaskTerms`], made by its first prediction (or [`FactoredGp::prepare`]).
    known_terms: Vec<OnceLock<TaskTerms>>,
    /// For an extended factor whose parent had its inverse: that inverse and the new rows, from
    /// which [`FactoredGp::inverse`] extends instead of inverting.
    pending: Option<Arc<PendingExtension>>,
}

/// Normalized predictions of one GP.
pub(crate) struct RawPrediction {
    pub mean: Vec<f64>,
    pub latent: Vec<f64>,
    pub noisy: Vec<f64>,
    pub covariance: Option<Mat<f64>>,
}

/// `h` with the frozen features of a `fixed_features` spec filled in: they live in the spec, and
/// adaptation reads every known task's features from `h`.
fn with_frozen_features(spec: &ModelSpec, mut h: Hyperparameters) -> Hyperparameters {
    if let TaskSimilarity::FixedFeatures { features } = &spec.task_similarity
        && spec.kind == ModelKind::Multitask
        && h.task_features.is_none()
    {
        h.task_features = Some(features.clone());
    }
    h
}

impl FactoredGp {
    /// Factors `K` of `spec` on normalized `data` at normalized `h`: in the grid's structure when
    /// the rows hold one and `structure` says to use it, else by a Cholesky factorization on
    /// `parallelism`'s threads.
    pub fn factor_with(
        spec: ModelSpec,
        data: TrainingData,
        h: Hyperparameters,
        parallelism: Parallelism,
        structure: Structure,
    ) -> Result<Self, GpError> {
        let grid = match structure {
            Structure::Never => None,
            Structure::WheneverFound => grid::find(&data),
            Structure::WhenItPays => grid::find(&data).filter(|g| g.pays(spec.kernel)),
        };
        if let Some(grid) = grid
            && let Some(gp) = Self::factor_grid(&spec, &data, &h, &grid, parallelism)?
        {
            return Ok(gp);
        }
        let k = covariance::train_covariance(&spec, &data, &h);
        let cholesky = covariance::cholesky(&k, parallelism.for_rows(k.nrows()))?;
        let task_matrix = covariance::task_matrix(&spec, &data, &h);
        let l = LowerFactor::from_dense(cholesky.l);
        Ok(Self::new(
            spec,
            data,
            None,
            h,
            task_matrix,
            l,
            cholesky.jitter,
            None,
        ))
    }

    /// The factor in the grid's structure: rows in grid order, the grid block's factor bordered
    /// by the rows off it. `None` when the structure does not hold at `h`.
    fn factor_grid(
        spec: &ModelSpec,
        data: &TrainingData,
        h: &Hyperparameters,
        grid: &Grid,
        parallelism: Parallelism,
    ) -> Result<Option<Self>, GpError> {
        let data = data.select(&grid.order)?;
        let task_matrix = covariance::task_matrix(spec, &data, h);
        let noise = covariance::task_noise(spec, &data, h);
        let row_noise: Vec<f64> = data.tasks().iter().map(|&t| noise[t]).collect();
        let s = scale_inputs(spec.kernel, &h.lengthscales, data.inputs(), data.dim());
        let rows = Rows {
            grid,
            s: &s,
            dim: data.dim(),
            tasks: data.tasks(),
            row_noise: &row_noise,
            kt: &task_matrix,
            signal_variance: h.signal_variance,
            kernel: spec.kernel,
        };
        let (_, off) = rows.counts();
        let Some(blocks) = rows.factor(parallelism.for_rows(data.len())) else {
            return Ok(None);
        };
        let root = LowerFactor::from_grid(blocks.f);
        let l = if off > 0 {
            LowerFactor::bordered(root, blocks.b, blocks.ls)
        } else {
            root
        };
        Ok(Some(Self::new(
            spec.clone(),
            data,
            Some(grid.order.clone().into()),
            h.clone(),
            task_matrix,
            l,
            0.0,
            None,
        )))
    }

    /// The one constructor: `α`, the rows per task and the scaled inputs follow from `l`, `data`
    /// (in the factor's order, `order` when that is not the GP's) and `h`.
    #[allow(clippy::too_many_arguments)]
    fn new(
        spec: ModelSpec,
        data: TrainingData,
        order: Option<Arc<[usize]>>,
        h: Hyperparameters,
        task_matrix: Mat<f64>,
        l: Arc<LowerFactor>,
        jitter: f64,
        pending: Option<Arc<PendingExtension>>,
    ) -> Self {
        let h = with_frozen_features(&spec, h);
        let alpha = l.solve_k(data.outputs());
        let counts = data.rows_per_task();
        let scaled = scale_inputs(spec.kernel, &h.lengthscales, data.inputs(), data.dim());
        let known_terms = (0..task_matrix.nrows()).map(|_| OnceLock::new()).collect();
        Self {
            spec,
            data,
            order,
            h,
            counts,
            task_matrix,
            l,
            alpha,
            scaled,
            jitter,
            inverse: OnceLock::new(),
            known_terms,
            pending,
        }
    }

    /// `L⁻¹`, made on first use: extended from the parent's at `O(n²k)` when there is a pending
    /// extension, inverted (`n³/3` flops) otherwise.
    fn inverse(&self) -> &InverseFactor {
        self.inverse.get_or_init(|| match &self.pending {
            Some(p) => p.parent.extend(p.v.as_ref(), p.l22.as_ref()),
            None => InverseFactor::new(self.l.dense()),
        })
    }

    /// Makes now what the first prediction of a few points would make: the known tasks' terms
    /// and the kept `L⁻¹` of a triangular factor (a grid's structure solves without one).
    pub(crate) fn prepare(&self) {
        for t in 0..self.known_terms.len() {
            self.known_terms(t);
        }
        if self.l.triangular() {
            self.inverse();
        }
    }

    /// Whether [`FactoredGp::prepare`] has nothing left to make that costs more than the
    /// prediction asking for it: the kept `L⁻¹`. A known task's terms are made by its own first
    /// prediction, which [`FactoredGp::point_cost`] counts.
    pub(crate) fn prepared(&self) -> bool {
        !self.l.triangular() || self.inverse.get().is_some()
    }

    /// `L⁻¹ b` for `b` of `n × p`: through the kept inverse for a few points (independent row
    /// blocks, read as `split` says), a triangular solve in place otherwise (a matrix right-hand
    /// side keeps the solve busy enough that the inverse gains nothing, and the solve needs no
    /// inversion).
    fn solve_lower(&self, b: Mat<f64>, split: InverseSplit<'_>) -> Mat<f64> {
        // A grid's factor solves through its structure, cheaper than any inverse.
        if b.ncols() <= INVERSE_MAX_POINTS && self.l.triangular() {
            let mut out = Mat::<f64>::zeros(b.nrows(), b.ncols());
            self.inverse().apply(b.as_ref(), out.as_mut(), split);
            out
        } else {
            // On this thread: a caller with cores to spare predicts its outputs on them.
            let mut b = b;
            self.l.solve_lower_in_place(b.as_mut());
            b
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.alpha.len()
    }

    /// The noise variance of known task `t`.
    pub fn noise(&self, t: usize) -> f64 {
        covariance::task_noise_variance(
            &self.spec,
            &self.h,
            t,
            self.counts.get(t).copied().unwrap_or(0),
        )
    }

    /// The task-kernel row `K_t[l, ·]` and `K_t[l, l]` of known task `l`.
    pub fn task_row(&self, l: usize) -> (Vec<f64>, f64) {
        let m = self.task_matrix.nrows();
        (
            (0..m).map(|b| self.task_matrix[(l, b)]).collect(),
            self.task_matrix[(l, l)],
        )
    }

    /// `log p(ỹ | X)` in normalized units: `−½ ỹᵀα − Σ log L_ii − n/2 log 2π`.
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.len();
        let fit: f64 = self
            .data
            .outputs()
            .iter()
            .zip(&self.alpha)
            .map(|(y, a)| y * a)
            .sum();
        let log_det = self.l.log_det();
        -0.5 * fit - log_det - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln()
    }

    /// Bytes held: the factor `L`, and `L⁻¹` (row blocks) and the known tasks' terms whether made
    /// yet or not (so the count does not change as they are made), `α`, `K_t` and the rows. An
    /// adapted child borders its parent's `L` (until it needs a dense one) and shares its `L⁻¹`
    /// blocks; each counts both in full, an upper bound.
    pub fn memory_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        let n = self.len();
        let m = self.task_matrix.nrows();
        let factor = if self.l.triangular() {
            n * n + n * (n + BLOCK_ROWS) / 2
        } else {
            self.l.structured_len()
        };
        let terms = m * self.known_terms_len();
        (factor + n + m * m + terms) * f + self.data.memory_bytes()
    }

    /// Numbers one known task's [`TaskTerms`] hold, whether made yet or not.
    fn known_terms_len(&self) -> usize {
        let m = self.task_matrix.nrows();
        m + 1
            + self
                .l
                .grid_shape()
                .map_or(0, |(nx, mg)| mg + nx * mg + 2 * nx)
    }

    /// Multiply-adds of one point's mean and variance (without the full covariance), counted
    /// high: on a grid's structure the grid's `n_x²`, each row off it against every row and
    /// the `M² + 3 n_x M` of the task's terms (docs/design.md §1.10: made by a known task's
    /// first prediction and kept, by every prediction of a task without rows), else a triangular
    /// solve's `n²/2`; and each kernel value formed as `KERNEL_VALUE_COST`.
    pub fn point_cost(&self) -> usize {
        let n = self.len();
        let value = self.data.dim() + KERNEL_VALUE_COST;
        match self.l.grid_shape() {
            Some((nx, m)) => {
                let off = n - nx * m;
                nx * nx + off * n + (nx + off) * value + m * m + 3 * nx * m
            }
            None => n * n / 2 + n * value,
        }
    }

    /// `K_on`: the cross covariance of the training rows and the row-major normalized points `x`
    /// of a task whose task-kernel row is `c`: `c[t_i] · σ_f² k_x(x_i, x*_j)`, `n × p`.
    fn cross(&self, c: &[f64], x: &[f64]) -> Mat<f64> {
        let star = scale_inputs(self.spec.kernel, &self.h.lengthscales, x, self.data.dim());
        self.cross_rows(c, &star, 0..self.len())
    }

    /// The training rows `rows` of [`FactoredGp::cross`], at points `star` already divided by the
    /// length scales.
    fn cross_rows(&self, c: &[f64], star: &[f64], rows: std::ops::Range<usize>) -> Mat<f64> {
        let dim = self.data.dim();
        let kernel = self.spec.kernel;
        let tasks = &self.data.tasks()[rows.clone()];
        let sf2 = self.h.signal_variance;
        let mut k = Mat::<f64>::zeros(rows.len(), star.len() / dim);
        crate::kernel::input::clear_upper_registers();
        for j in 0..k.ncols() {
            let sj = &star[j * dim..(j + 1) * dim];
            let col = k.col_as_slice_mut(j);
            for (i, out) in (rows.start..).zip(col.iter_mut()) {
                *out = sq_dist(&self.scaled[i * dim..(i + 1) * dim], sj);
            }
            correlations_in_place(kernel, col);
            for (out, &t) in col.iter_mut().zip(tasks) {
                *out *= sf2 * c[t];
            }
        }
        k
    }

    /// Predicts at normalized points `x` for a task with terms `terms` (its task-kernel row `c`,
    /// self-similarity `c_self`, …) and noise `noise` (docs/design.md §1.3): mean `k*ᵀα`, latent variance
    /// `c_self σ_f² − ‖L⁻¹k*‖²` clamped at 0, noisy variance adding `noise`, and the full latent
    /// covariance when asked for. One triangular solve (or kept-inverse product) against the
    /// cached factor.
    pub fn predict(
        &self,
        terms: &TaskTerms,
        noise: f64,
        x: &[f64],
        full_covariance: bool,
        split: InverseSplit<'_>,
    ) -> RawPrediction {
        if !full_covariance && let Some(on_grid) = self.predict_on_grid(terms, noise, x) {
            return on_grid;
        }
        let c_self = terms.c_self;
        let dim = self.data.dim();
        let p = x.len() / dim;
        let v = self.cross(&terms.c, x);
        let mean: Vec<f64> = (0..p)
            .map(|j| {
                let col = v.col(j);
                col.iter().zip(&self.alpha).map(|(k, a)| k * a).sum()
            })
            .collect();
        let v = self.solve_lower(v, split);
        let prior = c_self * self.h.signal_variance;
        let latent: Vec<f64> = (0..p)
            .map(|j| (prior - v.col(j).squared_norm_l2()).max(0.0))
            .collect();
        let noisy = latent.iter().map(|s| s + noise).collect();
        let covariance = full_covariance.then(|| {
            let mut cov = covariance::data_cross(&self.spec, &self.h, x, x, dim);
            for j in 0..p {
                for i in 0..p {
                    cov[(i, j)] *= c_self;
                }
            }
            faer::linalg::matmul::matmul(
                cov.as_mut(),
                faer::Accum::Add,
                v.transpose(),
                v.as_ref(),
                -1.0,
                Par::Seq,
            );
            cov
        });
        RawPrediction {
            mean,
            latent,
            noisy,
            covariance,
        }
    }
}
