//! What every prediction of one task reads that does not depend on its points: the task-kernel
//! row, and on a grid's structure the task's terms of docs/design.md §1.11 (its grid tasks'
//! scaled kernel entries, the gains `(Vᵀ c_g)_b / √H[i, b]`, their row norms and the mean's
//! weights `β`). A known task's are made by its first prediction and kept with the factor
//! ([`FactoredGp::known_terms`]): for a one-point prediction on a grid they would cost more than
//! the point itself (docs/performance.md).

use faer::Mat;

use super::FactoredGp;

/// The point-independent terms of a task's predictions (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct TaskTerms {
    /// `K_t[l, ·]`: the task's kernel entries with every known task.
    pub c: Vec<f64>,
    /// `K_t[l, l]`.
    pub c_self: f64,
    /// On a grid's chain: the task's terms there; `None` for a triangular factor.
    pub grid: Option<GridTaskTerms>,
}

/// A task's terms on a grid's chain: the grid rows of its cross covariance with point `x` are
/// `vec(kx cgᵀ)`, so `F⁻¹` of them is `vec((U_xᵀ kx) ⊙ gain)` row by row.
#[derive(Debug, Clone)]
pub(crate) struct GridTaskTerms {
    /// `σ_f² c[t_a]` of each grid task `a`.
    pub cg: Vec<f64>,
    /// `(Vᵀ c_g)_b / √H[i, b]`, `n_x × M` (`g` of docs/design.md §1.11).
    pub gain: Mat<f64>,
    /// `‖gain[i, ·]‖` (`√d_i` of docs/design.md §1.11): the grid's rows of `F⁻¹ k` have the
    /// squared norm `Σ_i (gain_norm_i w_i)²`.
    pub gain_norm: Vec<f64>,
    /// `β_i = Σ_a cg[a] α[a n_x + i]`: the grid's part of the mean is `kxᵀ β`.
    pub beta: Vec<f64>,
}

impl FactoredGp {
    /// The terms of a task with task-kernel row `c` and self-similarity `c_self`.
    pub(crate) fn task_terms(&self, c: Vec<f64>, c_self: f64) -> TaskTerms {
        let grid = self.l.grid_shape().and_then(|(nx, m)| {
            let tasks = self.data.tasks();
            let cg: Vec<f64> = (0..m)
                .map(|a| self.h.signal_variance * c[tasks[a * nx]])
                .collect();
            let gain = self.l.grid_gain(&cg)?;
            let gain_norm = (0..nx)
                .map(|i| (0..m).map(|b| gain[(i, b)].powi(2)).sum::<f64>().sqrt())
                .collect();
            let beta = (0..nx)
                .map(|i| {
                    cg.iter()
                        .enumerate()
                        .map(|(a, w)| w * self.alpha[a * nx + i])
                        .sum()
                })
                .collect();
            Some(GridTaskTerms {
                cg,
                gain,
                gain_norm,
                beta,
            })
        });
        TaskTerms { c, c_self, grid }
    }

    /// The terms of known task `l`, made on first use.
    pub(crate) fn known_terms(&self, l: usize) -> &TaskTerms {
        self.known_terms[l].get_or_init(|| {
            let (c, c_self) = self.task_row(l);
            self.task_terms(c, c_self)
        })
    }
}
