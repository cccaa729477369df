//! Closed-form block leave-fold-out cross-validation (R&W §5.4.2 generalized to blocks; thesis
//! §2.3; docs/design.md §1.4), with rows ordered so that each fold is a contiguous block `I`.
//!
//! With `A = K⁻¹` and `α = A y`: `Σ_I = (A_II)⁻¹`, `r_I = Σ_I α_I = y_I − μ_I`, `v_i = [Σ_I]_ii`,
//! and `L = Σ_i −½ log v_i − r_i²/(2v_i) − ½ log 2π`.
//!
//! Adjoint (docs/design.md §1.5): `g_i = −r_i/v_i`, `d_i = (r_i²/v_i − 1)/(2v_i)`,
//! `h_I = Σ_I g_I`, `dL = tr(P dA)` with `P = −blockdiag(Σ_I diag(d_I) Σ_I + r_I h_Iᵀ) + y h̃ᵀ`,
//! and `G = −sym(A P A)`. We never form `P`: with `Q_I = A_{:,I} Σ_I` (one `n × m` block each),
//! `A_{:,I} Σ_I diag(d) Σ_I A_{I,:} = Q_I diag(d_I) Q_Iᵀ`, `A_{:,I} r_I = Q_I α_I =: u_I`,
//! `A_{:,I} h_I = Q_I g_I =: w_I` and `A h̃ = Σ_I w_I =: q`, so
//! `G = Q diag(d) Qᵀ + sym(Σ_I u_I w_Iᵀ) − sym(α qᵀ)`: the `n³` work is the `Q` blocks
//! (`2n³/J` flops) and one lower-triangle-only product `Q diag(d) Qᵀ` (`n³` flops).

use std::f64::consts::PI;
use std::ops::Range;

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as triangular_matmul};
use faer::{Accum, Mat, Par};

use super::mll::{inverse_lower, invert_in_place, solve};
use crate::covariance::{copy_lower, factor_in_place, mirror_lower};
use crate::error::GpError;

/// Value, and (if asked) the lower triangle of `G` in `gm` (returns whether it was written). `l`
/// holds the factor of `K` (lower triangle); it and `scratch` (all three `n × n`, any content)
/// are overwritten on the way.
pub(super) fn evaluate(
    l: &mut Mat<f64>,
    scratch: &mut Mat<f64>,
    gm: &mut Mat<f64>,
    y: &[f64],
    blocks: &[Range<usize>],
    with_gradient: bool,
    par: Par,
) -> Result<(f64, bool), GpError> {
    let n = y.len();
    let alpha = solve(l, y, par);
    // `l` becomes A = K⁻¹; the scratch that receives L⁻¹ becomes Q afterwards.
    invert_in_place(l, scratch, par);
    let a = l;
    mirror_lower(a);
    let q_mat = scratch;
    let mut value = 0.0;
    let mut d = vec![0.0; n];
    let mut g = vec![0.0; n];
    let mut rank_terms = Vec::with_capacity(blocks.len());
    for block in blocks {
        let (s, m) = (block.start, block.len());
        if m == 0 {
            continue;
        }
        let block = a.submatrix(s, s, m, m).to_owned();
        let mut sigma = block.clone();
        factor_in_place(&mut sigma, Par::Seq, &mut |dst| copy_lower(dst, &block))?;
        let chol = sigma;
        let mut sigma = inverse_lower(&chol, Par::Seq);
        mirror_lower(&mut sigma);
        for i in 0..m {
            // Σ_I is symmetric: row i is column i (contiguous).
            let r: f64 = sigma
                .col_as_slice(i)
                .iter()
                .zip(&alpha[s..s + m])
                .map(|(a, b)| a * b)
                .sum();
            let v = sigma[(i, i)];
            value += -0.5 * v.ln() - r * r / (2.0 * v) - 0.5 * (2.0 * PI).ln();
            g[s + i] = -r / v;
            d[s + i] = (r * r / v - 1.0) / (2.0 * v);
        }
        if with_gradient {
            matmul(
                q_mat.as_mut().subcols_mut(s, m),
                Accum::Replace,
                a.as_ref().subcols(s, m),
                sigma.as_ref(),
                1.0,
                par,
            );
            // u_I = Q_I α_I and w_I = Q_I g_I, column by column.
            let (mut u, mut w) = (vec![0.0; n], vec![0.0; n]);
            for k in s..s + m {
                let (ak, gk) = (alpha[k], g[k]);
                for ((ui, wi), qi) in u.iter_mut().zip(w.iter_mut()).zip(q_mat.col_as_slice(k)) {
                    *ui += qi * ak;
                    *wi += qi * gk;
                }
            }
            rank_terms.push((u, w));
        }
    }
    if !with_gradient {
        return Ok((value, false));
    }
    let q: Vec<f64> = (0..n)
        .map(|i| rank_terms.iter().map(|(_, w)| w[i]).sum())
        .collect();
    // A is no longer needed: it becomes Q diag(d).
    let qd = a;
    for (j, dj) in d.iter().enumerate() {
        let dst = qd.col_as_slice_mut(j);
        for (x, src) in dst.iter_mut().zip(q_mat.col_as_slice(j)) {
            *x = src * dj;
        }
    }
    triangular_matmul(
        gm.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        qd.as_ref(),
        BlockStructure::Rectangular,
        q_mat.as_ref().transpose(),
        BlockStructure::Rectangular,
        1.0,
        par,
    );
    // + sym(Σ_I u_I w_Iᵀ) − sym(α qᵀ), column by column on the lower triangle.
    for j in 0..n {
        let col = &mut gm.col_as_slice_mut(j)[j..];
        let (aj, qj) = (0.5 * alpha[j], 0.5 * q[j]);
        for ((x, ai), qi) in col.iter_mut().zip(&alpha[j..]).zip(&q[j..]) {
            *x -= ai * qj + qi * aj;
        }
        for (u, w) in &rank_terms {
            let (uj, wj) = (0.5 * u[j], 0.5 * w[j]);
            for ((x, ui), wi) in col.iter_mut().zip(&u[j..]).zip(&w[j..]) {
                *x += ui * wj + wi * uj;
            }
        }
    }
    Ok((value, true))
}
