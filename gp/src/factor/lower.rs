//! The lower Cholesky factor `L` of a training covariance, shared between a model and the children
//! adapted from it.
//!
//! A child made from `k` new rows has the factor `[L₁₁ 0; Vᵀ L₂₂]`: its parent's `L₁₁` bordered by
//! the new rows (docs/design.md §1.2, "the bordered factor"). Copying `L₁₁` into a fresh
//! `(n + k)²` matrix costs more than the whole Schur step of an adaptation at `n` in the thousands
//! (most of it page faults on memory that a cache of models then keeps), so a child keeps the
//! border and a reference to its parent's factor instead. Triangular solves and the
//! log-determinant run through the border (`O(n²)` on the parent, as on a dense factor); code that
//! needs the dense matrix asks for it with [`LowerFactor::dense`], which assembles it once, and
//! from then on the border and the parent reference are dropped.
//!
//! When the rows hold a grid (docs/design.md §1.10) the root is the grid block's factor in its
//! eigenbasis, `F` with `F Fᵀ = K_gg` ([`GridFactor`]), and the rows off the grid border it. `F`
//! is not triangular, so such a chain never trades its structure for the dense matrix: its solves
//! always run through the grid and the borders ([`LowerFactor::triangular`] says which kind a
//! factor is), and [`LowerFactor::dense`] only assembles the matrix for a caller that wants to
//! see it.

use std::sync::{Arc, Mutex, OnceLock};

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::kronecker::factor::GridFactor;

/// The new rows of a bordered factor.
#[derive(Debug)]
struct Border {
    parent: Arc<LowerFactor>,
    /// `L₂₁ᵀ`, `n × k`.
    v: Mat<f64>,
    /// `L₂₂`, `k × k` lower.
    l22: Mat<f64>,
}

/// `F⁻¹ K` of a grid's chain ([`LowerFactor::solve_cross`]) for a task with gains `gain`
/// ([`LowerFactor::grid_gain`]): the grid's rows `(b, i)` are `gain[i, b] · w[i, ·]`, the rows
/// after them the blocks of `rest` in order, so that
/// `(F⁻¹ K)ᵀ(F⁻¹ K) = wᵀ diag(Σ_b gain[·, b]²) w + Σ_r rᵀ r`.
#[derive(Debug)]
pub(crate) struct SolvedCross {
    /// `U_xᵀ kx`, `n_x × N`.
    pub w: Mat<f64>,
    /// `N` columns of each border's rows, root first.
    pub rest: Vec<Mat<f64>>,
}

/// A factor `F` with `F Fᵀ = K`: lower-triangular (dense or bordered), or a grid block's
/// eigenbasis factor and its borders (see the module docs).
#[derive(Debug)]
pub(crate) struct LowerFactor {
    n: usize,
    dense: OnceLock<Mat<f64>>,
    /// `Some` until the dense matrix is assembled (of a triangular chain; always, of a grid's).
    border: Mutex<Option<Arc<Border>>>,
    /// The root of a grid's chain.
    grid: Option<GridFactor>,
    /// Whether the chain's root is triangular (dense), not a grid's.
    triangular: bool,
}

impl LowerFactor {
    /// A dense factor (only its lower triangle is read).
    pub fn from_dense(l: Mat<f64>) -> Arc<Self> {
        Arc::new(Self {
            n: l.nrows(),
            dense: OnceLock::from(l),
            border: Mutex::new(None),
            grid: None,
            triangular: true,
        })
    }

    /// The factor of a grid block.
    pub fn from_grid(grid: GridFactor) -> Arc<Self> {
        Arc::new(Self {
            n: grid.len(),
            dense: OnceLock::new(),
            border: Mutex::new(None),
            grid: Some(grid),
            triangular: false,
        })
    }

    /// Whether this is a lower-triangular factor (not a grid's chain): only then are its
    /// entries above the diagonal zero and its dense matrix usable by triangular solves.
    pub fn triangular(&self) -> bool {
        self.triangular
    }

    /// `[parent 0; vᵀ l22]`, without copying `parent`.
    pub fn bordered(parent: Arc<LowerFactor>, v: Mat<f64>, l22: Mat<f64>) -> Arc<Self> {
        assert!(
            v.nrows() == parent.len() && v.ncols() == l22.nrows() && l22.nrows() == l22.ncols(),
            "a border is n × k beside a k × k block"
        );
        let triangular = parent.triangular;
        Arc::new(Self {
            n: parent.len() + l22.nrows(),
            dense: OnceLock::new(),
            border: Mutex::new(Some(Arc::new(Border { parent, v, l22 }))),
            grid: None,
            triangular,
        })
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Numbers a grid's chain holds (its root's eigenbases and every border), for memory bounds.
    pub fn structured_len(&self) -> usize {
        if let Some(grid) = &self.grid {
            return grid.stored_len();
        }
        let border = self
            .border
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone();
        match border {
            Some(b) => b.parent.structured_len() + b.v.nrows() * b.v.ncols() + b.l22.nrows().pow(2),
            None => self.n * self.n,
        }
    }

    /// The border, while the dense matrix has not been assembled (of a grid's chain: always).
    fn border(&self) -> Option<Arc<Border>> {
        if self.triangular && self.dense.get().is_some() {
            return None;
        }
        self.border
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
    }

    /// The dense `n × n` factor, assembled on first use (strict upper triangle zero when
    /// [`LowerFactor::triangular`]).
    pub fn dense(&self) -> MatRef<'_, f64> {
        let l = self.dense.get_or_init(|| {
            if let Some(grid) = &self.grid {
                return grid.dense();
            }
            let b = self
                .border()
                .expect("a factor without a dense matrix has a border");
            let (np, k) = (b.parent.len(), b.l22.nrows());
            let parent = b.parent.dense();
            let mut l = Mat::<f64>::zeros(self.n, self.n);
            // The strict upper triangles are zero in both.
            l.as_mut().submatrix_mut(0, 0, np, np).copy_from(parent);
            l.as_mut()
                .submatrix_mut(np, 0, k, np)
                .copy_from(b.v.transpose());
            l.as_mut()
                .submatrix_mut(np, np, k, k)
                .copy_from(b.l22.as_ref());
            l
        });
        // The border's parent reference kept the parent's factor alive; the dense copy replaces it
        // (a grid's chain keeps solving through its structure).
        if self.triangular {
            self.border
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .take();
        }
        l.as_ref()
    }

    /// `Σ log L_ii`, i.e. `½ log det K`.
    pub fn log_det(&self) -> f64 {
        if let Some(grid) = &self.grid {
            return grid.half_log_det();
        }
        match self.border() {
            Some(b) => {
                b.parent.log_det() + (0..b.l22.nrows()).map(|i| b.l22[(i, i)].ln()).sum::<f64>()
            }
            None => {
                let l = self.dense();
                (0..self.n).map(|i| l[(i, i)].ln()).sum()
            }
        }
    }

    /// `b ← L⁻¹ b` for `b` of `n × p`.
    pub fn solve_lower_in_place(&self, mut b: MatMut<'_, f64>) {
        if let Some(grid) = &self.grid {
            return grid.solve_lower_in_place(b, Par::Seq);
        }
        match self.border() {
            Some(border) => {
                let np = border.parent.len();
                let (mut top, mut bottom) = b.as_mut().split_at_row_mut(np);
                border.parent.solve_lower_in_place(top.as_mut());
                matmul(
                    bottom.as_mut(),
                    Accum::Add,
                    border.v.transpose(),
                    top.as_ref(),
                    -1.0,
                    Par::Seq,
                );
                solve_lower_triangular_in_place(border.l22.as_ref(), bottom, Par::Seq);
            }
            None => solve_lower_triangular_in_place(self.dense(), b, Par::Seq),
        }
    }

    /// `b ← L⁻ᵀ b` for `b` of `n × p`.
    pub fn solve_upper_in_place(&self, mut b: MatMut<'_, f64>) {
        if let Some(grid) = &self.grid {
            return grid.solve_upper_in_place(b, Par::Seq);
        }
        match self.border() {
            Some(border) => {
                let np = border.parent.len();
                let (mut top, mut bottom) = b.as_mut().split_at_row_mut(np);
                solve_upper_triangular_in_place(border.l22.transpose(), bottom.as_mut(), Par::Seq);
                matmul(
                    top.as_mut(),
                    Accum::Add,
                    border.v.as_ref(),
                    bottom.as_ref(),
                    -1.0,
                    Par::Seq,
                );
                border.parent.solve_upper_in_place(top);
            }
            None => solve_upper_triangular_in_place(self.dense().transpose(), b, Par::Seq),
        }
    }

    /// `f` of a grid's chain's root; `None` for a triangular factor.
    pub fn with_grid<R>(&self, f: impl FnOnce(&GridFactor) -> R) -> Option<R> {
        if let Some(grid) = &self.grid {
            return Some(f(grid));
        }
        if self.triangular {
            return None;
        }
        self.border()?.parent.with_grid(f)
    }

    /// `(n_x, M)` of a grid's chain's root: its first `n_x · M` rows are the grid's.
    pub fn grid_shape(&self) -> Option<(usize, usize)> {
        if let Some(grid) = &self.grid {
            return Some((grid.points(), grid.tasks()));
        }
        if self.triangular {
            return None;
        }
        self.border()?.parent.grid_shape()
    }

    /// The gains `(Vᵀ c_g)_b / √H[i, b]` (`n_x × M`) of a task whose grid tasks' scaled
    /// task-kernel entries are `cg`: `F⁻¹ vec(kx c_gᵀ) = vec((U_xᵀ kx) ⊙ gain)`. `None` for a
    /// triangular factor.
    pub fn grid_gain(&self, cg: &[f64]) -> Option<Mat<f64>> {
        self.with_grid(|grid| {
            let z: Vec<f64> = (0..grid.tasks())
                .map(|b| (0..grid.tasks()).map(|a| grid.v[(a, b)] * cg[a]).sum())
                .collect();
            Mat::from_fn(grid.points(), grid.tasks(), |k, b| {
                z[b] * grid.inv_sqrt_h[(k, b)]
            })
        })
    }

    /// `F⁻¹ K` of a grid's chain without forming the grid's `n_x · M` rows of it (docs/design.md
    /// §1.11), for `K` whose grid rows are `vec(kx_j c_gᵀ)` in column `j`: `w = U_xᵀ kx`
    /// (`n_x × N`, [`GridFactor::project`]) of the input correlations of the grid's vectors and
    /// the `N` columns, `gain` the task's gains ([`LowerFactor::grid_gain`]); `rest`
    /// (`(n − n_x M) × N`) holds the rows after the grid. `None` for a triangular factor.
    pub fn solve_cross(
        &self,
        w: Mat<f64>,
        gain: MatRef<'_, f64>,
        rest: MatRef<'_, f64>,
        par: Par,
    ) -> Option<SolvedCross> {
        if self.grid.is_some() {
            // F⁻¹ vec(kx_j c_gᵀ) = vec((U_xᵀ kx_j)(Vᵀ c_g)ᵀ ⊘ √H): the gains hold the second factor.
            return Some(SolvedCross {
                w,
                rest: Vec::new(),
            });
        }
        if self.triangular {
            return None;
        }
        let border = self.border()?;
        let k = border.l22.nrows();
        let above = rest.nrows() - k;
        let mut solved = border
            .parent
            .solve_cross(w, gain, rest.subrows(0, above), par)?;
        // [F₁₁ 0; Vᵀ L₂₂]⁻¹: the new rows are L₂₂⁻¹ (K₂ − Vᵀ F₁₁⁻¹ K₁).
        let mut bottom = rest.subrows(above, k).to_owned();
        let (nx, m) = (gain.nrows(), gain.ncols());
        let v = &border.v;
        // Vᵀ of the grid's rows `(b, i) ↦ gain[i, b] w[i, ·]` is Yᵀ w with
        // Y[i, l] = Σ_b V[(b, i), l] gain[i, b].
        let y = Mat::from_fn(nx, k, |i, l| {
            (0..m)
                .map(|b| v[(b * nx + i, l)] * gain[(i, b)])
                .sum::<f64>()
        });
        matmul(
            bottom.as_mut(),
            Accum::Add,
            y.transpose(),
            solved.w.as_ref(),
            -1.0,
            par,
        );
        let mut offset = nx * m;
        for z in &solved.rest {
            matmul(
                bottom.as_mut(),
                Accum::Add,
                v.subrows(offset, z.nrows()).transpose(),
                z.as_ref(),
                -1.0,
                par,
            );
            offset += z.nrows();
        }
        solve_lower_triangular_in_place(border.l22.as_ref(), bottom.as_mut(), par);
        solved.rest.push(bottom);
        Some(solved)
    }

    /// `K⁻¹ b = L⁻ᵀ L⁻¹ b`.
    pub fn solve_k(&self, b: &[f64]) -> Vec<f64> {
        let mut x = Mat::from_fn(b.len(), 1, |i, _| b[i]);
        self.solve_lower_in_place(x.as_mut());
        self.solve_upper_in_place(x.as_mut());
        (0..b.len()).map(|i| x[(i, 0)]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A well-conditioned random lower factor.
    fn lower(n: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        Mat::from_fn(n, n, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => 1.0 + next().abs(),
            std::cmp::Ordering::Greater => 0.3 * next(),
        })
    }

    /// A factor bordered twice (`n = 7 + 3 + 2`) and the same matrix dense.
    fn two_levels() -> (Arc<LowerFactor>, Mat<f64>) {
        let full = lower(12, 3);
        let root = LowerFactor::from_dense(full.as_ref().submatrix(0, 0, 7, 7).to_owned());
        let border = |first: usize, k: usize| {
            (
                full.as_ref()
                    .submatrix(first, 0, k, first)
                    .transpose()
                    .to_owned(),
                full.as_ref().submatrix(first, first, k, k).to_owned(),
            )
        };
        let (v1, l1) = border(7, 3);
        let child = LowerFactor::bordered(root, v1, l1);
        let (v2, l2) = border(10, 2);
        (LowerFactor::bordered(child, v2, l2), full)
    }

    fn max_diff(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
        let mut d: f64 = 0.0;
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                d = d.max((a[(i, j)] - b[(i, j)]).abs());
            }
        }
        d
    }

    #[test]
    fn bordered_solves_and_log_det_equal_the_dense_factor() {
        let (bordered, full) = two_levels();
        let rhs = Mat::from_fn(12, 3, |i, j| (i as f64 * 0.7 + j as f64).sin());

        let mut lower_b = rhs.clone();
        bordered.solve_lower_in_place(lower_b.as_mut());
        let mut lower_d = rhs.clone();
        solve_lower_triangular_in_place(full.as_ref(), lower_d.as_mut(), Par::Seq);
        assert!(max_diff(lower_b.as_ref(), lower_d.as_ref()) < 1e-12);

        let mut upper_b = rhs.clone();
        bordered.solve_upper_in_place(upper_b.as_mut());
        let mut upper_d = rhs.clone();
        solve_upper_triangular_in_place(full.transpose(), upper_d.as_mut(), Par::Seq);
        assert!(max_diff(upper_b.as_ref(), upper_d.as_ref()) < 1e-12);

        let log_det: f64 = (0..12).map(|i| full[(i, i)].ln()).sum();
        assert!((bordered.log_det() - log_det).abs() < 1e-12);

        // L (L⁻¹ b) = b, checked by multiplying back with the dense matrix.
        let back = &full * &lower_b;
        assert!(max_diff(back.as_ref(), rhs.as_ref()) < 1e-12);
    }

    #[test]
    fn the_assembled_matrix_is_the_dense_factor_and_drops_the_border() {
        let (bordered, full) = two_levels();
        assert!(bordered.border().is_some());
        assert_eq!(max_diff(bordered.dense(), full.as_ref()), 0.0);
        assert!(bordered.border().is_none());
        // Solves keep working on the dense copy.
        let x = bordered.solve_k(&[1.0; 12]);
        let k = &full * full.transpose();
        let kx = &k * Mat::from_fn(12, 1, |i, _| x[i]);
        assert!((0..12).all(|i| (kx[(i, 0)] - 1.0).abs() < 1e-10));
    }
}
