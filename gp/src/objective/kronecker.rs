//! The marginal likelihood and its gradient when the rows hold a grid (docs/design.md §1.10),
//! without an `n × n` matrix: the grid block `K_gg` in its eigenbasis ([`GridFactor`]), the rows
//! off the grid joined by block elimination.
//!
//! Rows are in grid order (the grid task-major, then the `n_o` rows off it). With `F Fᵀ = K_gg`,
//! `B = F⁻¹ K_go`, `S = K_oo − BᵀB = L_S L_Sᵀ`: `z_g = F⁻¹ y_g`, `z_o = L_S⁻¹(y_o − Bᵀ z_g)`,
//! `yᵀK⁻¹y = ‖z‖²`, `log det K = log det K_gg + 2 Σ log L_S,ii`, `α_o = L_S⁻ᵀ z_o`,
//! `α_g = F⁻ᵀ(z_g − B α_o)`.
//!
//! The gradient contracts `G = ½(ααᵀ − K⁻¹)` with `∂K` block by block. With `Y = F⁻ᵀ B L_S⁻ᵀ`:
//! `K⁻¹_gg = K_gg⁻¹ + YYᵀ`, `K⁻¹_go = −Y L_S⁻¹`, `K⁻¹_oo = S⁻¹`. On the grid every contraction
//! reduces to `P = Σ_ab K_t[a,b] G_(a·),(b·)` (`n_x × n_x`: the signal and length-scale terms), the
//! task-level `G_t` and the per-task diagonal sums. The rank-one and rank-`n_o` parts (`α_g`, `Y`)
//! give them by `n_x × M` products; `K_gg⁻¹` in closed form, with `e_k = Σ_b λt_b / (σ_f² H_kb)`,
//! `c_b = Σ_k λx_k / H_kb`: `P = U_x diag(e) U_xᵀ`, `G_t = σ_f² V diag(c) Vᵀ`,
//! `Σ_i K⁻¹_(a,i),(a,i) = Σ_b V_ab² Σ_k 1/H_kb` (the columns of `U_x` are orthonormal).
//! The blocks off the grid (`n_g × n_o`, `n_o × n_o`) are dense and contracted as they are.

use std::f64::consts::PI;

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatRef, Par};

use super::gradient::{Contraction, Inputs, contract, contract_rectangular};
use crate::kernel::input::gram_lower;
use crate::kronecker::blocks::{Blocks, Rows};
use crate::kronecker::factor::GridFactor;

/// The value, and the contractions of its gradient when asked for, at outputs `y` (grid order);
/// `None` when the structure does not hold at these values (see [`Rows::factor`]).
pub(super) fn evaluate(
    rows: &Rows<'_>,
    y: &[f64],
    with_gradient: bool,
    par: Par,
) -> Option<(f64, Option<Contraction>)> {
    let Rows {
        s,
        dim,
        tasks,
        kt,
        signal_variance: sf2,
        kernel,
        ..
    } = *rows;
    let n = y.len();
    let (ng, no) = rows.counts();
    let Blocks {
        kx,
        kt_grid,
        f,
        b,
        ls,
    } = rows.factor(par)?;
    let s_off = &s[ng * dim..];
    let tasks_off = &tasks[ng..];
    let mut zg = Mat::from_fn(ng, 1, |i, _| y[i]);
    f.solve_lower_in_place(zg.as_mut(), par);

    // z_o = L_S⁻¹ (y_o − Bᵀ z_g).
    let mut zo = Mat::<f64>::zeros(no, 1);
    let mut half_log_det = f.half_log_det();
    if no > 0 {
        half_log_det += (0..no).map(|i| ls[(i, i)].ln()).sum::<f64>();
        zo = Mat::from_fn(no, 1, |i, _| y[ng + i]);
        matmul(
            zo.as_mut(),
            Accum::Add,
            b.transpose(),
            zg.as_ref(),
            -1.0,
            Par::Seq,
        );
        solve_lower_triangular_in_place(ls.as_ref(), zo.as_mut(), Par::Seq);
    }
    let fit = zg.col(0).squared_norm_l2() + zo.col(0).squared_norm_l2();
    let value = -0.5 * fit - half_log_det - 0.5 * n as f64 * (2.0 * PI).ln();
    if !value.is_finite() {
        return None;
    }
    if !with_gradient {
        return Some((value, None));
    }

    // α, and Y = F⁻ᵀ B L_S⁻ᵀ, Y L_S⁻¹ (both n_g × n_o).
    let mut alpha_o = zo.clone();
    solve_upper_triangular_in_place(ls.transpose(), alpha_o.as_mut(), Par::Seq);
    let mut alpha_g = zg.clone();
    if no > 0 {
        matmul(
            alpha_g.as_mut(),
            Accum::Add,
            b.as_ref(),
            alpha_o.as_ref(),
            -1.0,
            Par::Seq,
        );
    }
    f.solve_upper_in_place(alpha_g.as_mut(), par);
    let (y_mat, y_linv) = if no > 0 {
        // B L_S⁻ᵀ = (L_S⁻¹ Bᵀ)ᵀ and B L_S⁻ᵀ L_S⁻¹ = (L_S⁻ᵀ L_S⁻¹ Bᵀ)ᵀ.
        let mut bt = b.transpose().to_owned();
        solve_lower_triangular_in_place(ls.as_ref(), bt.as_mut(), par);
        let mut y_mat = bt.transpose().to_owned();
        solve_upper_triangular_in_place(ls.transpose(), bt.as_mut(), par);
        let mut y_linv = bt.transpose().to_owned();
        f.solve_upper_in_place(y_mat.as_mut(), par);
        f.solve_upper_in_place(y_linv.as_mut(), par);
        (y_mat, y_linv)
    } else {
        (Mat::zeros(ng, 0), Mat::zeros(ng, 0))
    };

    let mut c = grid_block(
        &f,
        &kx,
        &kt_grid,
        sf2,
        alpha_g.as_ref(),
        y_mat.as_ref(),
        rows,
        par,
    );
    if no > 0 {
        // G_go = ½ α_g α_oᵀ + ½ Y L_S⁻¹ and G_oo = ½ α_o α_oᵀ − ½ S⁻¹ (lower triangle).
        let g_go = Mat::from_fn(ng, no, |i, j| {
            0.5 * (alpha_g[(i, 0)] * alpha_o[(j, 0)] + y_linv[(i, j)])
        });
        let mut s_inv = Mat::<f64>::identity(no, no);
        solve_lower_triangular_in_place(ls.as_ref(), s_inv.as_mut(), Par::Seq);
        solve_upper_triangular_in_place(ls.transpose(), s_inv.as_mut(), Par::Seq);
        let g_oo = Mat::from_fn(no, no, |i, j| {
            0.5 * (alpha_o[(i, 0)] * alpha_o[(j, 0)] - s_inv[(i, j)])
        });
        let off = contract_rectangular(
            g_go.as_ref(),
            (&s[..ng * dim], &tasks[..ng]),
            (s_off, tasks_off),
            dim,
            kt,
            sf2,
            kernel,
        );
        let koo = gram_lower(kernel, s_off, dim);
        let inner = contract(
            &Inputs {
                g: &g_oo,
                kx: &koo,
                s: s_off,
                dim,
                tasks: tasks_off,
                kt,
                signal_variance: sf2,
                kernel,
            },
            1,
        );
        c.add(&off);
        c.add(&inner);
    }
    Some((value, Some(c)))
}

/// The contractions of the grid block `G_gg = ½ α_g α_gᵀ − ½ YYᵀ − ½ K_gg⁻¹` (module docs).
#[allow(clippy::too_many_arguments)]
fn grid_block(
    f: &GridFactor,
    kx: &Mat<f64>,
    kt_grid: &Mat<f64>,
    sf2: f64,
    alpha_g: MatRef<'_, f64>,
    y_mat: MatRef<'_, f64>,
    rows: &Rows<'_>,
    par: Par,
) -> Contraction {
    let grid = rows.grid;
    let (nx, mg) = (grid.points, grid.tasks.len());
    let m = rows.kt.nrows();
    let r = 1 + y_mat.ncols();
    let weight = |k: usize| if k == 0 { 0.5 } else { -0.5 };
    // Every low-rank vector as an n_x × M_g block, side by side.
    let vectors = Mat::from_fn(nx, mg * r, |i, col| {
        let (k, a) = (col / mg, col % mg);
        if k == 0 {
            alpha_g[(a * nx + i, 0)]
        } else {
            y_mat[(a * nx + i, k - 1)]
        }
    });
    // P = Σ_k w_k V_k K_t V_kᵀ − ½ U_x diag(e) U_xᵀ.
    let mut weighted = Mat::<f64>::zeros(nx, mg * r);
    for k in 0..r {
        matmul(
            weighted.as_mut().subcols_mut(k * mg, mg),
            Accum::Replace,
            vectors.as_ref().subcols(k * mg, mg),
            kt_grid.as_ref(),
            weight(k),
            Par::Seq,
        );
    }
    let mut p = Mat::<f64>::zeros(nx, nx);
    matmul(
        p.as_mut(),
        Accum::Replace,
        weighted.as_ref(),
        vectors.transpose(),
        1.0,
        par,
    );
    let e: Vec<f64> = (0..nx)
        .map(|k| (0..mg).map(|b| f.lt[b] / (sf2 * f.h(k, b))).sum())
        .collect();
    let ue = Mat::from_fn(nx, nx, |i, k| f.ux[(i, k)] * e[k]);
    matmul(
        p.as_mut(),
        Accum::Add,
        ue.as_ref(),
        f.ux.transpose(),
        -0.5,
        par,
    );
    // The signal and length-scale terms from P, as one task with K_t = 1.
    let ones = Mat::<f64>::from_fn(1, 1, |_, _| 1.0);
    let zeros = vec![0; nx];
    let mut c = contract(
        &Inputs {
            g: &p,
            kx,
            s: &rows.s[..nx * rows.dim],
            dim: rows.dim,
            tasks: &zeros,
            kt: &ones,
            signal_variance: sf2,
            kernel: rows.kernel,
        },
        super::gradient::threads(par),
    );
    // G_t and the diagonal sums.
    let mut kx_full = kx.clone();
    crate::covariance::mirror_lower(&mut kx_full);
    let mut kxv = Mat::<f64>::zeros(nx, mg * r);
    matmul(
        kxv.as_mut(),
        Accum::Replace,
        kx_full.as_ref(),
        vectors.as_ref(),
        1.0,
        par,
    );
    let mut gt = Mat::<f64>::zeros(mg, mg);
    let mut diagonal = vec![0.0; mg];
    for k in 0..r {
        matmul(
            gt.as_mut(),
            Accum::Add,
            vectors.as_ref().subcols(k * mg, mg).transpose(),
            kxv.as_ref().subcols(k * mg, mg),
            weight(k) * sf2,
            Par::Seq,
        );
        for (a, d) in diagonal.iter_mut().enumerate() {
            *d += weight(k) * vectors.col(k * mg + a).squared_norm_l2();
        }
    }
    let cb: Vec<f64> = (0..mg)
        .map(|b| (0..nx).map(|k| f.lx[k] / f.h(k, b)).sum())
        .collect();
    let inv_h: Vec<f64> = (0..mg)
        .map(|b| (0..nx).map(|k| 1.0 / f.h(k, b)).sum())
        .collect();
    for a in 0..mg {
        for a2 in 0..mg {
            gt[(a, a2)] -= 0.5
                * sf2
                * (0..mg)
                    .map(|b| f.v[(a, b)] * f.v[(a2, b)] * cb[b])
                    .sum::<f64>();
        }
        diagonal[a] -= 0.5 * (0..mg).map(|b| f.v[(a, b)].powi(2) * inv_h[b]).sum::<f64>();
    }
    c.gt = Mat::zeros(m, m);
    c.diagonal = vec![0.0; m];
    for (a, &ta) in grid.tasks.iter().enumerate() {
        c.diagonal[ta] = diagonal[a];
        for (a2, &tb) in grid.tasks.iter().enumerate() {
            c.gt[(ta, tb)] = 0.5 * (gt[(a, a2)] + gt[(a2, a)]);
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use faer::Side;
    use faer::prelude::Solve;

    use super::*;
    use crate::covariance::{assemble, mirror_lower};
    use crate::kernel::input::gram_lower as gram;
    use crate::kronecker::grid::find;
    use crate::spec::DataKernel;
    use crate::training_data::TrainingData;

    /// Four tasks on 9 drawn 2-D vectors, then `extra` rows of task 0 off them and a repeat of its
    /// first row, and the last task without its last `missing` vectors.
    fn grid_problem(extra: usize, missing: usize) -> TrainingData {
        let mut state = 7_u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            2.0 * (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let grid: Vec<[f64; 2]> = (0..9).map(|_| [next(), next()]).collect();
        let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
        let mut push = |p: [f64; 2], task: usize| {
            x.extend(p);
            t.push(task);
            y.push((1.5 * p[0] + 0.3 * task as f64).sin() + 0.3 * (p[0] + p[1]));
        };
        for task in 0..4 {
            let count = if task == 3 { 9 - missing } else { 9 };
            for &p in &grid[..count] {
                push(p, task);
            }
        }
        for _ in 0..extra {
            push([next(), next()], 0);
        }
        if extra > 0 {
            push(grid[0], 0);
        }
        TrainingData::new(
            x,
            2,
            t,
            y,
            (0..4).map(|i| format!("t{i}")).collect(),
            vec![],
        )
        .unwrap()
    }

    /// The structured contractions against `contract` on the dense `G = ½(ααᵀ − K⁻¹)`.
    #[test]
    fn the_contractions_equal_the_dense_ones() {
        for (extra, missing) in [(0, 0), (2, 0), (0, 3), (2, 3)] {
            let data = grid_problem(extra, missing);
            let grid = find(&data).unwrap();
            let dim = 2;
            let x: Vec<f64> = grid
                .order
                .iter()
                .flat_map(|&i| data.input(i).iter().map(|v| v * 1.3))
                .collect();
            let tasks: Vec<usize> = grid.order.iter().map(|&i| data.tasks()[i]).collect();
            let y: Vec<f64> = grid.order.iter().map(|&i| data.outputs()[i]).collect();
            let noise: Vec<f64> = tasks.iter().map(|&t| 0.05 + 0.01 * t as f64).collect();
            let kt = Mat::from_fn(4, 4, |a, b| {
                (-0.5 * (a as f64 - b as f64).powi(2) * 0.3).exp()
            });
            let sf2 = 1.4;
            let rows = Rows {
                grid: &grid,
                s: &x,
                dim,
                tasks: &tasks,
                row_noise: &noise,
                kt: &kt,
                signal_variance: sf2,
                kernel: DataKernel::SeArd,
            };
            let (value, c) = evaluate(&rows, &y, true, Par::Seq).unwrap();
            let c = c.unwrap();

            let kx = gram(DataKernel::SeArd, &x, dim);
            let k = assemble(&kx, &tasks, &kt, sf2, &noise);
            let n = y.len();
            let llt = k.llt(Side::Lower).unwrap();
            let ym = Mat::from_fn(n, 1, |i, _| y[i]);
            let alpha = llt.solve(&ym);
            let inv = llt.solve(Mat::<f64>::identity(n, n));
            let log_det: f64 = (0..n).map(|i| llt.L()[(i, i)].ln()).sum();
            let fit: f64 = (0..n).map(|i| y[i] * alpha[(i, 0)]).sum();
            let dense_value = -0.5 * fit - log_det - 0.5 * n as f64 * (2.0 * PI).ln();
            assert!((value - dense_value).abs() < 1e-9 * dense_value.abs());
            let mut g = Mat::from_fn(n, n, |i, j| {
                0.5 * (alpha[(i, 0)] * alpha[(j, 0)] - inv[(i, j)])
            });
            mirror_lower(&mut g);
            let d = contract(
                &Inputs {
                    g: &g,
                    kx: &kx,
                    s: &x,
                    dim,
                    tasks: &tasks,
                    kt: &kt,
                    signal_variance: sf2,
                    kernel: DataKernel::SeArd,
                },
                1,
            );
            let close = |a: f64, b: f64, what: &str| {
                assert!(
                    (a - b).abs() < 1e-8 * b.abs().max(1.0),
                    "{extra}/{missing} {what}: {a} vs {b}"
                );
            };
            close(c.signal, d.signal, "signal");
            for k in 0..dim {
                close(c.lengthscale[k], d.lengthscale[k], "lengthscale");
            }
            for t in 0..4 {
                close(c.diagonal[t], d.diagonal[t], "diagonal");
                for u in 0..4 {
                    close(c.gt[(t, u)], d.gt[(t, u)], &format!("gt {t} {u}"));
                }
            }
        }
    }
}
