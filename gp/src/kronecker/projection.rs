//! `Uᵀ x` for one vector `x`: the projection of one point's kernel values onto a grid's
//! eigenbasis (`GridFactor::project_point`), from a copy of `U` stored by rows.
//!
//! `(Uᵀ x)_k = Σ_i x_i U[i, k]`: read by rows, each `x_i` is broadcast once and multiplied into
//! a whole row, the sums of up to [`MAX_REGISTERS`] four-wide registers staying in registers
//! for the whole pass (51 outputs, the load test's model, are 13 registers: one pass over `x`).
//! By columns of the column-major `U`, each column's dot product needed its own set-up and
//! reduction, and the loop's counting cost as much as the products (docs/performance.md). Each
//! output is one chain of fused multiply-adds in the order of `i`, so every path gives the same
//! bits (tested).

use faer::MatRef;

/// The most four-wide sums one pass over `x` keeps in registers: 13 of the 16, one more for the
/// broadcast `x_i`, the rest free for the compiler.
const MAX_REGISTERS: usize = 13;

/// An `n × m` matrix `U` by rows, each padded with zeros to a multiple of four, so that every
/// load of four is a whole one.
#[derive(Debug, Clone)]
pub struct RowMajor {
    values: Vec<f64>,
    stride: usize,
    rows: usize,
    cols: usize,
}

impl RowMajor {
    pub fn new(u: MatRef<'_, f64>) -> Self {
        let (rows, cols) = (u.nrows(), u.ncols());
        let stride = cols.div_ceil(4) * 4;
        let mut values = vec![0.0; rows * stride];
        for (i, row) in values
            .chunks_exact_mut(stride.max(1))
            .enumerate()
            .take(rows)
        {
            for (k, v) in row[..cols].iter_mut().enumerate() {
                *v = u[(i, k)];
            }
        }
        Self {
            values,
            stride,
            rows,
            cols,
        }
    }

    /// Numbers held, the padding included.
    pub fn stored_len(&self) -> usize {
        self.values.len()
    }

    /// `out ← Uᵀ x`, `x` of length `n` and `out` of length `m`.
    pub fn transposed_product(&self, x: &[f64], out: &mut [f64]) {
        assert!(self.rows == x.len() && self.cols == out.len());
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the processor has AVX2 and FMA (checked above), and the shapes agree
            // (asserted).
            unsafe { self.transposed_product_avx2(x, out) };
            return;
        }
        self.transposed_product_portable(x, out);
    }

    /// [`RowMajor::transposed_product`] without vector instructions: each output's chain of
    /// fused multiply-adds, in the order of `i`.
    fn transposed_product_portable(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for (i, &xi) in x.iter().enumerate() {
            let row = &self.values[i * self.stride..][..self.cols];
            for (o, u) in out.iter_mut().zip(row) {
                *o = u.mul_add(xi, *o);
            }
        }
    }

    /// # Safety
    /// The processor has AVX2 and FMA; `x` is `n` long, `out` `m` long.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn transposed_product_avx2(&self, x: &[f64], out: &mut [f64]) {
        let registers = self.stride / 4;
        let mut first = 0;
        while first < registers {
            let count = (registers - first).min(MAX_REGISTERS);
            let mut sums = [0.0; 4 * MAX_REGISTERS];
            // SAFETY: registers `first..first + count` of every row lie within its stride, the
            // rows within `values` (`x.len()` of them); `sums` holds `4 · count`.
            unsafe {
                let start = self.values.as_ptr().add(4 * first);
                macro_rules! pass {
                    ($($r:literal)*) => {
                        match count {
                            $($r => pass::<$r>(start, self.stride, x, sums.as_mut_ptr()),)*
                            _ => unreachable!("at most {MAX_REGISTERS} registers a pass"),
                        }
                    };
                }
                pass!(1 2 3 4 5 6 7 8 9 10 11 12 13);
            }
            let done = (4 * first).min(self.cols);
            let end = (4 * (first + count)).min(self.cols);
            out[done..end].copy_from_slice(&sums[..end - done]);
            first += count;
        }
    }
}

/// `R` four-wide sums over all of `x`: `sums[0..4R] ← Σ_i x_i row_i[0..4R]`, `row_i` at
/// `start + i · stride`.
///
/// # Safety
/// The processor has AVX2 and FMA; `start + i · stride + 0..4R` is readable for every `i` of
/// `x`, and `sums + 0..4R` writable.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn pass<const R: usize>(start: *const f64, stride: usize, x: &[f64], sums: *mut f64) {
    use std::arch::x86_64::{
        _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };
    let mut acc = [_mm256_setzero_pd(); R];
    let mut row = start;
    for &xi in x {
        let xb = _mm256_set1_pd(xi);
        for (r, a) in acc.iter_mut().enumerate() {
            // SAFETY: as the caller promises.
            *a = _mm256_fmadd_pd(unsafe { _mm256_loadu_pd(row.add(4 * r)) }, xb, *a);
        }
        row = row.wrapping_add(stride);
    }
    for (r, a) in acc.iter().enumerate() {
        // SAFETY: as the caller promises.
        unsafe { _mm256_storeu_pd(sums.add(4 * r), *a) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    fn filled(n: usize, m: usize) -> (Mat<f64>, Vec<f64>) {
        let u = Mat::from_fn(n, m, |i, j| ((i * 7 + j * 13) as f64 * 0.37).sin());
        let x = (0..n).map(|i| (i as f64 * 0.91).cos()).collect();
        (u, x)
    }

    #[test]
    fn every_shape_equals_a_plain_sum_and_one_chain_of_fused_multiply_adds_bit_for_bit() {
        for (n, m) in [
            (1, 1),
            (3, 5),
            (4, 4),
            (5, 8),
            (7, 9),
            (51, 51),
            (64, 3),
            (67, 66),
            (20, 52),
            (9, 53),
            (2, 105),
        ] {
            let (u, x) = filled(n, m);
            let rows = RowMajor::new(u.as_ref());
            let mut out = vec![f64::NAN; m];
            rows.transposed_product(&x, &mut out);
            let mut portable = vec![f64::NAN; m];
            rows.transposed_product_portable(&x, &mut portable);
            for (k, (o, p)) in out.iter().zip(&portable).enumerate() {
                let column = u.col_as_slice(k);
                let chain = column
                    .iter()
                    .zip(&x)
                    .fold(0.0, |acc: f64, (c, x)| c.mul_add(*x, acc));
                assert_eq!(o.to_bits(), chain.to_bits(), "{n} × {m}, column {k}");
                assert_eq!(p.to_bits(), chain.to_bits(), "{n} × {m}, column {k}");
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
