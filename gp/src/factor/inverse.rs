//! The inverse `L⁻¹` of a lower Cholesky factor, kept beside `L` so that a prediction's
//! `v = L⁻¹ k*` is a set of independent row-block products instead of a triangular solve, whose
//! every row waits for the one before it. Independent blocks vectorize, and two threads can each
//! read half of the factor: a one-point prediction is bound by reading `n²/2` numbers, and two
//! cores read them faster than one (docs/design.md §1.3, "the kept inverse").
//!
//! Storage: the rows of `L⁻¹` in blocks of [`BLOCK_ROWS`], each block row-major over the columns
//! `0..end` it can be non-zero in (the strict upper triangle of a diagonal block is stored as
//! zeros: `n·BLOCK_ROWS/2` numbers in all). The leading rows of an extended factor's inverse are
//! the parent's (`[L₁₁ 0; L₂₁ L₂₂]⁻¹ = [L₁₁⁻¹ 0; −L₂₂⁻¹L₂₁L₁₁⁻¹ L₂₂⁻¹]`), so blocks are shared
//! between a parent and its adapted children.

use std::sync::Arc;

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_inverse::invert_lower_triangular;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::parallelism::InverseSplit;

/// Rows per block.
pub(super) const BLOCK_ROWS: usize = 64;

/// Rows `first..first + rows` of `L⁻¹`, row-major over columns `0..first + rows`.
#[derive(Debug)]
struct RowBlock {
    first: usize,
    rows: usize,
    data: Vec<f64>,
}

impl RowBlock {
    fn end(&self) -> usize {
        self.first + self.rows
    }
    fn view(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(&self.data, self.rows, self.end())
    }
    /// Copies rows `first..first + rows` of a dense lower-triangular `m`.
    fn from_dense(m: MatRef<'_, f64>, first: usize, rows: usize) -> Self {
        let end = first + rows;
        let mut data = Vec::with_capacity(rows * end);
        for i in first..end {
            data.extend((0..end).map(|j| if j <= i { m[(i, j)] } else { 0.0 }));
        }
        Self { first, rows, data }
    }
}

/// The inverse of an extended factor, not made yet: the parent's `L₁₁⁻¹` and the new rows
/// `[Vᵀ L₂₂]` ([`InverseFactor::extend`] on first use, so an adaptation does not pay for it).
#[derive(Debug)]
pub(super) struct PendingExtension {
    pub parent: InverseFactor,
    pub v: Mat<f64>,
    pub l22: Mat<f64>,
}

/// `L⁻¹` of a lower factor, in shared row blocks.
#[derive(Debug, Clone, Default)]
pub(super) struct InverseFactor {
    blocks: Vec<Arc<RowBlock>>,
}

impl InverseFactor {
    /// Inverts the lower factor `l` (only its lower triangle is read).
    pub fn new(l: MatRef<'_, f64>) -> Self {
        let n = l.nrows();
        let mut inv = Mat::<f64>::zeros(n, n);
        invert_lower_triangular(inv.as_mut(), l, Par::Seq);
        let blocks = (0..n)
            .step_by(BLOCK_ROWS)
            .map(|first| {
                let rows = BLOCK_ROWS.min(n - first);
                Arc::new(RowBlock::from_dense(inv.as_ref(), first, rows))
            })
            .collect();
        Self { blocks }
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.blocks.last().map_or(0, |b| b.end())
    }

    /// Numbers stored.
    pub fn stored(&self) -> usize {
        self.blocks.iter().map(|b| b.data.len()).sum()
    }

    /// The inverse of the factor extended by `k` rows `[Vᵀ L₂₂]` (`v`: `n × k`, `l22`: `k × k`
    /// lower): this one's blocks plus one new block `[−L₂₂⁻¹ Vᵀ L₁₁⁻¹, L₂₂⁻¹]`.
    pub fn extend(&self, v: MatRef<'_, f64>, l22: MatRef<'_, f64>) -> Self {
        let (n, k) = (self.len(), l22.nrows());
        assert!(v.nrows() == n && v.ncols() == k, "V is n × k");
        // X = Vᵀ L₁₁⁻¹, block row by block row: X[:, ..end] += V[rows, :]ᵀ · block.
        let mut x = Mat::<f64>::zeros(k, n);
        for b in &self.blocks {
            matmul(
                x.as_mut().subcols_mut(0, b.end()),
                Accum::Add,
                v.subrows(b.first, b.rows).transpose(),
                b.view(),
                1.0,
                Par::Seq,
            );
        }
        solve_lower_triangular_in_place(l22, x.as_mut(), Par::Seq);
        let mut l22_inv = Mat::<f64>::zeros(k, k);
        invert_lower_triangular(l22_inv.as_mut(), l22, Par::Seq);
        let mut data = Vec::with_capacity(k * (n + k));
        for r in 0..k {
            data.extend((0..n).map(|j| -x[(r, j)]));
            data.extend((0..k).map(|j| if j <= r { l22_inv[(r, j)] } else { 0.0 }));
        }
        let mut blocks = self.blocks.clone();
        blocks.push(Arc::new(RowBlock {
            first: n,
            rows: k,
            data,
        }));
        Self { blocks }
    }

    /// The block index that divides the stored numbers most evenly (`1..blocks`): a one-point
    /// product is bound by reading them, so the two threads' times are in their ratio.
    fn balanced_split(&self) -> usize {
        let total = self.stored();
        let mut before = 0;
        let mut best = (usize::MAX, 1);
        for (i, blk) in self.blocks.iter().enumerate().take(self.blocks.len() - 1) {
            before += blk.data.len();
            let imbalance = before.abs_diff(total - before);
            if imbalance < best.0 {
                best = (imbalance, i + 1);
            }
        }
        best.1
    }

    /// `out = L⁻¹ b` for `b` and `out` of `n × p`, in two halves at once when `split` says so
    /// for a factor of this size: on this thread and a helper, or on two of rayon's pool.
    pub fn apply(&self, b: MatRef<'_, f64>, out: MatMut<'_, f64>, split: InverseSplit<'_>) {
        let n = self.len();
        assert!(b.nrows() == n && out.nrows() == n && b.ncols() == out.ncols());
        if !split.splits(n) || self.blocks.len() < 2 {
            apply_blocks(&self.blocks, b, out);
            return;
        }
        let split_at = self.balanced_split();
        let (early, late) = self.blocks.split_at(split_at);
        let at = late[0].first;
        let (top, mut bottom) = out.split_at_row_mut(at);
        let helper = match split {
            InverseSplit::Helper { helper, .. } => helper,
            // `Rayon` (a `Sequential` split does not get here).
            _ => {
                rayon::join(
                    || apply_blocks(early, b, top),
                    || apply_blocks_offset(late, b, bottom, at),
                );
                return;
            }
        };
        // The helper's half owns what it reads: shared blocks and a copy of `b`.
        let late = late.to_vec();
        let rhs = b.to_owned();
        let (late_rows, ()) = helper.run(
            move || {
                let mut rows = Mat::<f64>::zeros(n - at, rhs.ncols());
                apply_blocks_offset(&late, rhs.as_ref(), rows.as_mut(), at);
                rows
            },
            || apply_blocks(early, b, top),
        );
        bottom.copy_from(&late_rows);
    }
}

/// `out = (rows of blocks) · b`, where the blocks start at row 0 of `out`.
fn apply_blocks(blocks: &[Arc<RowBlock>], b: MatRef<'_, f64>, out: MatMut<'_, f64>) {
    apply_blocks_offset(blocks, b, out, 0);
}

/// As [`apply_blocks`], with `out`'s row 0 being row `offset` of `L⁻¹`.
fn apply_blocks_offset(
    blocks: &[Arc<RowBlock>],
    b: MatRef<'_, f64>,
    mut out: MatMut<'_, f64>,
    offset: usize,
) {
    for blk in blocks {
        matmul(
            out.as_mut().subrows_mut(blk.first - offset, blk.rows),
            Accum::Replace,
            blk.view(),
            b.subrows(0, blk.end()),
            1.0,
            Par::Seq,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallelism::HelperThread;

    #[test]
    fn the_two_threads_get_the_most_even_split_of_the_stored_numbers() {
        for n in [640, 1000, 1296, 1302] {
            let inv = InverseFactor::new(Mat::<f64>::identity(n, n).as_ref());
            let sizes: Vec<usize> = inv.blocks.iter().map(|b| b.data.len()).collect();
            let imbalance = |split: usize| {
                let before: usize = sizes[..split].iter().sum();
                before.abs_diff(inv.stored() - before)
            };
            let chosen = inv.balanced_split();
            assert!(
                (1..sizes.len()).contains(&chosen),
                "n = {n}: split {chosen}"
            );
            let best = (1..sizes.len()).map(imbalance).min().unwrap();
            assert_eq!(imbalance(chosen), best, "n = {n}");
        }
    }

    #[test]
    fn a_split_product_equals_the_dense_inverse_times_b() {
        let n = 1296;
        // A well-conditioned lower factor with distinct entries, so a misplaced row would show.
        let l = Mat::<f64>::from_fn(n, n, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => 2.0 + (i % 7) as f64 * 0.1,
            std::cmp::Ordering::Greater => 0.3 * ((i * 31 + j * 17) % 13) as f64 / (n as f64),
            std::cmp::Ordering::Less => 0.0,
        });
        let inv = InverseFactor::new(l.as_ref());
        let helper = HelperThread::start().unwrap();
        let (on_helper, on_rayon) = (
            InverseSplit::Helper {
                helper: &helper,
                min_rows: 640,
            },
            InverseSplit::Rayon { min_rows: 640 },
        );
        for (p, split) in [(1, on_helper), (3, on_helper), (1, on_rayon), (3, on_rayon)] {
            let b = Mat::<f64>::from_fn(n, p, |i, j| ((i + 5 * j) as f64 * 0.37).sin());
            let mut out = Mat::<f64>::zeros(n, p);
            inv.apply(b.as_ref(), out.as_mut(), split);
            // L · out must give back b.
            let back = &l * &out;
            let worst = (0..p)
                .flat_map(|j| (0..n).map(move |i| (i, j)))
                .map(|(i, j)| (back[(i, j)] - b[(i, j)]).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-12,
                "p = {p}, {split:?}: |L·(L⁻¹b) − b| = {worst:e}"
            );
        }
    }
}
