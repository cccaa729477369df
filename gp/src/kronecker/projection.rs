//! `Uᵀ x` for one vector `x`, four columns of a column-major `U` at a time: the projection of one
//! point's kernel values onto a grid's eigenbasis (`GridFactor::project_point`).
//!
//! faer's matrix-vector product takes each column's dot product on its own, with a set-up and a
//! reduction per column; for the `n_x × n_x` product of one point (51 × 51 on the load test's
//! model) that was more than half of a prediction's instructions (docs/performance.md). With AVX2
//! each load of `x` serves four columns whose sums stay in registers (the compiler does not find
//! that arrangement in a portable loop, so it is written with the AVX2 operations). Every path
//! keeps four lanes per column, adds each product to its lane in one fused multiply-add (one
//! instruction, and one rounding, where two were) and sums the lanes pairwise: the same bits
//! with or without AVX2 and FMA (tested).

use faer::Mat;

/// `out ← Uᵀ x`, `u` being `n × m`, `x` of length `n` and `out` of length `m`.
pub fn transposed_product(u: &Mat<f64>, x: &[f64], out: &mut [f64]) {
    assert!(u.nrows() == x.len() && u.ncols() == out.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the processor has AVX2 and FMA (checked above), and the shapes agree
        // (asserted).
        unsafe { transposed_product_avx2(u, x, out) };
        return;
    }
    for (k, o) in out.iter_mut().enumerate() {
        *o = dot(u.col_as_slice(k), x);
    }
}

/// `Σ_i c[i] x[i]` as every loop here sums it: four lanes (lane `l` takes the indices `≡ l`
/// mod 4, each product added by a fused multiply-add, a short last chunk padded with zeros),
/// then `(l₀ + l₁) + (l₂ + l₃)`.
fn dot(c: &[f64], x: &[f64]) -> f64 {
    let mut lanes = [0.0; 4];
    for (cv, xv) in c.chunks(4).zip(x.chunks(4)) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            let (a, b) = if l < cv.len() {
                (cv[l], xv[l])
            } else {
                (0.0, 0.0)
            };
            *lane = a.mul_add(b, *lane);
        }
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// Four values from `q` (the mask unread).
///
/// # Safety
/// The processor has AVX2; `q..q + 4` is readable.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn load_four(q: *const f64, _: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256d {
    // SAFETY: as the caller promises.
    unsafe { std::arch::x86_64::_mm256_loadu_pd(q) }
}

/// The values of `q` in the lanes `mask` sets, 0 in the others (whose memory is not touched).
///
/// # Safety
/// The processor has AVX2; the lanes set are readable.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn load_masked(
    q: *const f64,
    mask: std::arch::x86_64::__m256i,
) -> std::arch::x86_64::__m256d {
    // SAFETY: as the caller promises.
    unsafe { std::arch::x86_64::_mm256_maskload_pd(q, mask) }
}

/// [`dot`] of four columns at a time in AVX2 registers, each load of `x` shared by the four.
///
/// # Safety
/// The processor has AVX2 and FMA; `u` is `x.len() × out.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn transposed_product_avx2(u: &Mat<f64>, x: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_fmadd_pd, _mm256_hadd_pd, _mm256_permute2f128_pd, _mm256_set_epi64x,
        _mm256_setzero_pd, _mm256_storeu_pd,
    };
    let n = x.len();
    let full = n / 4 * 4;
    let rest = (n - full) as i64;
    // Lanes below `rest` on: a masked load reads those and gives 0 in the others (and does not
    // touch their memory).
    let mask = _mm256_set_epi64x(
        -((rest > 3) as i64),
        -((rest > 2) as i64),
        -((rest > 1) as i64),
        -((rest > 0) as i64),
    );
    let stride = u.col_stride();
    let base = u.as_ptr();
    let xp = x.as_ptr();
    let m = out.len();
    for g in 0..m.div_ceil(4) {
        // SAFETY: the columns read exist (a last group of fewer than four repeats its last
        // column), each `n` long from its start; every load below reads indices `i..i + 4` with
        // `i + 4 ≤ full ≤ n`, or the masked ones below `n`; the stores stay within `out`.
        unsafe {
            let col = |c: usize| base.offset((4 * g + c).min(m - 1) as isize * stride);
            let columns = [col(0), col(1), col(2), col(3)];
            let mut lanes = [_mm256_setzero_pd(); 4];
            // The four columns' lanes plus their products with `x`, all read at `$at` by `$load`.
            macro_rules! add_products {
                ($at:expr, $load:ident) => {
                    let xv = $load(xp.add($at), mask);
                    lanes[0] = _mm256_fmadd_pd($load(columns[0].add($at), mask), xv, lanes[0]);
                    lanes[1] = _mm256_fmadd_pd($load(columns[1].add($at), mask), xv, lanes[1]);
                    lanes[2] = _mm256_fmadd_pd($load(columns[2].add($at), mask), xv, lanes[2]);
                    lanes[3] = _mm256_fmadd_pd($load(columns[3].add($at), mask), xv, lanes[3]);
                };
            }
            let mut i = 0;
            while i < full {
                add_products!(i, load_four);
                i += 4;
            }
            if rest > 0 {
                add_products!(full, load_masked);
            }
            let [a0, a1, a2, a3] = lanes;
            // [a₀₀ + a₀₁, a₁₀ + a₁₁, a₀₂ + a₀₃, a₁₂ + a₁₃] and the same of a₂, a₃; the halves
            // rearranged and added: column c's (l₀ + l₁) + (l₂ + l₃), as `dot` sums it.
            let h01 = _mm256_hadd_pd(a0, a1);
            let h23 = _mm256_hadd_pd(a2, a3);
            let sums = _mm256_add_pd(
                _mm256_permute2f128_pd(h01, h23, 0x20),
                _mm256_permute2f128_pd(h01, h23, 0x31),
            );
            if 4 * g + 4 <= m {
                _mm256_storeu_pd(out.as_mut_ptr().add(4 * g), sums);
            } else {
                let mut last = [0.0; 4];
                _mm256_storeu_pd(last.as_mut_ptr(), sums);
                out[4 * g..].copy_from_slice(&last[..m - 4 * g]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(n: usize, m: usize) -> (Mat<f64>, Vec<f64>) {
        let u = Mat::from_fn(n, m, |i, j| ((i * 7 + j * 13) as f64 * 0.37).sin());
        let x = (0..n).map(|i| (i as f64 * 0.91).cos()).collect();
        (u, x)
    }

    #[test]
    fn every_shape_equals_a_plain_sum_and_the_lanes_of_a_dot_bit_for_bit() {
        for (n, m) in [
            (1, 1),
            (3, 5),
            (4, 4),
            (5, 8),
            (7, 9),
            (51, 51),
            (64, 3),
            (67, 66),
        ] {
            let (u, x) = filled(n, m);
            let mut out = vec![0.0; m];
            transposed_product(&u, &x, &mut out);
            for (k, o) in out.iter().enumerate() {
                let column = u.col_as_slice(k);
                assert_eq!(
                    o.to_bits(),
                    dot(column, &x).to_bits(),
                    "{n} × {m}, column {k}"
                );
                let plain: f64 = column.iter().zip(&x).map(|(c, x)| c * x).sum();
                let size: f64 = column.iter().zip(&x).map(|(c, x)| (c * x).abs()).sum();
                assert!(
                    (o - plain).abs() <= 1e-14 * size,
                    "{n} × {m}, column {k}: {o} vs {plain}"
                );
            }
        }
    }
}
