//! θ-space entry values <-> [`Hyperparameters`] (and the decoded [`Values`] the kernels use).

use faer::Mat;

use super::*;
use crate::kernel::input::lengthscale_count;
use crate::kernel::nearest_spd::{NEAREST_SPD_FLOOR, nearest_spd, symmetric_eigen};

/// Every parameter decoded to natural units, as the kernels use them.
#[derive(Debug, Clone)]
pub(crate) struct Values {
    pub(crate) signal_variance: f64,
    pub(crate) lengthscales: Vec<f64>,
    /// The shared `σ_n²` (under per-task noise without borrowers: the geometric mean of the
    /// per-task ones, reported only).
    pub(crate) noise_variance: f64,
    /// The noise variance the rows of each task use.
    pub(crate) task_noise: Vec<f64>,
    /// `φ`, `M × D_φ` (`features`, `fixed_features`, `descriptors` extras).
    pub(crate) features: Option<Mat<f64>>,
    /// `W`, `M × r`, and `κ` (`free_form` Cholesky).
    pub(crate) factor: Option<(Mat<f64>, Vec<f64>)>,
    /// The raw symmetric `S` (`free_form` nearest SPD).
    pub(crate) raw: Option<Mat<f64>>,
    /// `ρ_a` (`descriptors`).
    pub(crate) descriptor_lengthscales: Option<Vec<f64>>,
}

fn feature_dim(task: TaskForm) -> usize {
    match task {
        TaskForm::Features { dim } => dim,
        TaskForm::Descriptors { extra, .. } => extra,
        _ => 0,
    }
}

pub(super) fn values(layout: &Layout, full: &[f64]) -> Values {
    let m = layout.task_count;
    let mut v = Values {
        signal_variance: 1.0,
        lengthscales: vec![1.0; lengthscale_count(layout.kernel, layout.dim)],
        noise_variance: f64::NAN,
        task_noise: vec![f64::NAN; m],
        features: None,
        factor: None,
        raw: None,
        descriptor_lengthscales: None,
    };
    let fdim = feature_dim(layout.task);
    for (e, &x) in layout.entries.iter().zip(full) {
        match e.role {
            Role::Signal => v.signal_variance = x.exp(),
            Role::Lengthscale(d) => v.lengthscales[d] = x.exp(),
            Role::Noise => v.noise_variance = x.exp(),
            Role::TaskNoise(t) => v.task_noise[t] = x.exp(),
            Role::Feature(p, k) => {
                v.features.get_or_insert_with(|| Mat::zeros(m, fdim))[(p, k)] = x
            }
            Role::Factor(p, k) => {
                let rank = match layout.task {
                    TaskForm::Cholesky { rank } => rank,
                    _ => unreachable!("factor entries only exist for free_form cholesky"),
                };
                v.factor
                    .get_or_insert_with(|| (Mat::zeros(m, rank), vec![0.0; m]))
                    .0[(p, k)] = x
            }
            Role::Diagonal(p) => {
                let rank = match layout.task {
                    TaskForm::Cholesky { rank } => rank,
                    _ => unreachable!("diagonal entries only exist for free_form cholesky"),
                };
                v.factor
                    .get_or_insert_with(|| (Mat::zeros(m, rank), vec![0.0; m]))
                    .1[p] = x.exp()
            }
            Role::Raw(p, q) => {
                let s = v.raw.get_or_insert_with(|| Mat::zeros(m, m));
                s[(p, q)] = x;
                s[(q, p)] = x;
            }
            Role::Descriptor(a) => {
                let attrs = match layout.task {
                    TaskForm::Descriptors { attributes, .. } => attributes,
                    _ => unreachable!("descriptor entries only exist for descriptors"),
                };
                v.descriptor_lengthscales
                    .get_or_insert_with(|| vec![1.0; attrs])[a] = x.exp()
            }
        }
    }
    if layout.per_task_noise {
        if v.noise_variance.is_nan() {
            let own: Vec<f64> = v
                .task_noise
                .iter()
                .copied()
                .filter(|s| !s.is_nan())
                .collect();
            let mean_log = own.iter().map(|s| s.ln()).sum::<f64>() / own.len().max(1) as f64;
            v.noise_variance = mean_log.exp();
        }
        for (t, s) in v.task_noise.iter_mut().enumerate() {
            if layout.borrows_shared_noise[t] {
                *s = v.noise_variance;
            }
        }
    } else {
        v.task_noise = vec![v.noise_variance; m];
    }
    v
}

impl Values {
    /// The task covariance `B` of `free_form` (`None` for other similarities).
    pub(crate) fn task_covariance(&self) -> Option<Mat<f64>> {
        if let Some((w, kappa)) = &self.factor {
            let mut b = w * w.transpose();
            for (p, k) in kappa.iter().enumerate() {
                b[(p, p)] += k;
            }
            return Some(b);
        }
        self.raw.as_ref().map(|s| {
            nearest_spd(s.as_ref(), NEAREST_SPD_FLOOR)
                .unwrap_or_else(|_| Mat::from_fn(s.nrows(), s.ncols(), |_, _| f64::NAN))
        })
    }

    /// The reported hyperparameters.
    pub(crate) fn hyperparameters(&self, layout: &Layout) -> Hyperparameters {
        let rows = |m: &Mat<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
                .collect()
        };
        Hyperparameters {
            signal_variance: self.signal_variance,
            lengthscales: self.lengthscales.clone(),
            noise_variance: self.noise_variance,
            task_noise_variances: layout.per_task_noise.then(|| self.task_noise.clone()),
            task_features: self.features.as_ref().map(rows),
            task_covariance: self.task_covariance().as_ref().map(rows),
            descriptor_lengthscales: self.descriptor_lengthscales.clone(),
        }
    }
}

fn positive_log(what: &str, index: usize, v: f64) -> Result<f64, GpError> {
    if !v.is_finite() {
        return Err(GpError::NonFinite {
            what: format!("hyperparameters.{what}"),
            index,
        });
    }
    if v <= 0.0 {
        return Err(GpError::InvalidSpec {
            field: format!("hyperparameters.{what}"),
            message: format!("must be positive, got {v}"),
        });
    }
    Ok(v.ln())
}

fn check_len(what: &str, expected: usize, got: usize) -> Result<(), GpError> {
    match expected == got {
        true => Ok(()),
        false => Err(GpError::DimensionMismatch {
            what: format!("hyperparameters.{what}"),
            expected,
            got,
        }),
    }
}

/// θ-space values of the `free_form` entries for a task covariance `b` (`M × M`, symmetrized).
/// Cholesky: with `X` = `b` projected to SPD, `X = U Λ Uᵀ` and `c = ½ λ_min`,
/// `W = U_r (Λ_r − c)^{1/2}` (the `r` largest) and `κ = diag(X − WWᵀ)`; exact for full rank
/// (`κ = c`), the best rank-`r` fit plus a diagonal otherwise.
pub(super) fn task_covariance_entries(
    task: TaskForm,
    m: usize,
    b: &[Vec<f64>],
) -> Result<Vec<(Role, f64)>, GpError> {
    check_len("task_covariance", m, b.len())?;
    for (p, row) in b.iter().enumerate() {
        check_len(&format!("task_covariance[{p}]"), m, row.len())?;
        crate::training_data::check_finite("hyperparameters.task_covariance", row)?;
    }
    let sym = Mat::from_fn(m, m, |i, j| 0.5 * (b[i][j] + b[j][i]));
    let mut out = Vec::new();
    match task {
        TaskForm::NearestSpd => {
            for p in 0..m {
                for q in p..m {
                    out.push((Role::Raw(p, q), sym[(p, q)]));
                }
            }
        }
        TaskForm::Cholesky { rank } => {
            let x = nearest_spd(sym.as_ref(), NEAREST_SPD_FLOOR)?;
            let (u, lambda) = symmetric_eigen(x.as_ref())?;
            let c = (0.5 * lambda[0]).max(TASK_DIAGONAL_BOUNDS.0);
            let mut w = Mat::<f64>::zeros(m, rank);
            for k in 0..rank {
                let idx = m - 1 - k; // eigenvalues ascending: take the largest
                let scale = (lambda[idx] - c).max(0.0).sqrt();
                for p in 0..m {
                    w[(p, k)] = u[(p, idx)] * scale;
                }
            }
            for p in 0..m {
                for k in 0..rank {
                    out.push((Role::Factor(p, k), w[(p, k)]));
                }
            }
            for p in 0..m {
                let wp: f64 = (0..rank).map(|k| w[(p, k)] * w[(p, k)]).sum();
                let kappa = (x[(p, p)] - wp).max(TASK_DIAGONAL_BOUNDS.0);
                out.push((Role::Diagonal(p), kappa.ln()));
            }
        }
        _ => {}
    }
    Ok(out)
}

/// Every entry's θ-space value from `h`; parts `h` leaves out keep the entry's base value.
pub(super) fn full_from_hyperparameters(
    layout: &Layout,
    h: &Hyperparameters,
) -> Result<Vec<f64>, GpError> {
    let m = layout.task_count;
    check_len(
        "lengthscales",
        lengthscale_count(layout.kernel, layout.dim),
        h.lengthscales.len(),
    )?;
    if let Some(v) = &h.task_noise_variances {
        check_len("task_noise_variances", m, v.len())?;
    }
    let fdim = feature_dim(layout.task);
    if let (Some(f), true) = (&h.task_features, fdim > 0) {
        check_len("task_features", m, f.len())?;
        for (p, row) in f.iter().enumerate() {
            check_len(&format!("task_features[{p}]"), fdim, row.len())?;
            crate::training_data::check_finite("hyperparameters.task_features", row)?;
        }
    }
    if let (Some(r), TaskForm::Descriptors { attributes, .. }) =
        (&h.descriptor_lengthscales, layout.task)
    {
        check_len("descriptor_lengthscales", attributes, r.len())?;
    }
    let task_cov = match (&h.task_covariance, layout.task) {
        (Some(b), TaskForm::Cholesky { .. } | TaskForm::NearestSpd) => {
            Some(task_covariance_entries(layout.task, m, b)?)
        }
        _ => None,
    };
    let from_task_cov = |role: Role| {
        task_cov
            .as_ref()
            .and_then(|v| v.iter().find(|(r, _)| *r == role).map(|(_, x)| *x))
    };
    layout
        .entries
        .iter()
        .map(|e| {
            Ok(match e.role {
                Role::Signal => positive_log("signal_variance", 0, h.signal_variance)?,
                Role::Lengthscale(d) => positive_log("lengthscales", d, h.lengthscales[d])?,
                Role::Noise => positive_log("noise_variance", 0, h.noise_variance)?,
                Role::TaskNoise(t) => match &h.task_noise_variances {
                    Some(v) => positive_log("task_noise_variances", t, v[t])?,
                    None => positive_log("noise_variance", 0, h.noise_variance)?,
                },
                Role::Feature(p, k) => h.task_features.as_ref().map_or(e.base, |f| f[p][k]),
                Role::Factor(..) | Role::Diagonal(_) | Role::Raw(..) => {
                    from_task_cov(e.role).unwrap_or(e.base)
                }
                Role::Descriptor(a) => match &h.descriptor_lengthscales {
                    Some(r) => positive_log("descriptor_lengthscales", a, r[a])?,
                    None => e.base,
                },
            })
        })
        .collect()
}
