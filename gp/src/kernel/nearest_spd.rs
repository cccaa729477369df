//! The nearest symmetric positive definite matrix (Higham 1988, "Computing a nearest symmetric
//! positive semidefinite matrix", Linear Algebra Appl. 103), for `free_form` with
//! `parametrization: "nearest_spd"` (thesis §2.3.1).
//!
//! For a symmetric `S = U Λ Uᵀ` the Frobenius-nearest symmetric positive semidefinite matrix is
//! `(S + H)/2` with `H` the symmetric polar factor of `S` (Higham's Theorem 2.1), which equals
//! `U max(Λ, 0) Uᵀ`. We clip at a small positive `floor` instead of 0 so the result is definite:
//! `X = U max(Λ, floor) Uᵀ`; with `floor = 0` it is Higham's matrix exactly.
//!
//! Gradient: the exact (almost-everywhere) derivative of this spectral function by the
//! Daleckii–Krein formula `dX = U (Γ ⊙ (Uᵀ dS U)) Uᵀ`, `Γ_ij = (f(λ_i) − f(λ_j))/(λ_i − λ_j)`,
//! `Γ_ii = f'(λ_i)`, `f(λ) = max(λ, floor)`. It is not differentiable where an eigenvalue
//! crosses the floor.

use faer::{Mat, MatRef, Side};

use crate::error::GpError;

/// The eigenvalue floor used by `free_form`/`nearest_spd` (normalized units, where `B`'s
/// entries are of order one).
pub const NEAREST_SPD_FLOOR: f64 = 1e-6;

/// Eigenvalues below this relative gap are treated as equal in the Daleckii–Krein quotient.
const EQUAL_EIGENVALUES: f64 = 1e-12;

struct Spectrum {
    u: Mat<f64>,
    lambda: Vec<f64>,
}

fn spectrum(s: MatRef<'_, f64>) -> Result<Spectrum, GpError> {
    let sym = Mat::from_fn(s.nrows(), s.ncols(), |i, j| 0.5 * (s[(i, j)] + s[(j, i)]));
    let eig = sym
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| GpError::NotPositiveDefinite { jitter: 0.0 })?;
    let lambda = (0..s.nrows()).map(|i| eig.S()[i]).collect();
    Ok(Spectrum {
        u: eig.U().to_owned(),
        lambda,
    })
}

/// `U diag(f) Uᵀ`.
fn recompose(u: &Mat<f64>, f: &[f64]) -> Mat<f64> {
    let m = u.nrows();
    Mat::from_fn(m, m, |i, j| {
        (0..m).map(|k| u[(i, k)] * f[k] * u[(j, k)]).sum::<f64>()
    })
}

/// The nearest symmetric matrix to `s` (its symmetric part) with all eigenvalues `≥ floor`.
/// Errors only when the eigendecomposition fails (non-finite input).
pub fn nearest_spd(s: MatRef<'_, f64>, floor: f64) -> Result<Mat<f64>, GpError> {
    let sp = spectrum(s)?;
    let f: Vec<f64> = sp.lambda.iter().map(|&l| l.max(floor)).collect();
    Ok(recompose(&sp.u, &f))
}

/// `∂L/∂S` (symmetric) for `X = nearest_spd(S, floor)` given `gx = ∂L/∂X` (symmetrized first).
pub fn nearest_spd_gradient(
    s: MatRef<'_, f64>,
    floor: f64,
    gx: MatRef<'_, f64>,
) -> Result<Mat<f64>, GpError> {
    let m = s.nrows();
    let sp = spectrum(s)?;
    let u = &sp.u;
    let f: Vec<f64> = sp.lambda.iter().map(|&l| l.max(floor)).collect();
    let g_sym = Mat::from_fn(m, m, |i, j| 0.5 * (gx[(i, j)] + gx[(j, i)]));
    // Uᵀ G U, then ⊙ Γ, then U (·) Uᵀ.
    let ut_g_u = u.transpose() * &g_sym * u;
    let scale = sp.lambda.iter().fold(1.0_f64, |a, l| a.max(l.abs()));
    let gamma = Mat::from_fn(m, m, |i, j| {
        let (li, lj) = (sp.lambda[i], sp.lambda[j]);
        if (li - lj).abs() > EQUAL_EIGENVALUES * scale {
            (f[i] - f[j]) / (li - lj)
        } else {
            // f'(λ): 1 above the floor, 0 below (both λ's are numerically one value here).
            if 0.5 * (li + lj) > floor { 1.0 } else { 0.0 }
        }
    });
    let inner = Mat::from_fn(m, m, |i, j| gamma[(i, j)] * ut_g_u[(i, j)]);
    Ok(u * &inner * u.transpose())
}

/// Eigenvectors (columns) and ascending eigenvalues of the symmetric part of `s`.
pub(crate) fn symmetric_eigen(s: MatRef<'_, f64>) -> Result<(Mat<f64>, Vec<f64>), GpError> {
    let sp = spectrum(s)?;
    Ok((sp.u, sp.lambda))
}
