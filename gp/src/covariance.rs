//! `K = K_t[t,t] ⊙ K_x(X,X) + noise` (docs/design.md §1.2, thesis eq. 2.6/2.7), the noise of each
//! task, cross-covariances for prediction, and Cholesky with a jitter ladder.
//!
//! `h` must be complete for the spec, as [`crate::params::Layout::from_theta`] returns it; a
//! missing part counts as neutral (features all equal, `B = I`, unit descriptor length scales).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};

use crate::error::GpError;
use crate::hyperparameters::Hyperparameters;
use crate::kernel::input::{cross, gram_lower, scale_inputs};
use crate::kernel::task::{descriptors_matrix, features_matrix};
use crate::spec::{ModelKind, ModelSpec, NoiseModel, PER_TASK_NOISE_MIN_ROWS, TaskSimilarity};
use crate::training_data::TrainingData;

/// The lower Cholesky factor of a covariance and the jitter that was needed (0 if none).
#[derive(Debug, Clone)]
pub struct Cholesky {
    /// Lower triangular `L` with `L Lᵀ = K + jitter·I` (the strict upper triangle is zero).
    pub l: Mat<f64>,
    /// The jitter added to the diagonal.
    pub jitter: f64,
}

/// The task covariance `K_t` (`M × M`) of `h`; all ones for `pooled` and `independent` (each of
/// whose GPs sees one task).
pub fn task_matrix(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Mat<f64> {
    let m = data.task_count();
    if spec.kind != ModelKind::Multitask {
        return Mat::from_fn(m, m, |_, _| 1.0);
    }
    let equal = || vec![vec![0.0]; m];
    match &spec.task_similarity {
        TaskSimilarity::Features { .. } => {
            features_matrix(h.task_features.as_deref().unwrap_or(&equal()))
        }
        TaskSimilarity::FixedFeatures { features } => {
            features_matrix(h.task_features.as_deref().unwrap_or(features))
        }
        TaskSimilarity::FreeForm { .. } => match &h.task_covariance {
            Some(b) => Mat::from_fn(m, m, |p, q| b[p][q]),
            None => Mat::identity(m, m),
        },
        TaskSimilarity::Descriptors { .. } => {
            let attrs = data.task_attributes();
            let count = attrs.first().map_or(0, Vec::len);
            let ones = vec![1.0; count];
            let rho = h.descriptor_lengthscales.as_deref().unwrap_or(&ones);
            descriptors_matrix(attrs, rho, h.task_features.as_deref())
        }
    }
}

/// The noise variance of task `t` with `rows` rows (docs/design.md §1.2, "Noise"): under
/// `per_task`, its own `σ²_t` from [`PER_TASK_NOISE_MIN_ROWS`] rows on; the shared `σ_n²` for a
/// task with fewer rows, and under `shared`.
pub fn task_noise_variance(spec: &ModelSpec, h: &Hyperparameters, t: usize, rows: usize) -> f64 {
    match (spec.noise, &h.task_noise_variances) {
        (NoiseModel::PerTask, Some(v)) if rows >= PER_TASK_NOISE_MIN_ROWS && t < v.len() => v[t],
        _ => h.noise_variance,
    }
}

/// The noise variance of each task's rows in `data` ([`task_noise_variance`]).
pub fn task_noise(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Vec<f64> {
    let rows = data.rows_per_task();
    (0..data.task_count())
        .map(|t| task_noise_variance(spec, h, t, rows[t]))
        .collect()
}

/// The `n × n` training covariance including noise.
pub fn train_covariance(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Mat<f64> {
    let kt = task_matrix(spec, data, h);
    let s = scale_inputs(spec.kernel, &h.lengthscales, data.inputs(), data.dim());
    let kx = gram_lower(spec.kernel, &s, data.dim());
    let noise = task_noise(spec, data, h);
    let row_noise: Vec<f64> = data.tasks().iter().map(|&t| noise[t]).collect();
    assemble(&kx, data.tasks(), &kt, h.signal_variance, &row_noise)
}

#[cfg(feature = "testkit")]
/// The diagonal of the noise-free training covariance, `σ_f² K_t[t_i,t_i] k_x(x_i,x_i)`, without
/// forming `K` (every data kernel has `k_x(x,x) = 1`): the prior latent variance of each row.
pub fn diagonal(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Vec<f64> {
    let kt = task_matrix(spec, data, h);
    data.tasks()
        .iter()
        .map(|&t| h.signal_variance * kt[(t, t)])
        .collect()
}

/// Full symmetric `K = σ_f² K_t[t_i,t_j] K_x[i,j] + diag(noise)` from the lower triangle of the
/// unit-variance `K_x`.
pub(crate) fn assemble(
    kx_lower: &Mat<f64>,
    tasks: &[usize],
    kt: &Mat<f64>,
    signal_variance: f64,
    row_noise: &[f64],
) -> Mat<f64> {
    let n = tasks.len();
    let mut k = Mat::<f64>::zeros(n, n);
    assemble_lower(&mut k, kx_lower, tasks, kt, signal_variance, row_noise);
    mirror_lower(&mut k);
    k
}

/// Writes the lower triangle (with diagonal) of `K` into `k`; the strict upper is not touched.
pub(crate) fn assemble_lower(
    k: &mut Mat<f64>,
    kx_lower: &Mat<f64>,
    tasks: &[usize],
    kt: &Mat<f64>,
    signal_variance: f64,
    row_noise: &[f64],
) {
    for j in 0..tasks.len() {
        let tj = tasks[j];
        let src = kx_lower.col_as_slice(j);
        let dst = k.col_as_slice_mut(j);
        for i in j..tasks.len() {
            dst[i] = signal_variance * kt[(tasks[i], tj)] * src[i];
        }
        dst[j] += row_noise[j];
    }
}

/// Copies the strict lower triangle onto the upper one, one column panel at a time (a plain
/// element loop writes with stride `n` and costs as much as the rest of an evaluation).
pub(crate) fn mirror_lower(k: &mut Mat<f64>) {
    const PANEL: usize = 64;
    let n = k.nrows();
    let mut j0 = 0;
    while j0 < n {
        let b = PANEL.min(n - j0);
        let (_, top_right, bottom_left, mut diag) = k.as_mut().split_at_mut(j0, j0);
        // Rows 0..j0 of columns j0..j0+b  ←  (rows j0..j0+b of columns 0..j0)ᵀ.
        top_right
            .subcols_mut(0, b)
            .copy_from(bottom_left.subrows(0, b).transpose());
        for j in 0..b {
            for i in j + 1..b {
                diag[(j, i)] = diag[(i, j)];
            }
        }
        j0 += b;
    }
}

/// Data-kernel cross covariance `σ_f² k_x(a_i, b_j)` of row-major point sets `a` (`p × D`) and `b`.
pub fn data_cross(
    spec: &ModelSpec,
    h: &Hyperparameters,
    a: &[f64],
    b: &[f64],
    dim: usize,
) -> Mat<f64> {
    let sa = scale_inputs(spec.kernel, &h.lengthscales, a, dim);
    let sb = scale_inputs(spec.kernel, &h.lengthscales, b, dim);
    let c = cross(spec.kernel, &sa, &sb, dim);
    Mat::from_fn(c.nrows(), c.ncols(), |i, j| h.signal_variance * c[(i, j)])
}

/// First rung of the jitter ladder, relative to the mean diagonal; each retry multiplies by 10.
pub const JITTER_START: f64 = 1e-10;
/// Last rung of the jitter ladder, relative to the mean diagonal.
pub const JITTER_MAX: f64 = 1e-2;

/// Cholesky of `k` (its lower triangle is read) with the jitter ladder (1e-10·mean diag, ×10 up
/// to 1e-2·mean diag; docs/design.md §1.2), faer's kernels on `par`.
pub fn cholesky(k: &Mat<f64>, par: Par) -> Result<Cholesky, GpError> {
    let mut l = k.clone();
    let jitter = factor_in_place(&mut l, par, &mut |dst| copy_lower(dst, k))?;
    for j in 0..l.ncols() {
        for i in 0..j {
            l[(i, j)] = 0.0;
        }
    }
    Ok(Cholesky { l, jitter })
}

/// Copies the lower triangle (with diagonal) of `src` into `dst`.
pub(crate) fn copy_lower(dst: &mut Mat<f64>, src: &Mat<f64>) {
    for j in 0..src.ncols() {
        dst.col_as_slice_mut(j)[j..].copy_from_slice(&src.col_as_slice(j)[j..]);
    }
}

/// Factors `k` in place: its lower triangle (the only part read) becomes `L`; the strict upper
/// triangle is scratch (faer uses it as workspace). A failed attempt is undone by `restore`,
/// which must write `K`'s lower triangle again. Returns the jitter used.
pub(crate) fn factor_in_place(
    k: &mut Mat<f64>,
    par: Par,
    restore: &mut dyn FnMut(&mut Mat<f64>),
) -> Result<f64, GpError> {
    let n = k.nrows();
    let diag: Vec<f64> = (0..n).map(|i| k[(i, i)]).collect();
    let mean = diag.iter().sum::<f64>() / n.max(1) as f64;
    let scale = if mean.is_finite() && mean > 0.0 {
        mean
    } else {
        1.0
    };
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(n, par, Default::default()));
    let mut jitter = 0.0;
    let mut rung = JITTER_START;
    loop {
        let ok = cholesky_in_place(
            k.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .is_ok()
            // A NaN pivot can slip through the sign test: insist on a finite positive diagonal.
            && (0..n).all(|i| k[(i, i)].is_finite() && k[(i, i)] > 0.0);
        if ok {
            return Ok(jitter);
        }
        if rung > JITTER_MAX * (1.0 + 1e-9) {
            return Err(GpError::NotPositiveDefinite { jitter });
        }
        jitter = rung * scale;
        rung *= 10.0;
        restore(k);
        for (j, d) in diag.iter().enumerate() {
            k[(j, j)] = d + jitter;
        }
    }
}
