//! The threads the crate's dense work may use, chosen by its caller (in the manner of faer's
//! `Par`): the crate starts no thread of its own and keeps none. Two threads pay off only for
//! large matrices and only when the machine has a core to spare, which the caller knows and the
//! crate does not.
//!
//! * [`Parallelism`]: the `n³` factorizations and products of a fit and of a posterior's
//!   factorization, and the `O(n²)` passes over the covariance (docs/design.md §1.2, §1.5).
//! * [`InverseSplit`]: how a prediction of a few points reads the kept `L⁻¹` (docs/design.md
//!   §1.3): on the calling thread, on a [`HelperThread`], or on two of rayon's threads.
//! * [`HelperThread`]: a thread the caller starts, owns and drops, which reads half of such a
//!   prediction.

mod helper_thread;

pub use helper_thread::HelperThread;

use faer::Par;

/// Threads for the dense `n × n` work of fitting and of factoring a posterior's covariance:
/// faer's `n³` kernels (Cholesky, inverses, products) on threads of rayon's pool, and the `O(n²)`
/// passes (the data-kernel Gram matrix, the contraction of the adjoint) split in two, for matrices
/// of at least `min_rows` rows. Smaller matrices, and every matrix by default, are worked on by
/// the calling thread.
///
/// The parallel kernels may round differently from the sequential ones, so a fit is bit-for-bit
/// reproducible for a given seed *and* a given `Parallelism`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parallelism {
    par: Par,
    min_rows: usize,
}

impl Parallelism {
    /// Everything on the calling thread.
    pub const SEQUENTIAL: Self = Self {
        par: Par::Seq,
        min_rows: 0,
    };

    /// `threads` threads of rayon's global pool (0: as many as the pool has) for matrices of at
    /// least `min_rows` rows.
    pub fn rayon(threads: usize, min_rows: usize) -> Self {
        Self {
            par: Par::rayon(threads),
            min_rows,
        }
    }

    /// Whether it lends threads at all (independent pieces of work may then run side by side).
    pub(crate) fn is_parallel(self) -> bool {
        !matches!(self.par, Par::Seq)
    }

    /// faer's parallelism for an `n × n` matrix.
    pub(crate) fn for_rows(self, n: usize) -> Par {
        if n >= self.min_rows {
            self.par
        } else {
            Par::Seq
        }
    }
}

impl Default for Parallelism {
    fn default() -> Self {
        Self::SEQUENTIAL
    }
}

/// How a prediction of a few points (the kept-inverse path of docs/design.md §1.3) reads the kept
/// `L⁻¹` of a factor of at least `min_rows` rows: in two halves of its row blocks at once. Such a
/// prediction is bound by reading `n²/2` numbers, which two cores read faster than one; for a
/// small factor one thread finishes before a second one could be woken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InverseSplit<'a> {
    /// Both halves on the calling thread.
    #[default]
    Sequential,
    /// The calling thread reads one half and `helper` the other. The fastest for a caller that
    /// predicts alone: the helper is awake, where rayon's pool would have to be woken. When another
    /// caller holds the helper, both halves run on the calling thread.
    Helper {
        /// The thread that reads the other half.
        helper: &'a HelperThread,
        /// The smallest factor split.
        min_rows: usize,
    },
    /// Two threads of rayon's pool: for callers that run several predictions at once (several
    /// outputs on several threads), whose work stealing balances them.
    Rayon {
        /// The smallest factor split.
        min_rows: usize,
    },
}

impl InverseSplit<'_> {
    /// Whether a factor of `n` rows is read in two halves.
    pub(crate) fn splits(self, n: usize) -> bool {
        match self {
            Self::Sequential => false,
            Self::Helper { min_rows, .. } | Self::Rayon { min_rows } => n >= min_rows,
        }
    }
}
