//! The latent covariance of one task at many points at once (docs/design.md §1.11):
//! `c_self σ_f² K_x(C, C) − Bᵀ B` with `B = F⁻¹ K_{X,C}`. A triangular factor solves `B` densely
//! (`n² N` flops) and multiplies `BᵀB` (`n N²`); a grid's chain never forms the grid's rows of `B`:
//! they have rank `n_x`, so `BᵀB = Wᵀ diag(d) W + Σ ZᵀZ` costs `n_x N²` plus the borders' `k N²`.
//!
//! The covariance is assembled a block of columns at a time (prior, products, then packed with its
//! column norms while the block is in cache), so its `N²/2` numbers are written to memory once.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};

use super::{FactoredGp, TaskTerms};
use crate::kernel::input::{clear_upper_registers, correlations_in_place, scale_inputs};
use crate::packed::PackedLower;
use crate::spec::DataKernel;

/// Columns assembled at a time: the block of prior and products, `(N − j₀) × BLOCK`, stays in a
/// core's cache while it is corrected, packed and its column norms taken, so the covariance is
/// written once (docs/performance.md).
const BLOCK: usize = 32;

/// A task's latent covariance at `N` points and the squared norms `‖S e_j‖²` of its columns.
pub(crate) struct CandidateCovariance {
    pub covariance: PackedLower,
    pub column_norms: Vec<f64>,
}

impl FactoredGp {
    /// The latent covariance (normalized units) at normalized points `x` of a task with terms
    /// `terms`; the `N³`-free products on `par`.
    pub(crate) fn candidate_covariance(
        &self,
        terms: &TaskTerms,
        x: &[f64],
        par: Par,
    ) -> CandidateCovariance {
        let dim = self.data.dim();
        let star = scale_inputs(self.spec.kernel, &self.h.lengthscales, x, dim);
        let structured = terms.grid.as_ref().and_then(|grid| {
            self.grid_cross(&terms.c, &star, par)
                .and_then(|parts| self.solve_grid_cross(parts.without_kx(), grid, par))
        });
        let corrections: Vec<Mat<f64>> = match structured {
            Some((w, rest)) => std::iter::once(w).chain(rest).collect(),
            None => {
                let mut b = self.cross_rows(&terms.c, &star, 0..self.len());
                self.l.solve_lower_in_place(b.as_mut());
                vec![b]
            }
        };
        let prior = terms.c_self * self.h.signal_variance;
        assemble(self.spec.kernel, &star, dim, prior, &corrections, par)
    }
}

/// `prior · K_x(C, C) − Σ_z zᵀz` over the points `star` (scaled by the length scales), block of
/// columns by block of columns.
fn assemble(
    kernel: DataKernel,
    star: &[f64],
    dim: usize,
    prior: f64,
    corrections: &[Mat<f64>],
    par: Par,
) -> CandidateCovariance {
    let n = star.len() / dim.max(1);
    // The points input by input: a column's squared distances are then one loop per input that
    // the compiler vectorizes.
    let by_input: Vec<Vec<f64>> = (0..dim)
        .map(|d| (0..n).map(|i| star[i * dim + d]).collect())
        .collect();
    let mut covariance = PackedLower::zeros(n);
    let mut column_norms = vec![0.0; n];
    let mut block = Mat::<f64>::zeros(n, BLOCK.min(n));
    clear_upper_registers();
    for j0 in (0..n).step_by(BLOCK) {
        let (rows, width) = (n - j0, BLOCK.min(n - j0));
        let mut b = block.as_mut().submatrix_mut(0, 0, rows, width);
        for c in 0..width {
            let j = j0 + c;
            let col = b
                .as_mut()
                .col_mut(c)
                .try_as_col_major_mut()
                .expect("owned matrices have contiguous columns")
                .as_slice_mut();
            col.fill(0.0);
            for xs in &by_input {
                let xj = xs[j];
                for (v, &xi) in col.iter_mut().zip(&xs[j0..]) {
                    let t = xi - xj;
                    *v += t * t;
                }
            }
            correlations_in_place(kernel, col);
            col.iter_mut().for_each(|v| *v *= prior);
        }
        for z in corrections.iter().filter(|z| z.nrows() > 0) {
            matmul(
                b.as_mut(),
                Accum::Add,
                z.subcols(j0, rows).transpose(),
                z.subcols(j0, width),
                -1.0,
                par,
            );
        }
        for c in 0..width {
            let j = j0 + c;
            // Rows j.. of column j: row c of the block on.
            let col = &b
                .as_ref()
                .col(c)
                .try_as_col_major()
                .expect("owned matrices have contiguous columns")
                .as_slice()[c..];
            covariance.column_mut(j).copy_from_slice(col);
            column_norms[j] += faer::ColRef::from_slice(col).squared_norm_l2();
            for (x, v) in column_norms[j + 1..].iter_mut().zip(&col[1..]) {
                *x += v * v;
            }
        }
    }
    CandidateCovariance {
        covariance,
        column_norms,
    }
}
