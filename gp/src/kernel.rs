//! Data kernels and task kernels: value, diagonal, and the contraction of `G = ∂L/∂K` into their
//! own gradients (GPy's `update_gradients_full` design). (Owner: objective work.)
