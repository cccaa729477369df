//! Building a [`Layout`] from a spec and the data: which entries exist, their bounds and defaults.

use std::f64::consts::PI;

use super::*;
use crate::kernel::input::lengthscale_count;
use crate::spec::{
    FreeFormParametrization, ModelKind, NoiseModel, PER_TASK_NOISE_MIN_ROWS, TaskSimilarity,
};

fn log_bounds((lo, hi): (f64, f64)) -> (f64, f64) {
    (lo.ln(), hi.ln())
}

fn entry(role: Role, bounds: (f64, f64), default: f64) -> Entry {
    Entry {
        role,
        bounds,
        free: true,
        base: default,
        default,
    }
}

fn invalid(field: &str, message: String) -> GpError {
    GpError::InvalidSpec {
        field: field.into(),
        message,
    }
}

/// Distinct, deterministic default features: equal features would be a saddle point of every
/// objective (the gradient `Σ_b G_t K_t (φ_p − φ_b)` vanishes), so tasks start spread on a small
/// circle/helix of radius 0.5.
pub(super) fn default_feature(p: usize, k: usize, tasks: usize) -> f64 {
    let angle = 2.0 * PI * p as f64 / tasks.max(1) as f64 + k as f64 * PI / 2.0;
    0.5 * angle.cos() / (1.0 + (k / 2) as f64)
}

/// The spread of each task attribute over the tasks (1 where it is constant).
pub(super) fn attribute_ranges(data: &TrainingData) -> Vec<f64> {
    let attrs = data.task_attributes();
    let count = attrs.first().map_or(0, Vec::len);
    (0..count)
        .map(|a| {
            let (lo, hi) = attrs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v[a]), h.max(v[a]))
                });
            if hi > lo { hi - lo } else { 1.0 }
        })
        .collect()
}

fn task_form(spec: &ModelSpec, data: &TrainingData) -> Result<TaskForm, GpError> {
    let m = data.task_count();
    if spec.kind != ModelKind::Multitask {
        return Ok(TaskForm::Ones);
    }
    Ok(match &spec.task_similarity {
        TaskSimilarity::Features { dim } => {
            if *dim == 0 {
                return Err(invalid("task_similarity.dim", "must be at least 1".into()));
            }
            TaskForm::Features { dim: *dim }
        }
        TaskSimilarity::FixedFeatures { features } => {
            if features.len() != m {
                return Err(GpError::DimensionMismatch {
                    what: "task_similarity.features".into(),
                    expected: m,
                    got: features.len(),
                });
            }
            let dim = features.first().map_or(0, Vec::len);
            for (p, f) in features.iter().enumerate() {
                if f.len() != dim || dim == 0 {
                    return Err(GpError::DimensionMismatch {
                        what: format!("task_similarity.features[{p}]"),
                        expected: dim.max(1),
                        got: f.len(),
                    });
                }
                crate::training_data::check_finite("task_similarity.features", f)?;
            }
            TaskForm::Features { dim }
        }
        TaskSimilarity::FreeForm {
            parametrization: FreeFormParametrization::Cholesky { rank },
        } => {
            let rank = rank.unwrap_or(m);
            if rank == 0 || rank > m {
                return Err(invalid(
                    "task_similarity.rank",
                    format!("must be between 1 and the number of tasks ({m})"),
                ));
            }
            TaskForm::Cholesky { rank }
        }
        TaskSimilarity::FreeForm {
            parametrization: FreeFormParametrization::NearestSpd,
        } => TaskForm::NearestSpd,
        TaskSimilarity::Descriptors { extra_features } => {
            let attributes = data.task_attributes().first().map_or(0, Vec::len);
            if attributes == 0 {
                return Err(invalid(
                    "task_similarity.attributes",
                    "descriptors need at least one numeric attribute per task".into(),
                ));
            }
            TaskForm::Descriptors {
                attributes,
                extra: *extra_features,
            }
        }
    })
}

pub(super) fn layout(spec: &ModelSpec, data: &TrainingData) -> Result<Layout, GpError> {
    let m = data.task_count();
    let dim = data.dim();
    let task = task_form(spec, data)?;
    let per_task_noise = spec.noise == NoiseModel::PerTask;
    let rows = data.rows_per_task();
    let borrows: Vec<bool> = rows
        .iter()
        .map(|&r| !per_task_noise || r < PER_TASK_NOISE_MIN_ROWS)
        .collect();

    let noise = log_bounds(NOISE_VARIANCE_BOUNDS);
    let mut entries = vec![entry(Role::Signal, log_bounds(SIGNAL_VARIANCE_BOUNDS), 0.0)];
    for d in 0..lengthscale_count(spec.kernel, dim) {
        entries.push(entry(
            Role::Lengthscale(d),
            log_bounds(LENGTHSCALE_BOUNDS),
            0.0,
        ));
    }
    // The shared noise exists when some row uses it (always, under shared noise).
    let shared_used = rows.iter().zip(&borrows).any(|(&r, &b)| b && r > 0);
    if !per_task_noise || shared_used {
        entries.push(entry(Role::Noise, noise, 0.01_f64.ln()));
    }
    if per_task_noise {
        for t in (0..m).filter(|&t| !borrows[t]) {
            entries.push(entry(Role::TaskNoise(t), noise, 0.01_f64.ln()));
        }
    }
    let feature = |p, k| {
        entry(
            Role::Feature(p, k),
            (-TASK_FEATURE_BOUND, TASK_FEATURE_BOUND),
            default_feature(p, k, m),
        )
    };
    match task {
        TaskForm::Ones => {}
        TaskForm::Features { dim } => {
            let fixed = match &spec.task_similarity {
                TaskSimilarity::FixedFeatures { features } => Some(features),
                _ => None,
            };
            for p in 0..m {
                for k in 0..dim {
                    let mut e = feature(p, k);
                    if let Some(f) = fixed {
                        e.base = f[p][k];
                        e.free = false;
                    }
                    entries.push(e);
                }
            }
        }
        TaskForm::Cholesky { .. } | TaskForm::NearestSpd => {
            // Defaults come from B = ½(11ᵀ + I) through the same conversion `to_theta` uses.
            let b = vec![vec![0.5; m]; m];
            let b: Vec<Vec<f64>> = b
                .into_iter()
                .enumerate()
                .map(|(p, mut row)| {
                    row[p] = 1.0;
                    row
                })
                .collect();
            for (role, value) in convert::task_covariance_entries(task, m, &b)? {
                let bounds = match role {
                    Role::Factor(..) => (-TASK_FACTOR_BOUND, TASK_FACTOR_BOUND),
                    Role::Diagonal(_) => log_bounds(TASK_DIAGONAL_BOUNDS),
                    _ => (-TASK_RAW_BOUND, TASK_RAW_BOUND),
                };
                entries.push(entry(role, bounds, value.clamp(bounds.0, bounds.1)));
            }
        }
        TaskForm::Descriptors { extra, .. } => {
            for (a, range) in attribute_ranges(data).into_iter().enumerate() {
                let bounds = (
                    (range / DESCRIPTOR_LENGTHSCALE_RATIO).ln(),
                    (range * DESCRIPTOR_LENGTHSCALE_RATIO).ln(),
                );
                entries.push(entry(Role::Descriptor(a), bounds, range.ln()));
            }
            for p in 0..m {
                for k in 0..extra {
                    entries.push(feature(p, k));
                }
            }
        }
    }
    Ok(Layout {
        entries,
        kernel: spec.kernel,
        task,
        dim,
        task_count: m,
        per_task_noise,
        borrows_shared_noise: borrows,
    })
}
