//! The log marginal likelihood and its adjoint (R&W eq. 2.30 and 5.9; DESIGN §1):
//! `L = −½ yᵀα − Σ log L_ii − n/2 log 2π`, `α = K⁻¹y`, `G = ∂L/∂K = ½(ααᵀ − K⁻¹)`.

use std::f64::consts::PI;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::inverse::{inverse, inverse_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, Par};

/// `α = K⁻¹ y` from the lower factor (only the lower triangle of `l` is read).
pub(crate) fn solve(l: &Mat<f64>, y: &[f64], par: Par) -> Vec<f64> {
    let mut a = Mat::from_fn(y.len(), 1, |i, _| y[i]);
    solve_lower_triangular_in_place(l.as_ref(), a.as_mut(), par);
    solve_upper_triangular_in_place(l.as_ref().transpose(), a.as_mut(), par);
    a.col_as_slice(0).to_vec()
}

/// Lower triangle of `K⁻¹ = L⁻ᵀ L⁻¹` (the strict upper triangle is zero).
pub(crate) fn inverse_lower(l: &Mat<f64>, par: Par) -> Mat<f64> {
    let n = l.nrows();
    let mut out = Mat::<f64>::zeros(n, n);
    let mut mem = MemBuffer::new(inverse_scratch::<f64>(n, par));
    inverse(out.as_mut(), l.as_ref(), par, MemStack::new(&mut mem));
    out
}

/// Value and (if asked) the lower triangle of `G`, from the factor `l` of `K`.
pub(super) fn evaluate(
    l: &Mat<f64>,
    y: &[f64],
    with_gradient: bool,
    par: Par,
) -> (f64, Option<Mat<f64>>) {
    let n = y.len();
    let alpha = solve(l, y, par);
    let fit: f64 = y.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let log_det_half: f64 = (0..n).map(|i| l[(i, i)].ln()).sum();
    let value = -0.5 * fit - log_det_half - 0.5 * n as f64 * (2.0 * PI).ln();
    if !with_gradient {
        return (value, None);
    }
    let mut g = inverse_lower(l, par);
    for j in 0..n {
        let aj = alpha[j];
        let col = g.col_as_slice_mut(j);
        for i in j..n {
            col[i] = 0.5 * (alpha[i] * aj - col[i]);
        }
    }
    (value, Some(g))
}
