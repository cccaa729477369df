//! The factor of a child extended by `k` new rows without refactoring (docs/design.md §1.2,
//! "the bordered factor"): `L₂₁ = Vᵀ` with `V = L₁₁⁻¹ K_on`, `L₂₂ = chol(K_nn + D − VᵀV)`, the
//! task matrix bordered by a new task's row, and the parent's kept inverse to extend on the
//! child's first few-point prediction.

use std::sync::Arc;

use faer::Mat;

use super::FactoredGp;
use super::inverse::PendingExtension;
use super::lower::LowerFactor;
use crate::hyperparameters::Hyperparameters;
use crate::spec::ModelSpec;
use crate::training_data::TrainingData;

/// The new rows' blocks of an extended factor.
pub(crate) struct Border {
    /// `V = L₂₁ᵀ`, `n × k`.
    pub v: Mat<f64>,
    /// `L₂₂`, `k × k` lower.
    pub l22: Mat<f64>,
    /// For rows of a new task: its task-kernel row over the known tasks and its self-similarity.
    pub new_task: Option<(Vec<f64>, f64)>,
}

impl FactoredGp {
    /// This GP with the rows of `border` appended; `spec`, `data` and `h` are the child's (data
    /// and hyperparameters in normalized units, the parent's rows first).
    pub fn extended(
        &self,
        spec: ModelSpec,
        data: TrainingData,
        h: Hyperparameters,
        border: &Border,
    ) -> Self {
        // The parent's factor bordered by the new rows, not copied (see `lower.rs`).
        let l = LowerFactor::bordered(self.l.clone(), border.v.clone(), border.l22.clone());
        let task_matrix = match &border.new_task {
            Some((c, c_self)) => {
                let m = self.task_matrix.nrows();
                Mat::from_fn(m + 1, m + 1, |a, b| match (a == m, b == m) {
                    (false, false) => self.task_matrix[(a, b)],
                    (true, true) => *c_self,
                    (true, false) => c[b],
                    (false, true) => c[a],
                })
            }
            None => self.task_matrix.clone(),
        };
        // The parent's inverse, when it has one, extends at `O(n²k)` on the child's first
        // prediction; otherwise the child inverts its own factor then.
        let pending = self.inverse.get().map(|parent| {
            Arc::new(PendingExtension {
                parent: parent.clone(),
                v: border.v.clone(),
                l22: border.l22.clone(),
            })
        });
        // A factor in its own row order keeps it: the parent's rows in theirs, then the new rows.
        let (data, order) = match &self.order {
            Some(parent) => {
                let order: Vec<usize> = parent
                    .iter()
                    .copied()
                    .chain(parent.len()..data.len())
                    .collect();
                let data = data
                    .select(&order)
                    .expect("a permutation of the child's rows");
                (data, Some(order.into()))
            }
            None => (data, None),
        };
        Self::new(spec, data, order, h, task_matrix, l, self.jitter, pending)
    }
}
