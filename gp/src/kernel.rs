//! Data kernels and task kernels: value, diagonal, and the contraction of `G = ∂L/∂K` into their
//! own gradients (GPy's `update_gradients_full` design; docs/design.md §1.1, §1.5).
//!
//! * [`input`]: the data kernels `se`, `se_ard`, `matern52` over the inputs: unit-variance
//!   correlations `k_x/σ_f²` and the weight that turns `Δ_d²/l_d²` into `∂k/∂log l_d`.
//! * [`task`]: the `M × M` task covariance `K_t` of every task similarity and its gradients from
//!   the task-level adjoint `G_t = ∂L/∂K_t`.
//! * [`exp`]: the exponential of a slice of values, vectorized, for the correlations above.
//! * [`nearest_spd`]: Higham's (1988) nearest symmetric positive (semi)definite matrix and the
//!   gradient through it.

pub mod exp;
pub mod input;
pub mod nearest_spd;
pub mod task;
