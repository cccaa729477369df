//! Task kernels: the `M × M` task covariance `K_t` and its gradient from the task-level adjoint
//! `G_t[a,b] = Σ_{t_i=a, t_j=b} G_ij σ_f² k_x(x_i, x_j) = ∂L/∂K_t[a,b]` (DESIGN §1). Nothing here
//! touches `n × n` matrices: the reduction to `G_t` happens once, in the objective.

use faer::Mat;

use crate::GpError;
use crate::kernel::nearest_spd::{NEAREST_SPD_FLOOR, nearest_spd_gradient};
use crate::params::{Layout, Role, TaskForm, Values};

/// `k_t(p,q) = exp(-½‖φ_p − φ_q‖²)` over feature vectors (thesis §2.3.2).
pub fn features_matrix(features: &[Vec<f64>]) -> Mat<f64> {
    let m = features.len();
    Mat::from_fn(m, m, |p, q| {
        let d2: f64 = features[p]
            .iter()
            .zip(&features[q])
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        (-0.5 * d2).exp()
    })
}

/// The descriptor part of `k_t`: `exp(-½ Σ_a (z_a − z'_a)²/ρ_a²)` over task attributes.
#[track_caller]
pub fn descriptor_similarity(a: &[f64], b: &[f64], lengthscales: &[f64]) -> f64 {
    assert_eq!(a.len(), lengthscales.len(), "attribute count mismatch");
    assert_eq!(b.len(), lengthscales.len(), "attribute count mismatch");
    let d2: f64 = a
        .iter()
        .zip(b)
        .zip(lengthscales)
        .map(|((p, q), r)| ((p - q) / r).powi(2))
        .sum();
    (-0.5 * d2).exp()
}

/// `K_t` of `descriptors`: SE over attributes times the optional extra-features kernel.
pub fn descriptors_matrix(
    attributes: &[Vec<f64>],
    lengthscales: &[f64],
    extra_features: Option<&[Vec<f64>]>,
) -> Mat<f64> {
    let m = attributes.len();
    let feat = extra_features.map(features_matrix);
    Mat::from_fn(m, m, |p, q| {
        let k = descriptor_similarity(&attributes[p], &attributes[q], lengthscales);
        feat.as_ref().map_or(k, |f| k * f[(p, q)])
    })
}

/// `∂L/∂φ` (`M × D_φ`) of an SE-features factor of `K_t`, `∂K_t[p,b]/∂φ_p = −K_t[p,b](φ_p − φ_b)`
/// (`kt` the whole `K_t`, of which the features kernel is a factor): with `G_t` symmetric,
/// `∂L/∂φ_p = −2 Σ_b G_t[p,b] K_t[p,b] (φ_p − φ_b)`.
fn features_gradient(phi: &Mat<f64>, kt: &Mat<f64>, gt: &Mat<f64>) -> Mat<f64> {
    let (m, dim) = (phi.nrows(), phi.ncols());
    Mat::from_fn(m, dim, |p, k| {
        -2.0 * (0..m)
            .map(|b| gt[(p, b)] * kt[(p, b)] * (phi[(p, k)] - phi[(b, k)]))
            .sum::<f64>()
    })
}

/// The task-kernel part of `∂L/∂θ`: one value per layout entry (0 for non-task entries), given
/// the symmetric `G_t`, `K_t` and the decoded values.
pub(crate) fn gradient(
    layout: &Layout,
    values: &Values,
    attributes: &[Vec<f64>],
    kt: &Mat<f64>,
    gt: &Mat<f64>,
) -> Result<Vec<f64>, GpError> {
    let m = kt.nrows();
    let mut d_features = None;
    let mut d_factor = None;
    let mut d_raw = None;
    let mut d_descriptor = None;
    match layout.task {
        TaskForm::Ones => {}
        TaskForm::Features { .. } => {
            d_features = values
                .features
                .as_ref()
                .map(|f| features_gradient(f, kt, gt));
        }
        TaskForm::Cholesky { .. } => {
            let (w, kappa) = values.factor.as_ref().expect("cholesky values");
            // B = WWᵀ + diag κ: ∂L/∂W = (G_t + G_tᵀ) W, ∂L/∂log κ_p = κ_p G_t[p,p].
            let dw = (gt + gt.transpose()) * w;
            let dk: Vec<f64> = (0..m).map(|p| kappa[p] * gt[(p, p)]).collect();
            d_factor = Some((dw, dk));
        }
        TaskForm::NearestSpd => {
            let s = values.raw.as_ref().expect("nearest_spd values");
            d_raw = Some(nearest_spd_gradient(
                s.as_ref(),
                NEAREST_SPD_FLOOR,
                gt.as_ref(),
            )?);
        }
        TaskForm::Descriptors { .. } => {
            let rho = values
                .descriptor_lengthscales
                .as_ref()
                .expect("descriptor values");
            // ∂K_t[p,q]/∂log ρ_a = K_t[p,q] (z_pa − z_qa)² / ρ_a².
            let d: Vec<f64> = (0..rho.len())
                .map(|a| {
                    let mut s = 0.0;
                    for p in 0..m {
                        for q in 0..m {
                            let z = (attributes[p][a] - attributes[q][a]) / rho[a];
                            s += gt[(p, q)] * kt[(p, q)] * z * z;
                        }
                    }
                    s
                })
                .collect();
            d_descriptor = Some(d);
            d_features = values
                .features
                .as_ref()
                .map(|f| features_gradient(f, kt, gt));
        }
    }
    Ok(layout
        .entries
        .iter()
        .map(|e| match e.role {
            Role::Feature(p, k) => d_features.as_ref().map_or(0.0, |d| d[(p, k)]),
            Role::Factor(p, k) => d_factor.as_ref().map_or(0.0, |d| d.0[(p, k)]),
            Role::Diagonal(p) => d_factor.as_ref().map_or(0.0, |d| d.1[p]),
            // S[p,q] = S[q,p] = s: both entries of the symmetric ∂L/∂S.
            Role::Raw(p, q) => d_raw.as_ref().map_or(0.0, |d| {
                if p == q {
                    d[(p, p)]
                } else {
                    d[(p, q)] + d[(q, p)]
                }
            }),
            Role::Descriptor(a) => d_descriptor.as_ref().map_or(0.0, |d| d[a]),
            _ => 0.0,
        })
        .collect())
}
