//! The log marginal likelihood and its adjoint (R&W eq. 2.30 and 5.9; docs/design.md §1.4, §1.5):
//! `L = −½ yᵀα − Σ log L_ii − n/2 log 2π`, `α = K⁻¹y`, `G = ∂L/∂K = ½(ααᵀ − K⁻¹)`.

use std::f64::consts::PI;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::inverse::{inverse, inverse_scratch};
use faer::linalg::matmul::triangular::{BlockStructure, matmul as triangular_matmul};
use faer::linalg::triangular_inverse::invert_lower_triangular;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, Par};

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

/// Overwrites the lower triangle of `l` (holding `L`) with that of `K⁻¹ = L⁻ᵀ L⁻¹`; `linv`
/// (`n × n`, any content) receives `L⁻¹`. Reusing `l` saves one `n × n` buffer per evaluation.
pub(crate) fn invert_in_place(l: &mut Mat<f64>, linv: &mut Mat<f64>, par: Par) {
    invert_lower_triangular(linv.as_mut(), l.as_ref(), par);
    triangular_matmul(
        l.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        linv.as_ref().transpose(),
        BlockStructure::TriangularUpper,
        linv.as_ref(),
        BlockStructure::TriangularLower,
        1.0,
        par,
    );
}

/// Value, and (if asked) the lower triangle of `G` written over the factor in `l` (returns
/// whether it was). `scratch` (`n × n`, any content) receives `L⁻¹` on the way.
pub(super) fn evaluate(
    l: &mut Mat<f64>,
    scratch: &mut Mat<f64>,
    y: &[f64],
    with_gradient: bool,
    par: Par,
) -> (f64, bool) {
    let n = y.len();
    let alpha = solve(l, y, par);
    let fit: f64 = y.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let log_det_half: f64 = (0..n).map(|i| l[(i, i)].ln()).sum();
    let value = -0.5 * fit - log_det_half - 0.5 * n as f64 * (2.0 * PI).ln();
    if !with_gradient {
        return (value, false);
    }
    invert_in_place(l, scratch, par);
    let g = l;
    for j in 0..n {
        let aj = alpha[j];
        let col = g.col_as_slice_mut(j);
        for i in j..n {
            col[i] = 0.5 * (alpha[i] * aj - col[i]);
        }
    }
    (value, true)
}
