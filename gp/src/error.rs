//! Errors as values: every failure a caller can reach is a [`GpError`], never a panic.

/// Everything that can go wrong in fitting, predicting or adapting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GpError {
    /// No training rows at all.
    #[error("no training rows")]
    EmptyData,
    /// A task has no training rows (and the task similarity cannot predict it from attributes).
    #[error("task {task:?} has no training rows")]
    EmptyTask {
        /// The task's name.
        task: String,
    },
    /// A value is NaN or infinite.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which array (e.g. "inputs", "outputs", "hyperparameters.lengthscales").
        what: String,
        /// The flat index of the first bad value.
        index: usize,
    },
    /// Lengths that must agree do not.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// What was measured.
        what: String,
        /// The length expected.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A task index or name the model does not know.
    #[error("unknown task {task:?}")]
    UnknownTask {
        /// The task as given.
        task: String,
    },
    /// A setting out of its range (restarts < 1, folds < 2, feature dim 0, ...).
    #[error("invalid {field}: {message}")]
    InvalidSpec {
        /// The setting, named as in the model config (e.g. "objective.folds").
        field: String,
        /// Why it is invalid.
        message: String,
    },
    /// The covariance stayed non positive definite after the whole jitter ladder.
    #[error("covariance matrix is not positive definite even with jitter {jitter:e}")]
    NotPositiveDefinite {
        /// The largest jitter tried.
        jitter: f64,
    },
    /// Every optimizer restart failed.
    #[error("all {restarts} restarts failed; last error: {last}")]
    AllRestartsFailed {
        /// How many restarts were tried.
        restarts: usize,
        /// The last restart's error.
        last: String,
    },
    /// The cancel flag was raised.
    #[error("cancelled")]
    Cancelled,
}
