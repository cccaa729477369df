//! The inverse `L⁻¹` of a lower Cholesky factor, kept beside `L` so that a prediction's
//! `v = L⁻¹ k*` is a set of independent row-block products instead of a triangular solve, whose
//! every row waits for the one before it. Independent blocks vectorize, and two threads can each
//! read half of the factor: a one-point prediction is bound by reading `n²/2` numbers, and two
//! cores read them faster than one. (Owner: model work.)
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

/// Rows per block.
pub(crate) const BLOCK_ROWS: usize = 64;

/// Below this many rows one thread reads the factor faster than two can be woken.
const TWO_THREADS_FROM_ROWS: usize = 640;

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
pub(crate) struct PendingExtension {
    pub parent: InverseFactor,
    pub v: Mat<f64>,
    pub l22: Mat<f64>,
}

/// `L⁻¹` of a lower factor, in shared row blocks.
#[derive(Debug, Clone, Default)]
pub(crate) struct InverseFactor {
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

    /// `out = L⁻¹ b` for `b` and `out` of `n × p`; on two threads for large factors.
    pub fn apply(&self, b: MatRef<'_, f64>, out: MatMut<'_, f64>) {
        let n = self.len();
        assert!(b.nrows() == n && out.nrows() == n && b.ncols() == out.ncols());
        if n < TWO_THREADS_FROM_ROWS || self.blocks.len() < 2 {
            apply_blocks(&self.blocks, b, out);
            return;
        }
        // Split where half of the stored numbers lie on each side.
        let half = self.stored() / 2;
        let mut seen = 0;
        let split = self
            .blocks
            .iter()
            .position(|blk| {
                seen += blk.data.len();
                seen >= half
            })
            .map_or(self.blocks.len() - 1, |i| i + 1)
            .clamp(1, self.blocks.len() - 1);
        let (early, late) = self.blocks.split_at(split);
        let at = late[0].first;
        let (top, bottom) = out.split_at_row_mut(at);
        rayon::join(
            || apply_blocks(early, b, top),
            || apply_blocks_offset(late, b, bottom, at),
        );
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
