//! One GP in normalized units with its training covariance factored: `L Lᵀ = K (+ jitter·I)`,
//! `α = K⁻¹ y`, the task matrix `K_t` and the per-task noise. Prediction (DESIGN §1 "Prediction
//! for task l"), the log marginal likelihood and the block extension by new rows live here; the
//! public wrappers are in `predict.rs` and `adapt.rs`. (Owner: model work.)

use std::sync::{Arc, OnceLock};

use faer::{Mat, Par};

use crate::lower::LowerFactor;
use crate::predict::PredictOptions;
use crate::predict::inverse::{InverseFactor, PendingExtension};

use crate::kernel::data::{correlation, scale_inputs, sq_dist};
use crate::spec::PER_TASK_NOISE_MIN_ROWS;
use crate::{
    GpError, Hyperparameters, ModelKind, ModelSpec, NoiseModel, TaskSimilarity, TrainingData,
    covariance,
};

/// Up to this many points a prediction multiplies by the kept `L⁻¹` (see [`Factored::solve_lower`]).
pub(crate) const INVERSE_MAX_POINTS: usize = 32;

/// A factored GP (one part of a model: the whole model, or one task under `independent`).
#[derive(Debug, Clone)]
pub(crate) struct Factored {
    /// The spec of this GP (for `independent`, the per-task spec).
    pub spec: ModelSpec,
    /// Training rows in normalized units.
    pub data: TrainingData,
    /// Hyperparameters in normalized units.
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
    pub scaled: Vec<f64>,
    /// The jitter the factorization needed.
    pub jitter: f64,
    /// `L⁻¹`, made on the first prediction of a few points.
    pub inverse: OnceLock<InverseFactor>,
    /// For an extended factor whose parent had its inverse: that inverse and the new rows, from
    /// which [`Factored::inverse`] extends instead of inverting.
    pub pending: Option<Arc<PendingExtension>>,
}

/// Normalized predictions of one GP.
pub(crate) struct RawPrediction {
    pub mean: Vec<f64>,
    pub latent: Vec<f64>,
    pub noisy: Vec<f64>,
    pub covariance: Option<Mat<f64>>,
}

/// The task matrix of a spec: all ones for `pooled`, the identity for `independent`, the task
/// kernel otherwise.
pub(crate) fn task_matrix(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Mat<f64> {
    let m = data.task_count();
    match spec.kind {
        ModelKind::Pooled => Mat::from_fn(m, m, |_, _| 1.0),
        ModelKind::Independent => Mat::identity(m, m),
        ModelKind::Multitask => covariance::task_matrix(spec, data, h),
    }
}

/// The noise variance of task `t` with `rows` rows (DESIGN §1: per-task noise, a task with fewer
/// than [`PER_TASK_NOISE_MIN_ROWS`] rows borrows the shared estimate).
pub(crate) fn task_noise(spec: &ModelSpec, h: &Hyperparameters, t: usize, rows: usize) -> f64 {
    match (spec.noise, &h.task_noise_variances) {
        (NoiseModel::PerTask, Some(v)) if rows >= PER_TASK_NOISE_MIN_ROWS && t < v.len() => v[t],
        _ => h.noise_variance,
    }
}

/// `h` with the frozen features of a `fixed_features` spec filled in: they live in the spec, and
/// adaptation reads every known task's features from `h`.
pub(crate) fn with_frozen_features(spec: &ModelSpec, mut h: Hyperparameters) -> Hyperparameters {
    if let TaskSimilarity::FixedFeatures { features } = &spec.task_similarity
        && spec.kind == ModelKind::Multitask
        && h.task_features.is_none()
    {
        h.task_features = Some(features.clone());
    }
    h
}

impl Factored {
    /// Factors `K` of `spec` on normalized `data` at normalized `h`.
    pub fn new(spec: ModelSpec, data: TrainingData, h: Hyperparameters) -> Result<Self, GpError> {
        let h = with_frozen_features(&spec, h);
        let k = covariance::train_covariance(&spec, &data, &h);
        let factor = covariance::factor(&k)?;
        let l = LowerFactor::from_dense(factor.l);
        let alpha = l.solve_k(data.outputs());
        let task_matrix = task_matrix(&spec, &data, &h);
        let counts = data.rows_per_task();
        let scaled = scale_inputs(spec.kernel, &h.lengthscales, data.inputs(), data.dim());
        Ok(Self {
            spec,
            data,
            h,
            counts,
            task_matrix,
            l,
            alpha,
            scaled,
            jitter: factor.jitter,
            inverse: OnceLock::new(),
            pending: None,
        })
    }

    /// `L⁻¹`, made on first use: extended from the parent's at `O(n²k)` when there is a pending
    /// extension, inverted (`n³/3` flops) otherwise.
    pub fn inverse(&self) -> &InverseFactor {
        self.inverse.get_or_init(|| match &self.pending {
            Some(p) => p.parent.extend(p.v.as_ref(), p.l22.as_ref()),
            None => InverseFactor::new(self.l.dense()),
        })
    }

    /// `L⁻¹ b` for `b` of `n × p`: through the kept inverse for a few points (independent row
    /// blocks, two threads), a triangular solve in place otherwise (a matrix right-hand side keeps
    /// the solve busy enough that the inverse gains nothing, and the solve needs no inversion).
    pub fn solve_lower(&self, b: Mat<f64>, concurrent: bool) -> Mat<f64> {
        if b.ncols() <= INVERSE_MAX_POINTS {
            let mut out = Mat::<f64>::zeros(b.nrows(), b.ncols());
            self.inverse().apply(b.as_ref(), out.as_mut(), concurrent);
            out
        } else {
            // One thread: two were slower at 1,000 points on the shared two cores (bench
            // `predict/n1296_trsm_1000_*`), and the service runs outputs on two threads anyway.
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
        task_noise(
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

    /// `K_on`: the cross covariance of the training rows and the row-major normalized points `x`
    /// of a task whose task-kernel row is `c`: `c[t_i] · σ_f² k_x(x_i, x*_j)`, `n × p`.
    pub fn cross(&self, c: &[f64], x: &[f64]) -> Mat<f64> {
        let dim = self.data.dim();
        let kernel = self.spec.kernel;
        let star = scale_inputs(kernel, &self.h.lengthscales, x, dim);
        let tasks = self.data.tasks();
        let sf2 = self.h.signal_variance;
        let mut k = Mat::<f64>::zeros(self.len(), x.len() / dim);
        for j in 0..k.ncols() {
            let sj = &star[j * dim..(j + 1) * dim];
            let col = k.col_as_slice_mut(j);
            for (i, (out, &t)) in col.iter_mut().zip(tasks).enumerate() {
                let si = &self.scaled[i * dim..(i + 1) * dim];
                *out = sf2 * c[t] * correlation(kernel, sq_dist(si, sj));
            }
        }
        k
    }

    /// Predicts at normalized points `x` for a task with task-kernel row `c`, self-similarity
    /// `c_self` and noise `noise` (DESIGN §1): mean `k*ᵀα`, latent variance `c_self σ_f² − ‖L⁻¹k*‖²`
    /// clamped at 0, noisy variance adding `noise`. One triangular solve against the cached factor.
    pub fn predict(
        &self,
        c: &[f64],
        c_self: f64,
        noise: f64,
        x: &[f64],
        options: PredictOptions,
    ) -> RawPrediction {
        let dim = self.data.dim();
        let p = x.len() / dim;
        let v = self.cross(c, x);
        let mean: Vec<f64> = (0..p)
            .map(|j| {
                let col = v.col(j);
                col.iter().zip(&self.alpha).map(|(k, a)| k * a).sum()
            })
            .collect();
        let v = self.solve_lower(v, options.concurrent);
        let prior = c_self * self.h.signal_variance;
        let latent: Vec<f64> = (0..p)
            .map(|j| (prior - v.col(j).squared_norm_l2()).max(0.0))
            .collect();
        let noisy = latent.iter().map(|s| s + noise).collect();
        let covariance = options.full_covariance.then(|| {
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
