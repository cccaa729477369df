//! The cross covariance of a grid's chain with points, kept in the grid's structure
//! (docs/design.md §1.11): the grid's `n_x · M` rows of `K` are `vec(kx_j c_gᵀ)` in column `j`, so
//! only `W = U_xᵀ kx` (`n_x × N`) and the rows after the grid are formed, and `B = F⁻¹ K` has rank
//! `n_x` on the grid's rows: `BᵀB = Wᵀ diag(d) W + Σ ZᵀZ`.
//!
//! Both the candidates' covariance of `suggest` and a prediction of a known task read it: a
//! point then costs `n_x²` multiply-adds for `W = U_xᵀ kx` (and the borders' rows) instead of the
//! `n_x² M` of applying `F⁻¹` to all `n` rows; on a full factorial grid under a product kernel,
//! `W` comes from the inputs' factors for `Σ_d L_d² + n_x` (`GridFactor::project`). What depends
//! only on the task (its gains and the mean's weights) comes from its `TaskTerms`.

use faer::{ColRef, Mat, Par};

use super::task_terms::{GridTaskTerms, TaskTerms};
use super::{FactoredGp, RawPrediction};
use crate::kernel::input::{cross, scale_inputs};
use crate::kronecker::factor::GridFactor;

/// Up to this many points, a prediction on a grid's own factor forms each point's projection on
/// its own ([`FactoredGp::predict_few_on_grid`]); more share one matrix product.
const FEW_POINTS: usize = 4;

/// `K` at `N` points of a grid's chain, by its parts.
pub(super) struct GridCross {
    /// `U_xᵀ K_x(X_g, C)`, `n_x × N`: the input correlations of the grid's vectors and the points
    /// in the grid's eigenbasis.
    w: Mat<f64>,
    /// The rows after the grid, `(n − n_x M) × N`.
    rest: Mat<f64>,
    /// `K_x(X_g, C)`, when the projection formed it (a grid that is not full factorial).
    kx: Option<Mat<f64>>,
}

impl GridCross {
    /// The parts without `K_x(X_g, C)`: for a caller that does not read it, so that its memory
    /// (`n_x × N`) is not held through the solve.
    pub(super) fn without_kx(self) -> Self {
        Self { kx: None, ..self }
    }
}

impl FactoredGp {
    /// The grid's vectors (scaled by the length scales, row-major): the first task's block of rows.
    fn grid_vectors(&self, nx: usize) -> &[f64] {
        &self.scaled[..nx * self.data.dim()]
    }

    /// The parts of `K` at points `star` (scaled by the length scales) of a task with task-kernel
    /// row `c`, the projection on `par`; `None` for a triangular factor.
    pub(super) fn grid_cross(&self, c: &[f64], star: &[f64], par: Par) -> Option<GridCross> {
        let (nx, m) = self.l.grid_shape()?;
        let grid = self.grid_vectors(nx);
        let (w, kx) = self
            .l
            .with_grid(|g| g.project(self.spec.kernel, grid, star, par))?;
        let rest = self.cross_rows(c, star, nx * m..self.len());
        Some(GridCross { w, rest, kx })
    }

    /// `diag(‖gain_i‖) W` and the borders' blocks of `B = F⁻¹ K` of a task with terms `terms`,
    /// whose squared column norms sum to `diag(BᵀB)` and whose products sum to `BᵀB`.
    pub(super) fn solve_grid_cross(
        &self,
        parts: GridCross,
        terms: &GridTaskTerms,
        par: Par,
    ) -> Option<(Mat<f64>, Vec<Mat<f64>>)> {
        let solved = self
            .l
            .solve_cross(parts.w, terms.gain.as_ref(), parts.rest.as_ref(), par)?;
        let mut w = solved.w;
        for j in 0..w.ncols() {
            for (v, s) in w.col_as_slice_mut(j).iter_mut().zip(&terms.gain_norm) {
                *v *= s;
            }
        }
        Some((w, solved.rest))
    }

    /// [`FactoredGp::predict`] without the full covariance, for a grid's chain: mean
    /// `Σ_i kx_i β_i + k_restᵀ α_rest`, latent variance the prior less the squared column norms
    /// of the solved parts. `None` for a triangular factor.
    pub(super) fn predict_on_grid(
        &self,
        terms: &TaskTerms,
        noise: f64,
        x: &[f64],
    ) -> Option<RawPrediction> {
        let grid_terms = terms.grid.as_ref()?;
        let dim = self.data.dim();
        let star = scale_inputs(self.spec.kernel, &self.h.lengthscales, x, dim);
        let (nx, m) = self.l.grid_shape()?;
        if self.len() == nx * m && star.len() <= FEW_POINTS * dim {
            let c_self = terms.c_self;
            return self.l.with_grid(|grid| {
                self.predict_few_on_grid(grid, grid_terms, c_self, noise, &star)
            });
        }
        let mut parts = self.grid_cross(&terms.c, &star, Par::Seq)?;
        let nx = parts.w.nrows();
        let grid_rows = nx * grid_terms.cg.len();
        let kx = parts
            .kx
            .take()
            .unwrap_or_else(|| cross(self.spec.kernel, self.grid_vectors(nx), &star, dim));
        let p = kx.ncols();
        let mean = (0..p)
            .map(|j| {
                let on_grid: f64 = kx
                    .col_as_slice(j)
                    .iter()
                    .zip(&grid_terms.beta)
                    .map(|(k, b)| k * b)
                    .sum();
                let after: f64 = parts
                    .rest
                    .col(j)
                    .iter()
                    .zip(&self.alpha[grid_rows..])
                    .map(|(k, a)| k * a)
                    .sum();
                on_grid + after
            })
            .collect();
        let (w, rest) = self.solve_grid_cross(parts, grid_terms, Par::Seq)?;
        let prior = terms.c_self * self.h.signal_variance;
        let latent: Vec<f64> = (0..p)
            .map(|j| {
                let explained = w.col(j).squared_norm_l2()
                    + rest.iter().map(|z| z.col(j).squared_norm_l2()).sum::<f64>();
                (prior - explained).max(0.0)
            })
            .collect();
        let noisy = latent.iter().map(|s| s + noise).collect();
        Some(RawPrediction {
            mean,
            latent,
            noisy,
            covariance: None,
        })
    }

    /// [`FactoredGp::predict_on_grid`] of a few points `star` (scaled) on a factor that is the
    /// grid's alone (no rows after it): each point's `kx` and `U_xᵀ kx` in two buffers of `n_x`,
    /// the same sums as the general path's, with no matrix made.
    fn predict_few_on_grid(
        &self,
        grid: &GridFactor,
        terms: &GridTaskTerms,
        c_self: f64,
        noise: f64,
        star: &[f64],
    ) -> RawPrediction {
        let dim = self.data.dim();
        let nx = grid.points();
        let p = star.len() / dim;
        let mut buffers = vec![0.0; 2 * nx];
        let (kx, w) = buffers.split_at_mut(nx);
        let prior = c_self * self.h.signal_variance;
        let (mut mean, mut latent) = (Vec::with_capacity(p), Vec::with_capacity(p));
        for point in star.chunks_exact(dim) {
            grid.project_point(self.spec.kernel, self.grid_vectors(nx), point, kx, w);
            mean.push(kx.iter().zip(&terms.beta).map(|(k, b)| k * b).sum::<f64>());
            w.iter_mut()
                .zip(&terms.gain_norm)
                .for_each(|(v, s)| *v *= s);
            let explained = ColRef::from_slice(w).squared_norm_l2();
            latent.push((prior - explained).max(0.0));
        }
        let noisy = latent.iter().map(|s| s + noise).collect();
        RawPrediction {
            mean,
            latent,
            noisy,
            covariance: None,
        }
    }
}
