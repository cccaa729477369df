//! The grid block of a training covariance in its eigenbasis (docs/design.md §1.10):
//! `K_gg = σ_f² K_t ⊗ K_x + Σ ⊗ I = (Σ^½ ⊗ I)(U_t ⊗ U_x)(Λ_t ⊗ Λ_x + I)(U_t ⊗ U_x)ᵀ(Σ^½ ⊗ I)`
//! with `U_t Λ_t U_tᵀ = σ_f² Σ^-½ K_t Σ^-½` (`M × M`, `Σ` the grid tasks' noise variances) and
//! `U_x Λ_x U_xᵀ = K_x` (`n_x × n_x`, unit signal).
//!
//! A vector on the grid is an `n_x × M` matrix `X` (column `a` task `a`'s values; its column-major
//! `vec` is the task-major row order), and `(A ⊗ B) vec(X) = vec(B X Aᵀ)`. With `V = Σ^-½ U_t` and
//! `H[i, b] = λx_i λt_b + 1`, the factor `F = (Σ^½ ⊗ I)(U_t ⊗ U_x) diag(H)^½` (`K_gg = F Fᵀ`, not
//! triangular) has `F⁻¹ vec(X) = vec((U_xᵀ X V) ⊘ √H)` and `F⁻ᵀ vec(Z) = vec(U_x (Z ⊘ √H) Vᵀ)`, and
//! `log det K_gg = n_x Σ_a log σ²_a + Σ log H`: no `n × n` matrix anywhere.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use super::projection::RowMajor;
use crate::error::GpError;
use crate::kernel::input::{correlation, cross, cross_into};
use crate::spec::DataKernel;

/// `K_gg` in its eigenbasis (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct GridFactor {
    /// `U_x`, `n_x × n_x`.
    pub ux: Mat<f64>,
    /// `λx` (clamped at 0: `K_x` is positive semi-definite, rounding makes tiny ones negative).
    pub lx: Vec<f64>,
    /// `V = Σ^-½ U_t`, `M × M`.
    pub v: Mat<f64>,
    /// `λt` (clamped at 0).
    pub lt: Vec<f64>,
    /// `Σ`: the grid tasks' noise variances.
    pub noise: Vec<f64>,
    /// `1/√H[i, b]`, `n_x × M`: kept because each prediction scales by it, and the square roots
    /// and divisions would cost more than the rest of a one-point prediction.
    pub inv_sqrt_h: Mat<f64>,
    /// How one point is projected onto `U_x`: by the inputs' factors on a full factorial grid
    /// under a product kernel, else from a copy of `U_x` by rows.
    projection: PointProjection,
}

/// See [`GridFactor::project_point`].
#[derive(Debug, Clone)]
enum PointProjection {
    Rows(RowMajor),
    Product(ProductBasis),
}

/// `U_x[i, k] = Π_d U_d[l_id, k_d]` of a full factorial grid (see [`InputCorrelation::Product`]),
/// kept by its factors: `U_xᵀ k_x(X_g, c)` is then `⊗_d U_dᵀ k_d(c_d)`, `Σ_d L_d² + n_x`
/// multiply-adds a point instead of `n_x²`.
#[derive(Debug, Clone)]
struct ProductBasis {
    /// Each input's levels (scaled by the length scales).
    levels: Vec<Vec<f64>>,
    /// `U_d` per input, `L_d × L_d`.
    bases: Vec<Mat<f64>>,
}

/// The buffers of [`ProductBasis::project`]: each input's projection, and one input's
/// correlations.
struct ProductScratch {
    projected: Vec<Vec<f64>>,
    values: Vec<f64>,
}

impl ProductBasis {
    fn scratch(&self) -> ProductScratch {
        ProductScratch {
            projected: self.levels.iter().map(|l| vec![0.0; l.len()]).collect(),
            values: Vec::new(),
        }
    }

    /// `U_xᵀ K_x(X_g, c)` of one point `c` into `col` (`n_x`): `⊗_d U_dᵀ k_d(c_d)`.
    fn project(
        &self,
        kernel: DataKernel,
        c: &[f64],
        scratch: &mut ProductScratch,
        col: &mut [f64],
    ) {
        let ProductScratch { projected, values } = scratch;
        for (((levels, u), out), &cd) in self
            .levels
            .iter()
            .zip(&self.bases)
            .zip(projected.iter_mut())
            .zip(c)
        {
            values.clear();
            values.extend(levels.iter().map(|l| correlation(kernel, (l - cd).powi(2))));
            for (k, o) in out.iter_mut().enumerate() {
                *o = u.col(k).iter().zip(values.iter()).map(|(a, b)| a * b).sum();
            }
        }
        // ⊗_d, the last input fastest (the order of the combinations, `product_eigen`).
        col[0] = 1.0;
        let mut filled = 1;
        for p in projected.iter() {
            for a in (0..filled).rev() {
                let prev = col[a];
                for (k, v) in p.iter().enumerate() {
                    col[a * p.len() + k] = prev * v;
                }
            }
            filled *= p.len();
        }
    }
}

/// The eigendecomposition of a symmetric matrix (lower triangle read): `(U, λ)`, `λ` ascending and
/// clamped at 0.
fn eigen(a: MatRef<'_, f64>, par: Par) -> Result<(Mat<f64>, Vec<f64>), GpError> {
    let n = a.nrows();
    let mut full = Mat::from_fn(n, n, |i, j| if i >= j { a[(i, j)] } else { a[(j, i)] });
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let mut mem = MemBuffer::new(self_adjoint_evd_scratch::<f64>(
        n,
        ComputeEigenvectors::Yes,
        par,
        Default::default(),
    ));
    self_adjoint_evd(
        full.as_mut().as_ref(),
        s.as_mut(),
        Some(u.as_mut()),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|_| GpError::NotPositiveDefinite { jitter: 0.0 })?;
    drop(full);
    let lambda = (0..n).map(|i| s[i].max(0.0)).collect();
    Ok((u, lambda))
}

/// `K_x` of the grid's vectors, as the factor needs it.
pub(crate) enum InputCorrelation<'a> {
    /// `K_x` itself (`n_x × n_x`, lower triangle read).
    Dense(MatRef<'a, f64>),
    /// A full factorial grid under a kernel that is a product over inputs (`se`, `se_ard`):
    /// `K_x[i, j] = Π_d K_d[l_id, l_jd]`, a Kronecker product up to the order of the vectors, whose
    /// eigenvectors are the products of the `K_d`'s (`L_d × L_d`): an `n_x³` eigendecomposition
    /// becomes `D` tiny ones.
    Product {
        /// `K_d` per input.
        factors: &'a [Mat<f64>],
        /// The level of every vector in every input, row-major `n_x × D`.
        index: &'a [usize],
        /// Each input's levels, scaled by the length scales: `K_d[a, b]` is the kernel's
        /// correlation at their squared distance.
        levels: &'a [Vec<f64>],
    },
}

/// The eigendecomposition of a product `K_x` (see [`InputCorrelation::Product`]): eigenvector `k`
/// of the combination `(k_1, …, k_D)` (the last input fastest) has entries
/// `U_x[i, k] = Π_d U_d[l_id, k_d]` and eigenvalue `Π_d λ_d[k_d]`.
#[allow(clippy::type_complexity)]
fn product_eigen(
    factors: &[Mat<f64>],
    index: &[usize],
) -> Result<(Mat<f64>, Vec<f64>, Vec<Mat<f64>>), GpError> {
    let dim = factors.len();
    let parts = factors
        .iter()
        .map(|k| eigen(k.as_ref(), Par::Seq))
        .collect::<Result<Vec<_>, _>>()?;
    let nx = index.len() / dim;
    let sizes: Vec<usize> = factors.iter().map(|k| k.nrows()).collect();
    let combination = |mut k: usize| {
        let mut levels = vec![0; dim];
        for d in (0..dim).rev() {
            levels[d] = k % sizes[d];
            k /= sizes[d];
        }
        levels
    };
    let combinations: Vec<Vec<usize>> = (0..nx).map(combination).collect();
    let lambda = combinations
        .iter()
        .map(|c| c.iter().zip(&parts).map(|(&k, p)| p.1[k]).product())
        .collect();
    let u = Mat::from_fn(nx, nx, |i, k| {
        let levels = &index[i * dim..(i + 1) * dim];
        (0..dim)
            .map(|d| parts[d].0[(levels[d], combinations[k][d])])
            .product()
    });
    Ok((u, lambda, parts.into_iter().map(|(u, _)| u).collect()))
}

impl GridFactor {
    /// The factor of `σ_f² K_t ⊗ K_x + Σ ⊗ I`, `kt` (`M × M`) read in its lower triangle, `noise`
    /// the `M` variances.
    pub fn new(
        kx: InputCorrelation<'_>,
        kt: MatRef<'_, f64>,
        signal_variance: f64,
        noise: &[f64],
        par: Par,
    ) -> Result<Self, GpError> {
        let m = kt.nrows();
        assert_eq!(noise.len(), m, "one noise variance per grid task");
        let inv_sd: Vec<f64> = noise.iter().map(|s| 1.0 / s.sqrt()).collect();
        let whitened = Mat::from_fn(m, m, |a, b| {
            let (i, j) = if a >= b { (a, b) } else { (b, a) };
            signal_variance * inv_sd[a] * inv_sd[b] * kt[(i, j)]
        });
        let (ut, lt) = eigen(whitened.as_ref(), Par::Seq)?;
        let (ux, lx, projection) = match kx {
            InputCorrelation::Dense(kx) => {
                let (ux, lx) = eigen(kx, par)?;
                let rows = RowMajor::new(ux.as_ref());
                (ux, lx, PointProjection::Rows(rows))
            }
            InputCorrelation::Product {
                factors,
                index,
                levels,
            } => {
                let (ux, lx, bases) = product_eigen(factors, index)?;
                let basis = ProductBasis {
                    levels: levels.to_vec(),
                    bases,
                };
                (ux, lx, PointProjection::Product(basis))
            }
        };
        let v = Mat::from_fn(m, m, |a, b| inv_sd[a] * ut[(a, b)]);
        let inv_sqrt_h = Mat::from_fn(lx.len(), lt.len(), |i, b| {
            1.0 / (lx[i] * lt[b] + 1.0).sqrt()
        });
        Ok(Self {
            ux,
            lx,
            v,
            lt,
            noise: noise.to_vec(),
            inv_sqrt_h,
            projection,
        })
    }

    /// `U_xᵀ K_x(X_g, C)` (`n_x × N`) at the row-major points `star` (scaled by the length
    /// scales) under `kernel`, the grid's vectors `grid` (row-major, scaled likewise): by the
    /// inputs' factors on a full factorial grid (the kernel then is a product over inputs), else
    /// by `n_x² N` multiply-adds on `par` from `K_x(X_g, C)`, which it then also returns (a
    /// prediction's mean reads it).
    pub fn project(
        &self,
        kernel: DataKernel,
        grid: &[f64],
        star: &[f64],
        par: Par,
    ) -> (Mat<f64>, Option<Mat<f64>>) {
        let PointProjection::Product(basis) = &self.projection else {
            let dim = grid.len() / self.points();
            let kx = cross(kernel, grid, star, dim);
            let mut w = Mat::<f64>::zeros(self.points(), kx.ncols());
            matmul(
                w.as_mut(),
                Accum::Replace,
                self.ux.transpose(),
                kx.as_ref(),
                1.0,
                par,
            );
            return (w, Some(kx));
        };
        let dim = basis.levels.len();
        let count = star.len() / dim;
        let mut w = Mat::<f64>::zeros(self.points(), count);
        let mut scratch = basis.scratch();
        for j in 0..count {
            basis.project(
                kernel,
                &star[j * dim..(j + 1) * dim],
                &mut scratch,
                w.col_as_slice_mut(j),
            );
        }
        (w, None)
    }

    /// [`GridFactor::project`] of one point `star` into `w` (`n_x`), with `kx = K_x(X_g, star)`
    /// into `kx` (`n_x`): the same values, with no matrix made (a one-point prediction's cost
    /// is of the order of a matrix's allocation).
    pub fn project_point(
        &self,
        kernel: DataKernel,
        grid: &[f64],
        star: &[f64],
        kx: &mut [f64],
        w: &mut [f64],
    ) {
        cross_into(kernel, grid, star, star.len(), kx);
        match &self.projection {
            PointProjection::Rows(rows) => rows.transposed_product(kx, w),
            PointProjection::Product(basis) => basis.project(kernel, star, &mut basis.scratch(), w),
        }
    }

    /// `n_x`.
    pub fn points(&self) -> usize {
        self.lx.len()
    }

    /// `M`.
    pub fn tasks(&self) -> usize {
        self.lt.len()
    }

    /// Rows, `n_x · M`.
    pub fn len(&self) -> usize {
        self.points() * self.tasks()
    }

    /// Numbers held: the eigenbases (and `U_x`'s copy by rows), the eigenvalues and `1/√H`.
    pub fn stored_len(&self) -> usize {
        let (nx, m) = (self.points(), self.tasks());
        let projection = match &self.projection {
            PointProjection::Rows(rows) => rows.stored_len(),
            PointProjection::Product(_) => 0,
        };
        nx * nx + m * m + nx + 2 * m + nx * m + projection
    }

    /// `H[i, b] = λx_i λt_b + 1`.
    pub fn h(&self, i: usize, b: usize) -> f64 {
        self.lx[i] * self.lt[b] + 1.0
    }

    /// `½ log det K_gg` (the `Σ log L_ii` of a Cholesky factor).
    pub fn half_log_det(&self) -> f64 {
        let nx = self.points() as f64;
        let noise: f64 = self.noise.iter().map(|s| s.ln()).sum();
        let mut h = 0.0;
        for b in 0..self.tasks() {
            for i in 0..self.points() {
                h += self.h(i, b).ln();
            }
        }
        0.5 * (nx * noise + h)
    }

    /// `F` itself, `n × n` (for a caller that wants to see the matrix).
    pub fn dense(&self) -> Mat<f64> {
        let (nx, m) = (self.points(), self.tasks());
        // Column (b, k): σ_a² V[a, b] U_x[i, k] √H[k, b] at row (a, i).
        Mat::from_fn(nx * m, nx * m, |r, c| {
            let (a, i, b, k) = (r / nx, r % nx, c / nx, c % nx);
            self.noise[a] * self.v[(a, b)] * self.ux[(i, k)] * self.h(k, b).sqrt()
        })
    }

    /// `b ← F⁻¹ b` for `b` of `n × p` (`n` the grid's rows).
    pub fn solve_lower_in_place(&self, b: MatMut<'_, f64>, par: Par) {
        self.apply(b, par, Direction::Inverse);
    }

    /// `b ← F⁻ᵀ b`.
    pub fn solve_upper_in_place(&self, b: MatMut<'_, f64>, par: Par) {
        self.apply(b, par, Direction::InverseTranspose);
    }

    /// `K_gg⁻¹ b`.
    #[cfg(test)]
    pub fn solve_k_in_place(&self, mut b: MatMut<'_, f64>, par: Par) {
        self.solve_lower_in_place(b.as_mut(), par);
        self.solve_upper_in_place(b, par);
    }

    fn apply(&self, mut b: MatMut<'_, f64>, par: Par, direction: Direction) {
        let (nx, m) = (self.points(), self.tasks());
        assert_eq!(b.nrows(), nx * m, "a grid vector has n_x · M rows");
        let p = b.ncols();
        if p == 0 {
            return;
        }
        // Every column as an n_x × M block, side by side: one product with U_x for all.
        let mut x = Mat::<f64>::zeros(nx, m * p);
        for j in 0..p {
            for a in 0..m {
                x.col_as_slice_mut(j * m + a)
                    .iter_mut()
                    .zip(b.as_ref().col(j).subrows(a * nx, nx).iter())
                    .for_each(|(dst, src)| *dst = *src);
            }
        }
        let mut y = Mat::<f64>::zeros(nx, m * p);
        match direction {
            Direction::Inverse => {
                // (U_xᵀ X V) ⊘ √H
                matmul(
                    y.as_mut(),
                    Accum::Replace,
                    self.ux.transpose(),
                    x.as_ref(),
                    1.0,
                    par,
                );
                unstack(y.as_ref(), self.v.as_ref(), b.as_mut(), |i, bb| {
                    self.h(i, bb).sqrt()
                });
            }
            Direction::InverseTranspose => {
                // U_x (Z ⊘ √H) Vᵀ
                for j in 0..p {
                    for bb in 0..m {
                        for i in 0..nx {
                            x[(i, j * m + bb)] /= self.h(i, bb).sqrt();
                        }
                    }
                }
                matmul(
                    y.as_mut(),
                    Accum::Replace,
                    self.ux.as_ref(),
                    x.as_ref(),
                    1.0,
                    par,
                );
                unstack(y.as_ref(), self.v.transpose(), b.as_mut(), |_, _| 1.0);
            }
        }
    }
}

/// Column `j` of `b` (`n_x · M` rows) from the `j`-th `n_x × M` block of `y` times `right`
/// (`M × M`), each entry `(i, a)` of the product divided by `divisor(i, a)`.
fn unstack(
    y: MatRef<'_, f64>,
    right: MatRef<'_, f64>,
    mut b: MatMut<'_, f64>,
    divisor: impl Fn(usize, usize) -> f64,
) {
    let (nx, m) = (y.nrows(), right.ncols());
    let mut block = Mat::<f64>::zeros(nx, m);
    for j in 0..b.ncols() {
        let cols = y.subcols(j * m, m);
        matmul(block.as_mut(), Accum::Replace, cols, right, 1.0, Par::Seq);
        for a in 0..m {
            let out = b.as_mut().col_mut(j).subrows_mut(a * nx, nx);
            for (i, o) in out.iter_mut().enumerate() {
                *o = block[(i, a)] / divisor(i, a);
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Direction {
    Inverse,
    InverseTranspose,
}

#[cfg(test)]
mod tests {
    use faer::Side;

    use super::*;

    /// A random symmetric positive semi-definite `n × n` matrix of rank `rank`.
    fn psd(n: usize, rank: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let w = Mat::from_fn(n, rank, |_, _| next());
        &w * w.transpose()
    }

    /// The dense `σ_f² K_t ⊗ K_x + Σ ⊗ I`, task-major.
    fn dense(kx: &Mat<f64>, kt: &Mat<f64>, sf2: f64, noise: &[f64]) -> Mat<f64> {
        let (nx, m) = (kx.nrows(), kt.nrows());
        Mat::from_fn(nx * m, nx * m, |r, c| {
            let (a, i, b, j) = (r / nx, r % nx, c / nx, c % nx);
            sf2 * kt[(a, b)] * kx[(i, j)] + if r == c { noise[a] } else { 0.0 }
        })
    }

    #[test]
    fn a_product_correlation_has_the_eigenvectors_of_its_factors() {
        // 3 × 2 levels, the vectors in a shuffled order.
        let (k1, k2) = (&psd(3, 3, 5) + Mat::<f64>::identity(3, 3), psd(2, 2, 6));
        let index = [2, 1, 0, 0, 1, 0, 0, 1, 2, 0, 1, 1];
        let kx = Mat::from_fn(6, 6, |i, j| {
            k1[(index[2 * i], index[2 * j])] * k2[(index[2 * i + 1], index[2 * j + 1])]
        });
        let factors = [k1, k2];
        let kt = &psd(2, 2, 7) + Mat::<f64>::identity(2, 2);
        let noise = [0.3, 0.1];
        let product = GridFactor::new(
            InputCorrelation::Product {
                factors: &factors,
                index: &index,
                levels: &[vec![0.0, 1.0, 2.0], vec![0.0, 1.0]],
            },
            kt.as_ref(),
            0.8,
            &noise,
            Par::Seq,
        )
        .unwrap();
        // U_x diag(λ) U_xᵀ = K_x and U_xᵀ U_x = I.
        let recon = &product.ux
            * Mat::from_fn(6, 6, |i, j| if i == j { product.lx[i] } else { 0.0 })
            * product.ux.transpose();
        let gram = product.ux.transpose() * &product.ux;
        for i in 0..6 {
            for j in 0..6 {
                assert!((recon[(i, j)] - kx[(i, j)]).abs() < 1e-12);
                assert!((gram[(i, j)] - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        let dense = GridFactor::new(
            InputCorrelation::Dense(kx.as_ref()),
            kt.as_ref(),
            0.8,
            &noise,
            Par::Seq,
        )
        .unwrap();
        assert!((product.half_log_det() - dense.half_log_det()).abs() < 1e-12);
    }

    #[test]
    fn a_factorial_grids_projection_by_its_factors_equals_the_dense_one() {
        // 3 × 4 levels in 2-D under `se`, the vectors in a shuffled order; a dozen points.
        let levels = [vec![-0.4, 0.3, 1.1], vec![0.0, 0.5, 0.9, 1.6]];
        let mut index: Vec<usize> = (0..12).flat_map(|i| [i / 4, i % 4]).collect();
        for i in (1..12).rev() {
            let j = (i * 7 + 3) % (i + 1);
            index.swap(2 * i, 2 * j);
            index.swap(2 * i + 1, 2 * j + 1);
        }
        let grid: Vec<f64> = index
            .chunks(2)
            .flat_map(|l| [levels[0][l[0]], levels[1][l[1]]])
            .collect();
        let factors: Vec<Mat<f64>> = levels
            .iter()
            .map(|l| {
                Mat::from_fn(l.len(), l.len(), |a, b| {
                    correlation(DataKernel::Se, (l[a] - l[b]).powi(2))
                })
            })
            .collect();
        let kx = crate::kernel::input::gram_lower(DataKernel::Se, &grid, 2);
        let kt = &psd(2, 2, 7) + Mat::<f64>::identity(2, 2);
        let noise = [0.3, 0.1];
        let make = |input| GridFactor::new(input, kt.as_ref(), 0.8, &noise, Par::Seq).unwrap();
        let product = make(InputCorrelation::Product {
            factors: &factors,
            index: &index,
            levels: &levels,
        });
        let dense = make(InputCorrelation::Dense(kx.as_ref()));
        assert!(matches!(product.projection, PointProjection::Product(_)));
        assert!(matches!(dense.projection, PointProjection::Rows(_)));
        let points: Vec<f64> = (0..24).map(|i| (i as f64 * 0.37).sin() * 1.2).collect();
        let (by_factors, _) = product.project(DataKernel::Se, &grid, &points, Par::Seq);
        // The same basis, densely: U_xᵀ k_x(X_g, C).
        let without = GridFactor {
            projection: PointProjection::Rows(RowMajor::new(product.ux.as_ref())),
            ..product.clone()
        };
        let (by_rows, _) = without.project(DataKernel::Se, &grid, &points, Par::Seq);
        assert_eq!((by_factors.nrows(), by_factors.ncols()), (12, 12));
        for i in 0..12 {
            for j in 0..12 {
                let (a, b) = (by_factors[(i, j)], by_rows[(i, j)]);
                assert!((a - b).abs() < 1e-13, "({i}, {j}): {a} vs {b}");
            }
        }
    }

    #[test]
    fn solves_and_log_det_equal_the_dense_cholesky() {
        // A rank-deficient K_x (7 points, rank 4) and a full K_t of 3 tasks with their own noise.
        let (kx, kt) = (psd(7, 4, 1), &psd(3, 3, 2) + Mat::<f64>::identity(3, 3));
        let noise = [0.1, 0.02, 0.5];
        let f = GridFactor::new(
            InputCorrelation::Dense(kx.as_ref()),
            kt.as_ref(),
            1.7,
            &noise,
            Par::Seq,
        )
        .unwrap();
        let k = dense(&kx, &kt, 1.7, &noise);
        let l = k.llt(Side::Lower).unwrap();
        let log_det: f64 = (0..21).map(|i| l.L()[(i, i)].ln()).sum();
        assert!((f.half_log_det() - log_det).abs() < 1e-10 * log_det.abs().max(1.0));

        let b = Mat::from_fn(21, 3, |i, j| ((i * 3 + j) as f64 * 0.37).sin());
        let mut x = b.clone();
        f.solve_k_in_place(x.as_mut(), Par::Seq);
        let back = &k * &x;
        let err = (0..3)
            .flat_map(|j| (0..21).map(move |i| (i, j)))
            .map(|(i, j)| (back[(i, j)] - b[(i, j)]).abs())
            .fold(0.0_f64, f64::max);
        assert!(err < 1e-10, "{err}");

        // F Fᵀ = K: ‖F⁻¹b‖² = bᵀK⁻¹b, and F⁻ᵀ undoes F⁻¹'s transpose.
        let mut z = b.clone();
        f.solve_lower_in_place(z.as_mut(), Par::Seq);
        for j in 0..3 {
            let quad: f64 = (0..21).map(|i| b[(i, j)] * x[(i, j)]).sum();
            assert!((z.col(j).squared_norm_l2() - quad).abs() < 1e-10 * quad.abs());
        }
        let mut w = z.clone();
        f.solve_upper_in_place(w.as_mut(), Par::Seq);
        let err = (0..3)
            .flat_map(|j| (0..21).map(move |i| (i, j)))
            .map(|(i, j)| (w[(i, j)] - x[(i, j)]).abs())
            .fold(0.0_f64, f64::max);
        assert!(err < 1e-10, "{err}");
    }
}
