//! `log p(y_n | y_o)` of `k` new rows of a new task against the cached factor of the old rows,
//! as a function of the new task's task-kernel row `c` (docs/design.md §1.8, "Schur complement").
//!
//! With the data kernel fixed, `K_on = Σ_m c_m B_m`, where `B_m = K_x(X_o, X_n)` with the rows of
//! tasks other than `m` zeroed. So `V = L⁻¹K_on = Σ_m c_m W_m` with `W_m = L⁻¹B_m` computed once
//! (`O(n²·M·k)`), and with the thin QR factorization `W = Q_W R` (`R = [R_0 … R_{M−1}]`,
//! `M·k × M·k`) and `u = Wᵀ L⁻¹y_o` (also once):
//!
//! * mean `μ = K_no K_oo⁻¹ y_o = Σ_m c_m u_m`,
//! * `Z = Σ_m c_m R_m = Q_Wᵀ V`, so `VᵀV = ZᵀZ`,
//! * Schur complement `S = c_self K_x(X_n,X_n) + σ_n² I − ZᵀZ`,
//! * `log p = −½ rᵀS⁻¹r − ½ log|S| − k/2 log 2π`, `r = y_n − μ`,
//! * `∂log p/∂c_m = aᵀu_m − 2 ⟨R_m, ZΓ⟩` with `a = S⁻¹r`, `Γ = ½(aaᵀ − S⁻¹)`
//!   (`d log N = aᵀ dμ + ⟨Γ, dS⟩`, `dS = −(R_mᵀZ + ZᵀR_m) dc_m` and `Γ` symmetric).
//!
//! Every evaluation is then `O(M²k² + k³)`, independent of the number of old rows.
//!
//! Why `Z` and not `Q = WᵀW` expanded as `Σ_{m,m'} c_m c_m' Q_{mm'}`: when the tasks are nearly
//! identical, `K_oo` is nearly singular along the directions that tell tasks apart, so each
//! `W_m = L⁻¹B_m` is large (`‖W_m‖² ~ 1/(1 − similarity)`) while their combination `V` is of
//! the size of `K_x`. The expanded sum subtracts terms of size `‖W‖²` to leave `VᵀV`, with a
//! rounding error `ε‖W‖²` that can exceed the small `S` itself (a negative posterior
//! variance). Combining first, `Z` (like `V`) carries an error of only `ε‖W‖`, and `ZᵀZ` is then
//! an exact-to-rounding Gram matrix, `‖Z‖ ≈ ‖V‖`: `S` is formed as the trailing block of the full
//! Cholesky factorization would form it (`K_22 − L_21 L_21ᵀ`). The QR (Householder, stable) keeps
//! `‖R_m‖ = ‖W_m‖` and the cost independent of `n`; a Cholesky factor of `Q` would instead square
//! the conditioning that the QR avoids.

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, Par, Side};

use crate::covariance;
use crate::error::GpError;
use crate::factor::FactoredGp;

/// The precomputed pieces.
pub(super) struct SchurPieces {
    k: usize,
    m: usize,
    /// `[W_0 … W_{M−1}]`, `n × M·k`.
    w: Mat<f64>,
    /// `R` of the thin QR factorization of `W` (`min(n, M·k) × M·k`).
    r: Mat<f64>,
    /// `Wᵀ L⁻¹ y_o`, `M·k`.
    u: Vec<f64>,
    /// `K_x(X_n, X_n)` (with `σ_f²`).
    kx_nn: Mat<f64>,
    /// The diagonal added to the new block: noise plus the parent's jitter.
    diagonal: Vec<f64>,
    /// New outputs, normalized.
    y: Vec<f64>,
}

/// `log p(y_n | y_o)` and its gradient with respect to `c`.
pub(super) struct SchurEvaluation {
    pub value: f64,
    pub gradient: Vec<f64>,
}

impl SchurPieces {
    /// Pieces for new normalized rows `x` (`k × D`), outputs `y` and per-row noise `noise`.
    pub fn new(gp: &FactoredGp, x: &[f64], y: &[f64], noise: &[f64]) -> Self {
        let n = gp.len();
        let k = y.len();
        let m = gp.data.task_count();
        let dim = gp.data.dim();
        let kx_on = covariance::data_cross(&gp.spec, &gp.h, gp.data.inputs(), x, dim);
        let tasks = gp.data.tasks();
        let mut w = Mat::<f64>::zeros(n, m * k);
        for j in 0..k {
            for (i, &t) in tasks.iter().enumerate() {
                w[(i, t * k + j)] = kx_on[(i, j)];
            }
        }
        // `B_m` is zero above task m's first row, and so is `W_m = L⁻¹B_m`: each block's solve
        // starts there (with rows grouped by task, about 2.4× fewer flops for six tasks). A grid's
        // factor is not triangular and solves through its structure instead.
        if gp.l.triangular() {
            let l = gp.l.dense();
            for t in 0..m {
                let Some(first) = tasks.iter().position(|&x| x == t) else {
                    continue;
                };
                let rest = n - first;
                solve_lower_triangular_in_place(
                    l.submatrix(first, first, rest, rest),
                    w.as_mut().submatrix_mut(first, t * k, rest, k),
                    Par::Seq,
                );
            }
        } else {
            gp.l.solve_lower_in_place(w.as_mut());
        }
        let r = thin_r(&w);
        let mut beta = Mat::from_fn(n, 1, |i, _| gp.data.outputs()[i]);
        gp.l.solve_lower_in_place(beta.as_mut());
        let u = (0..m * k)
            .map(|c| {
                w.col(c)
                    .iter()
                    .zip(beta.col(0).iter())
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        let kx_nn = covariance::data_cross(&gp.spec, &gp.h, x, x, dim);
        Self {
            k,
            m,
            w,
            r,
            u,
            kx_nn,
            diagonal: noise.iter().map(|s| s + gp.jitter).collect(),
            y: y.to_vec(),
        }
    }

    /// `V = L⁻¹ K_on = Σ_m c_m W_m` (`n × k`): the new rows' block `L21 = Vᵀ` of the factor.
    pub fn v(&self, c: &[f64]) -> Mat<f64> {
        let n = self.w.nrows();
        let k = self.k;
        Mat::from_fn(n, k, |i, j| {
            (0..self.m).map(|t| c[t] * self.w[(i, t * k + j)]).sum()
        })
    }

    /// The new rows' blocks of the extended factor: `L21ᵀ = V` and the lower factor `L22` of
    /// `S = c_self K_x(X_n,X_n) + D − VᵀV`, formed from this `V` itself (as the full Cholesky
    /// factorization forms its trailing block) so the child's factor is consistent to rounding.
    pub fn extension(&self, c: &[f64], c_self: f64) -> Result<(Mat<f64>, Mat<f64>), GpError> {
        let v = self.v(c);
        let s = self.schur_complement(&v, c_self);
        Ok((v, self.factor(&s)?))
    }

    /// `c_self K_x(X_n,X_n) + D − GᵀG` for `G = V` or `G = Z` (the same Gram matrix).
    fn schur_complement(&self, g: &Mat<f64>, c_self: f64) -> Mat<f64> {
        let k = self.k;
        let mut s = Mat::<f64>::zeros(k, k);
        matmul(
            s.as_mut(),
            Accum::Replace,
            g.transpose(),
            g.as_ref(),
            -1.0,
            Par::Seq,
        );
        for j in 0..k {
            for i in 0..k {
                s[(i, j)] += c_self * self.kx_nn[(i, j)];
            }
            s[(j, j)] += self.diagonal[j];
        }
        s
    }

    /// The lower Cholesky factor of `S`.
    fn factor(&self, s: &Mat<f64>) -> Result<Mat<f64>, GpError> {
        let llt = s
            .llt(Side::Lower)
            .map_err(|_| GpError::NotPositiveDefinite {
                jitter: self.diagonal.iter().cloned().fold(0.0, f64::max),
            })?;
        Ok(llt.L().to_owned())
    }

    /// `Z = Σ_m c_m R_m` (`min(n, M·k) × k`), with `ZᵀZ = VᵀV` (see the module docs).
    fn z(&self, c: &[f64]) -> Mat<f64> {
        let k = self.k;
        Mat::from_fn(self.r.nrows(), k, |i, j| {
            (0..self.m).map(|t| c[t] * self.r[(i, t * k + j)]).sum()
        })
    }

    /// `log p(y_n | y_o)` and its gradient with respect to `c` (see the module docs).
    pub fn evaluate(&self, c: &[f64], c_self: f64) -> Result<SchurEvaluation, GpError> {
        let (k, m) = (self.k, self.m);
        let z = self.z(c);
        let s = self.schur_complement(&z, c_self);
        let r: Vec<f64> = (0..k)
            .map(|i| self.y[i] - (0..m).map(|a| c[a] * self.u[a * k + i]).sum::<f64>())
            .collect();
        let l22 = self.factor(&s)?;
        let mut s_inv = Mat::<f64>::identity(k, k);
        solve_lower_triangular_in_place(l22.as_ref(), s_inv.as_mut(), Par::Seq);
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            l22.transpose(),
            s_inv.as_mut(),
            Par::Seq,
        );
        let a: Vec<f64> = (0..k)
            .map(|i| (0..k).map(|j| s_inv[(i, j)] * r[j]).sum())
            .collect();
        let log_det: f64 = (0..k).map(|i| l22[(i, i)].ln()).sum();
        let fit: f64 = r.iter().zip(&a).map(|(r, a)| r * a).sum();
        let value = -0.5 * fit - log_det - 0.5 * k as f64 * (2.0 * std::f64::consts::PI).ln();
        let gamma = Mat::from_fn(k, k, |i, j| 0.5 * (a[i] * a[j] - s_inv[(i, j)]));
        let z_gamma = &z * &gamma;
        let gradient = (0..m)
            .map(|t| {
                let mean_part: f64 = (0..k).map(|i| a[i] * self.u[t * k + i]).sum();
                let mut cov_part = 0.0;
                for j in 0..k {
                    for i in 0..z.nrows() {
                        cov_part += self.r[(i, t * k + j)] * z_gamma[(i, j)];
                    }
                }
                mean_part - 2.0 * cov_part
            })
            .collect();
        Ok(SchurEvaluation { value, gradient })
    }
}

/// The `min(n, c) × c` upper-trapezoidal `R` of the Householder QR factorization of `w` (`n × c`),
/// on this thread (the adaptation's outputs already run on threads of their own).
fn thin_r(w: &Mat<f64>) -> Mat<f64> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::qr::no_pivoting::factor;
    let (n, c) = w.shape();
    let size = n.min(c);
    let block_size = factor::recommended_block_size::<f64>(n, c);
    let mut qr = w.clone();
    let mut coeff = Mat::<f64>::zeros(block_size, size);
    factor::qr_in_place(
        qr.as_mut(),
        coeff.as_mut(),
        Par::Seq,
        MemStack::new(&mut MemBuffer::new(factor::qr_in_place_scratch::<f64>(
            n,
            c,
            block_size,
            Par::Seq,
            Default::default(),
        ))),
        Default::default(),
    );
    Mat::from_fn(size, c, |i, j| if i <= j { qr[(i, j)] } else { 0.0 })
}
