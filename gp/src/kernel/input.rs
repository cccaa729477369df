//! Data kernels on inputs scaled by their length scales, `s_d = x_d / l_d` (docs/design.md §1.1):
//!
//! * `se`, `se_ard`: `k = exp(-½ r²)`, `r² = Σ_d (s_d − s'_d)²` (`se` shares one `l`);
//! * `matern52`: `k = (1 + √5 r + 5r²/3) exp(−√5 r)` (R&W eq. 4.17, ν = 5/2), one `l` per input.
//!
//! Both have `∂k/∂log l_d = w(r) · (s_d − s'_d)²` with `w = k` for SE and
//! `w = (5/3)(1 + √5 r) exp(−√5 r)` for Matérn 5/2, so every length-scale gradient is one
//! `O(n²)` contraction against the same weights.

use faer::{Mat, MatMut};

use super::exp::exp_nonpositive_in_place;
use crate::spec::DataKernel;

const SQRT5: f64 = 2.236_067_977_499_79;

/// The length scale of input `d` (`se` has a single shared one).
#[track_caller]
pub fn lengthscale(kernel: DataKernel, lengthscales: &[f64], d: usize) -> f64 {
    match kernel {
        DataKernel::Se => lengthscales[0],
        DataKernel::SeArd | DataKernel::Matern52 => lengthscales[d],
    }
}

/// Number of length scales the kernel has for `dim` inputs.
pub fn lengthscale_count(kernel: DataKernel, dim: usize) -> usize {
    match kernel {
        DataKernel::Se => 1,
        DataKernel::SeArd | DataKernel::Matern52 => dim,
    }
}

/// Row-major points divided by their length scales: `s_{i,d} = x_{i,d} / l_d`.
#[track_caller]
pub fn scale_inputs(kernel: DataKernel, lengthscales: &[f64], x: &[f64], dim: usize) -> Vec<f64> {
    assert_eq!(
        x.len() % dim,
        0,
        "inputs are not a multiple of the dimension"
    );
    assert_eq!(lengthscales.len(), lengthscale_count(kernel, dim));
    let inv: Vec<f64> = (0..dim)
        .map(|d| 1.0 / lengthscale(kernel, lengthscales, d))
        .collect();
    x.iter()
        .enumerate()
        .map(|(k, v)| v * inv[k % dim])
        .collect()
}

/// Squared distance of two scaled points.
#[inline]
pub fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum()
}

/// The unit-variance correlation at scaled squared distance `r2`.
#[inline]
pub fn correlation(kernel: DataKernel, r2: f64) -> f64 {
    match kernel {
        DataKernel::Se | DataKernel::SeArd => (-0.5 * r2).exp(),
        DataKernel::Matern52 => {
            let r = r2.sqrt();
            (1.0 + SQRT5 * r + 5.0 / 3.0 * r2) * (-SQRT5 * r).exp()
        }
    }
}

/// `v ← correlation(kernel, v)` for every squared distance of `v`, with the exponentials of the
/// whole slice in one vectorized loop ([`super::exp`]); within a few ulp of [`correlation`].
pub fn correlations_in_place(kernel: DataKernel, v: &mut [f64]) {
    match kernel {
        DataKernel::Se | DataKernel::SeArd => {
            v.iter_mut().for_each(|x| *x *= -0.5);
            exp_nonpositive_in_place(v);
        }
        DataKernel::Matern52 => {
            // The polynomial needs r² after the exponential has overwritten it: in chunks on the stack.
            const CHUNK: usize = 256;
            let mut r2 = [0.0; CHUNK];
            for chunk in v.chunks_mut(CHUNK) {
                let r2 = &mut r2[..chunk.len()];
                r2.copy_from_slice(chunk);
                chunk.iter_mut().for_each(|x| *x = -SQRT5 * x.sqrt());
                exp_nonpositive_in_place(chunk);
                for (x, &d2) in chunk.iter_mut().zip(r2.iter()) {
                    *x *= 1.0 + SQRT5 * d2.sqrt() + 5.0 / 3.0 * d2;
                }
            }
        }
    }
}

/// `w(r)` with `∂k/∂log l_d = w · (s_d − s'_d)²`, from `r2` and the correlation `k` at `r2`
/// (no second exponential: for Matérn `exp(−√5 r) = k / (1 + √5 r + 5r²/3)`).
#[inline]
pub fn lengthscale_weight(kernel: DataKernel, r2: f64, k: f64) -> f64 {
    match kernel {
        DataKernel::Se | DataKernel::SeArd => k,
        DataKernel::Matern52 => {
            let r = r2.sqrt();
            5.0 / 3.0 * (1.0 + SQRT5 * r) * k / (1.0 + SQRT5 * r + 5.0 / 3.0 * r2)
        }
    }
}

/// Lower triangle (with diagonal) of the unit-variance Gram matrix of scaled points `s`
/// (row-major `n × dim`); the strict upper triangle is left zero.
pub fn gram_lower(kernel: DataKernel, s: &[f64], dim: usize) -> Mat<f64> {
    gram_lower_threads(kernel, s, dim, 1)
}

/// The column where the lower triangle of an `n × n` matrix splits into two equal halves of
/// work: `(n − j)² = n²/2`.
pub fn balanced_split(n: usize) -> usize {
    ((n as f64) * (1.0 - std::f64::consts::FRAC_1_SQRT_2)) as usize
}

/// [`gram_lower`] on one or two threads (the columns split where the work halves).
pub fn gram_lower_threads(kernel: DataKernel, s: &[f64], dim: usize, threads: usize) -> Mat<f64> {
    let n = s.len() / dim;
    let mut k = Mat::<f64>::zeros(n, n);
    gram_lower_into(&mut k, kernel, s, dim, threads);
    k
}

/// [`gram_lower_threads`] into `k` (`n × n`); its strict upper triangle is left as it was.
#[track_caller]
pub fn gram_lower_into(
    k: &mut Mat<f64>,
    kernel: DataKernel,
    s: &[f64],
    dim: usize,
    threads: usize,
) {
    let n = s.len() / dim;
    assert!(k.nrows() == n && k.ncols() == n, "k is n × n");
    if threads < 2 || n < 64 {
        fill_gram(k.as_mut(), 0, kernel, s, dim);
    } else {
        let split = balanced_split(n);
        let (left, right) = k.as_mut().split_at_col_mut(split);
        std::thread::scope(|scope| {
            scope.spawn(|| fill_gram(left, 0, kernel, s, dim));
            fill_gram(right, split, kernel, s, dim);
        });
    }
}

/// Clears the upper halves of the 256-bit vector registers before a loop of kernel values.
///
/// faer's AVX kernels can return with those halves in use. The loops of this crate are compiled
/// for plain SSE2 and call the C library's `exp` (AVX-encoded): with the halves in use, measured
/// on this project's machines, every `exp` of a loop then costs about ten times as much (a
/// 1,000 × 1,000 correlation matrix 160 ms instead of 17 ms; docs/performance.md). One
/// `vzeroupper` before the loop avoids it; without AVX there is nothing to clear.
#[inline]
pub fn clear_upper_registers() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX (checked above). `vzeroupper` zeroes the upper halves of
        // the ymm registers, which hold no value across this call: the call is not inlined into
        // code compiled without AVX, and the calling convention treats those registers as
        // clobbered by any call.
        unsafe { std::arch::x86_64::_mm256_zeroupper() }
    }
}

/// Fills columns `first..first + block.ncols()` of the lower triangle.
fn fill_gram(mut block: MatMut<'_, f64>, first: usize, kernel: DataKernel, s: &[f64], dim: usize) {
    clear_upper_registers();
    let n = block.nrows();
    for c in 0..block.ncols() {
        let j = first + c;
        let sj = &s[j * dim..(j + 1) * dim];
        let col = block
            .as_mut()
            .col_mut(c)
            .try_as_col_major_mut()
            .expect("owned matrices have contiguous columns")
            .as_slice_mut();
        col[j] = 1.0;
        for i in j + 1..n {
            col[i] = sq_dist(&s[i * dim..(i + 1) * dim], sj);
        }
        correlations_in_place(kernel, &mut col[j + 1..]);
    }
}

/// Unit-variance cross correlation of scaled point sets `a` (`p × dim`) and `b` (`q × dim`).
pub fn cross(kernel: DataKernel, a: &[f64], b: &[f64], dim: usize) -> Mat<f64> {
    clear_upper_registers();
    let (p, q) = (a.len() / dim, b.len() / dim);
    let mut k = Mat::<f64>::zeros(p, q);
    for j in 0..q {
        correlations_with(
            kernel,
            a,
            &b[j * dim..(j + 1) * dim],
            dim,
            k.col_as_slice_mut(j),
        );
    }
    k
}

/// [`cross`] of the points `a` with one point `b` (`dim` wide) into `out` (`p` long).
pub fn cross_into(kernel: DataKernel, a: &[f64], b: &[f64], dim: usize, out: &mut [f64]) {
    clear_upper_registers();
    correlations_with(kernel, a, b, dim, out);
}

fn correlations_with(kernel: DataKernel, a: &[f64], b: &[f64], dim: usize, out: &mut [f64]) {
    if let [c] = b {
        // One input: a loop the compiler vectorizes (the same values as `sq_dist`).
        for (v, x) in out.iter_mut().zip(a) {
            *v = (x - c) * (x - c);
        }
    } else {
        for (v, p) in out.iter_mut().zip(a.chunks_exact(dim)) {
            *v = sq_dist(p, b);
        }
    }
    correlations_in_place(kernel, out);
}
