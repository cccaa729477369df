//! Task kernels: the `M × M` task covariance `K_t` and its gradients from the task-level adjoint
//! `G_t[a,b] = Σ_{t_i=a, t_j=b} G_ij σ_f² k_x(x_i, x_j) = ∂L/∂K_t[a,b]` (docs/design.md §1.5).
//! Nothing here touches `n × n` matrices: the reduction to `G_t` happens once, in the objective.

use faer::Mat;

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
pub fn features_gradient(phi: &Mat<f64>, kt: &Mat<f64>, gt: &Mat<f64>) -> Mat<f64> {
    let (m, dim) = (phi.nrows(), phi.ncols());
    Mat::from_fn(m, dim, |p, k| {
        -2.0 * (0..m)
            .map(|b| gt[(p, b)] * kt[(p, b)] * (phi[(p, k)] - phi[(b, k)]))
            .sum::<f64>()
    })
}

/// `∂L/∂W` and `∂L/∂log κ` of `free_form` Cholesky, `B = WWᵀ + diag κ`:
/// `∂L/∂W = (G_t + G_tᵀ) W`, `∂L/∂log κ_p = κ_p G_t[p,p]`.
pub fn cholesky_gradient(w: &Mat<f64>, kappa: &[f64], gt: &Mat<f64>) -> (Mat<f64>, Vec<f64>) {
    let dw = (gt + gt.transpose()) * w;
    let dk: Vec<f64> = (0..kappa.len()).map(|p| kappa[p] * gt[(p, p)]).collect();
    (dw, dk)
}

/// `∂L/∂log ρ_a` of the descriptor factor of `K_t` (`kt` the whole `K_t`):
/// `∂K_t[p,q]/∂log ρ_a = K_t[p,q] (z_pa − z_qa)² / ρ_a²`.
pub fn descriptor_gradient(
    attributes: &[Vec<f64>],
    lengthscales: &[f64],
    kt: &Mat<f64>,
    gt: &Mat<f64>,
) -> Vec<f64> {
    let m = kt.nrows();
    (0..lengthscales.len())
        .map(|a| {
            let mut s = 0.0;
            for p in 0..m {
                for q in 0..m {
                    let z = (attributes[p][a] - attributes[q][a]) / lengthscales[a];
                    s += gt[(p, q)] * kt[(p, q)] * z * z;
                }
            }
            s
        })
        .collect()
}
