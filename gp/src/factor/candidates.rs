//! The latent covariance of one task at many points at once (docs/design.md §1.11):
//! `c_self σ_f² K_x(C, C) − Bᵀ B` with `B = F⁻¹ K_{X,C}`. A triangular factor solves `B` densely
//! (`n² N` flops) and multiplies `BᵀB` (`n N²`); a grid's chain never forms the grid's rows of `B`:
//! they have rank `n_x`, so `BᵀB = Wᵀ diag(d) W + Σ ZᵀZ` costs `n_x N²` plus the borders' `k N²`.

use faer::linalg::matmul::triangular::{BlockStructure, matmul as triangular_matmul};
use faer::{Accum, Mat, MatRef, Par};

use super::FactoredGp;
use crate::kernel::input::{cross, gram_lower_threads, scale_inputs};

impl FactoredGp {
    /// The latent covariance (normalized units, `N × N`, its lower triangle) at normalized points `x` of a
    /// task with task-kernel row `c` and self-similarity `c_self`; the `N³`-free products on `par`.
    pub(crate) fn candidate_covariance(
        &self,
        c: &[f64],
        c_self: f64,
        x: &[f64],
        par: Par,
    ) -> Mat<f64> {
        let dim = self.data.dim();
        let star = scale_inputs(self.spec.kernel, &self.h.lengthscales, x, dim);
        // The prior on the lower triangle only: half the kernel values.
        let mut cov = gram_lower_threads(self.spec.kernel, &star, dim, 1);
        let prior = c_self * self.h.signal_variance;
        for j in 0..cov.ncols() {
            cov.col_as_slice_mut(j)[j..]
                .iter_mut()
                .for_each(|v| *v *= prior);
        }
        match self.structured_cross(c, &star, par) {
            Some((w, rest)) => {
                subtract_gram(&mut cov, w.as_ref(), par);
                for z in &rest {
                    subtract_gram(&mut cov, z.as_ref(), par);
                }
            }
            None => {
                let mut b = self.cross_rows(c, &star, 0..self.len());
                self.l.solve_lower_in_place(b.as_mut());
                subtract_gram(&mut cov, b.as_ref(), par);
            }
        }
        cov
    }

    /// For a grid's chain: `diag(√d) W` and the borders' blocks of `B` (see the module docs), at
    /// the points `star` scaled by the length scales.
    fn structured_cross(
        &self,
        c: &[f64],
        star: &[f64],
        par: Par,
    ) -> Option<(Mat<f64>, Vec<Mat<f64>>)> {
        let (nx, m) = self.l.grid_shape()?;
        let dim = self.data.dim();
        // The grid's vectors are the first task's block of rows.
        let kx = cross(self.spec.kernel, &self.scaled[..nx * dim], star, dim);
        let tasks = self.data.tasks();
        let cg: Vec<f64> = (0..m)
            .map(|a| self.h.signal_variance * c[tasks[a * nx]])
            .collect();
        let rest = self.cross_rows(c, star, nx * m..self.len());
        let solved = self.l.solve_cross(kx.as_ref(), &cg, rest.as_ref(), par)?;
        let mut w = solved.w;
        for i in 0..nx {
            let d: f64 = (0..m).map(|b| solved.g[(i, b)].powi(2)).sum();
            let s = d.sqrt();
            for j in 0..w.ncols() {
                w[(i, j)] *= s;
            }
        }
        Some((w, solved.rest))
    }
}

/// `cov ← cov − bᵀ b` on the lower triangle.
fn subtract_gram(cov: &mut Mat<f64>, b: MatRef<'_, f64>, par: Par) {
    if b.nrows() == 0 {
        return;
    }
    triangular_matmul(
        cov.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Add,
        b.transpose(),
        BlockStructure::Rectangular,
        b,
        BlockStructure::Rectangular,
        -1.0,
        par,
    );
}
