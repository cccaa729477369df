//! `log p(y_n | y_o)` of `k` new rows of a new task against the cached factor of the old rows,
//! as a function of the new task's task-kernel row `c` (DESIGN §1 "Adaptation to a new load").
//!
//! With the data kernel fixed, `K_on = Σ_m c_m B_m`, where `B_m = K_x(X_o, X_n)` with the rows of
//! tasks other than `m` zeroed. So `V = L⁻¹K_on = Σ_m c_m W_m` with `W_m = L⁻¹B_m` computed once
//! (`O(n²·M·k)`), and with `Q = WᵀW`, `u = Wᵀ L⁻¹y_o` (also once):
//!
//! * mean `μ = K_no K_oo⁻¹ y_o = Σ_m c_m u_m`,
//! * Schur complement `S = c_self K_x(X_n,X_n) + σ_n² I − Σ_{m,m'} c_m c_m' Q_{mm'}`,
//! * `log p = −½ rᵀS⁻¹r − ½ log|S| − k/2 log 2π`, `r = y_n − μ`,
//! * `∂log p/∂c_m = aᵀu_m − 2 Σ_m' c_m' ⟨Γ, Q_{mm'}⟩` with `a = S⁻¹r`, `Γ = ½(aaᵀ − S⁻¹)`
//!   (`d log N = aᵀ dμ + ⟨Γ, dS⟩`, and `Q_{m'm} = Q_{mm'}ᵀ`).
//!
//! Every evaluation is then `O(M²k² + k³)`, independent of the number of old rows. (Owner: model
//! work.)

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, Par, Side};

use crate::factored::Factored;
use crate::{GpError, covariance};

/// The precomputed pieces.
pub(crate) struct SchurPieces {
    k: usize,
    m: usize,
    /// `[W_0 … W_{M−1}]`, `n × M·k`.
    w: Mat<f64>,
    /// `WᵀW`, `M·k × M·k`.
    q: Mat<f64>,
    /// `Wᵀ L⁻¹ y_o`, `M·k`.
    u: Vec<f64>,
    /// `K_x(X_n, X_n)` (with `σ_f²`).
    kx_nn: Mat<f64>,
    /// The diagonal added to the new block: noise plus the parent's jitter.
    diagonal: Vec<f64>,
    /// New outputs, normalized.
    y: Vec<f64>,
}

/// The Schur complement's factor and what the gradient needs.
pub(crate) struct SchurEvaluation {
    pub value: f64,
    pub gradient: Vec<f64>,
    /// Lower factor of `S`.
    pub l22: Mat<f64>,
}

impl SchurPieces {
    /// Pieces for new normalized rows `x` (`k × D`), outputs `y` and per-row noise `noise`.
    pub fn new(gp: &Factored, x: &[f64], y: &[f64], noise: &[f64]) -> Self {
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
        // starts there (with rows grouped by task, about 2.4× fewer flops for six tasks).
        for t in 0..m {
            let Some(first) = tasks.iter().position(|&x| x == t) else {
                continue;
            };
            let rest = n - first;
            solve_lower_triangular_in_place(
                gp.l.as_ref().submatrix(first, first, rest, rest),
                w.as_mut().submatrix_mut(first, t * k, rest, k),
                Par::Seq,
            );
        }
        let mut q = Mat::<f64>::zeros(m * k, m * k);
        matmul(
            q.as_mut(),
            Accum::Replace,
            w.transpose(),
            w.as_ref(),
            1.0,
            Par::Seq,
        );
        let mut beta = Mat::from_fn(n, 1, |i, _| gp.data.outputs()[i]);
        solve_lower_triangular_in_place(gp.l.as_ref(), beta.as_mut(), Par::Seq);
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
            q,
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

    /// `log p(y_n | y_o)` and its gradient with respect to `c` (see the module docs).
    pub fn evaluate(&self, c: &[f64], c_self: f64) -> Result<SchurEvaluation, GpError> {
        let (k, m) = (self.k, self.m);
        let block = |a: usize, b: usize, i: usize, j: usize| self.q[(a * k + i, b * k + j)];
        let mut s = Mat::from_fn(k, k, |i, j| {
            let mut v = c_self * self.kx_nn[(i, j)];
            for a in 0..m {
                for b in 0..m {
                    v -= c[a] * c[b] * block(a, b, i, j);
                }
            }
            v
        });
        for i in 0..k {
            s[(i, i)] += self.diagonal[i];
        }
        let r: Vec<f64> = (0..k)
            .map(|i| self.y[i] - (0..m).map(|a| c[a] * self.u[a * k + i]).sum::<f64>())
            .collect();
        let llt = s
            .llt(Side::Lower)
            .map_err(|_| GpError::NotPositiveDefinite {
                jitter: self.diagonal.iter().cloned().fold(0.0, f64::max),
            })?;
        let l22 = llt.L().to_owned();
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
        let gradient = (0..m)
            .map(|t| {
                let mean_part: f64 = (0..k).map(|i| a[i] * self.u[t * k + i]).sum();
                let mut cov_part = 0.0;
                for (b, cb) in c.iter().enumerate().take(m) {
                    let mut inner = 0.0;
                    for j in 0..k {
                        for i in 0..k {
                            inner += gamma[(i, j)] * block(t, b, i, j);
                        }
                    }
                    cov_part += cb * inner;
                }
                mean_part - 2.0 * cov_part
            })
            .collect();
        Ok(SchurEvaluation {
            value,
            gradient,
            l22,
        })
    }
}
