//! A symmetric `N × N` matrix kept as its lower triangle, column after column with no gaps
//! (`N(N+1)/2` numbers): half the memory of a square matrix, and one contiguous pass per product.
//! A suggestion over a thousand candidates keeps one per output, and what a step costs is reading
//! them (docs/performance.md).

/// The lower triangle of a symmetric matrix, packed by columns.
#[derive(Debug, Clone)]
pub(crate) struct PackedLower {
    n: usize,
    values: Vec<f64>,
}

impl PackedLower {
    /// All zeros.
    pub fn zeros(n: usize) -> Self {
        Self {
            n,
            values: vec![0.0; n * (n + 1) / 2],
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    /// Where column `j` (rows `j..n`) starts.
    fn offset(&self, j: usize) -> usize {
        j * self.n - j * j.saturating_sub(1) / 2
    }

    /// Rows `j..n` of column `j`.
    pub fn column(&self, j: usize) -> &[f64] {
        let start = self.offset(j);
        &self.values[start..start + self.n - j]
    }

    /// Rows `j..n` of column `j`, to write.
    pub fn column_mut(&mut self, j: usize) -> &mut [f64] {
        let start = self.offset(j);
        let n = self.n;
        &mut self.values[start..start + n - j]
    }

    /// Entry `(i, j)` of the symmetric matrix.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = (i.max(j), i.min(j));
        self.values[self.offset(j) + i - j]
    }

    /// Column `j` of the symmetric matrix, all `n` rows, into `out`: row `j` left of the
    /// diagonal, then column `j` from the diagonal down.
    pub fn full_column_into(&self, j: usize, out: &mut [f64]) {
        for (i, v) in out[..j].iter_mut().enumerate() {
            *v = self.values[self.offset(i) + j - i];
        }
        out[j..].copy_from_slice(self.column(j));
    }

    /// `out ← S v`, one pass over the triangle.
    pub fn product_into(&self, v: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..self.n {
            let col = self.column(j);
            let (below, rest) = out[j..].split_at_mut(1);
            below[0] += dot(col, &v[j..]);
            let vj = v[j];
            for (o, &s) in rest.iter_mut().zip(&col[1..]) {
                *o += s * vj;
            }
        }
    }
}

/// `aᵀb` with four partial sums, so that the loop vectorizes.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut sums = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            sums[k] += x[k] * y[k];
        }
    }
    sums.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(n: usize) -> (PackedLower, faer::Mat<f64>) {
        let value = |i: usize, j: usize| ((i.max(j) * 31 + i.min(j) * 7) % 13) as f64 - 6.0;
        let mut p = PackedLower::zeros(n);
        for j in 0..n {
            for (k, v) in p.column_mut(j).iter_mut().enumerate() {
                *v = value(j + k, j);
            }
        }
        (p, faer::Mat::from_fn(n, n, value))
    }

    #[test]
    fn entries_columns_and_products_are_those_of_the_square_matrix() {
        for n in [1, 2, 5, 17] {
            let (p, m) = filled(n);
            let mut column = vec![0.0; n];
            for j in 0..n {
                p.full_column_into(j, &mut column);
                for i in 0..n {
                    assert_eq!(p.get(i, j), m[(i, j)]);
                    assert_eq!(column[i], m[(i, j)]);
                }
            }
            let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
            let mut out = vec![0.0; n];
            p.product_into(&v, &mut out);
            for i in 0..n {
                let expected: f64 = (0..n).map(|j| m[(i, j)] * v[j]).sum();
                assert!((out[i] - expected).abs() < 1e-12, "n = {n}, row {i}");
            }
        }
    }
}
