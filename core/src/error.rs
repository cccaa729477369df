//! What a use case can fail with, in terms the HTTP layer maps to status codes (its `error.rs`).

use serde::Serialize;

use mtgp_store::{ModelStatus, StoreError};

/// One invalid field of a request.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"field": "observations[3].values.c4", "message": "must be a finite number"}))]
pub struct FieldError {
    /// Where, as a path into the request (`inputs[0]`, `objective.folds`, `line 7`).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl FieldError {
    /// A field error.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Errors of the service's use cases.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// Malformed body: JSON or CSV that does not parse (400).
    #[error("{detail}")]
    Malformed {
        /// What did not parse.
        detail: String,
        /// Where, when known.
        field: Option<String>,
    },
    /// A dataset, task or model that does not exist (404).
    #[error("{0} not found")]
    NotFound(String),
    /// A duplicate name, or a state that forbids the action (409).
    #[error("{0}")]
    Conflict(String),
    /// The model is not ready (409).
    #[error("model is {status}, not ready")]
    NotReady {
        /// Its status.
        status: ModelStatus,
    },
    /// Well-formed but invalid input (422), every problem listed.
    #[error("invalid request")]
    Invalid(Vec<FieldError>),
    /// A content type the endpoint does not take (415).
    #[error("unsupported content type {0:?}")]
    UnsupportedMediaType(String),
    /// The database is out of reach (503 with `Retry-After`): the request may be retried.
    #[error("the database is unavailable")]
    Unavailable(String),
    /// Anything else (500): logged, never shown.
    #[error(transparent)]
    Internal(#[from] anyhow::Error),
}

impl CoreError {
    /// A 422 with one field.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        CoreError::Invalid(vec![FieldError::new(field, message)])
    }
}

impl From<StoreError> for CoreError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound(what) => CoreError::NotFound(what),
            StoreError::Conflict(what) => CoreError::Conflict(what),
            StoreError::Unavailable(why) => CoreError::Unavailable(why),
            StoreError::AtCapacity { busy } => {
                CoreError::Conflict(format!("the dataset already has {busy} models in training"))
            }
            StoreError::Other(e) => CoreError::Internal(e),
        }
    }
}

impl From<mtgp_gp::GpError> for CoreError {
    fn from(e: mtgp_gp::GpError) -> Self {
        use mtgp_gp::GpError as G;
        match e {
            G::InvalidSpec { field, message } => CoreError::invalid(field, message),
            G::UnknownTask { task } => CoreError::invalid("task", format!("unknown task {task:?}")),
            G::DimensionMismatch {
                what,
                expected,
                got,
            } => CoreError::invalid(what, format!("expected {expected} values, got {got}")),
            G::NonFinite { what, index } => {
                CoreError::invalid(format!("{what}[{index}]"), "must be a finite number")
            }
            G::EmptyData => CoreError::invalid("observations", "no rows"),
            G::EmptyTask { task } => {
                CoreError::invalid("tasks", format!("task {task:?} has no rows"))
            }
            // Only new rows reach a factorization synchronously (adapt, conditioning): a stored
            // model was factored when it was fitted.
            G::NotPositiveDefinite { jitter } => CoreError::invalid(
                "observations",
                format!(
                    "these rows make the covariance singular (not positive definite even with \
                     jitter {jitter:e}): duplicate or near-duplicate rows with a tiny noise variance"
                ),
            ),
            other => CoreError::Internal(anyhow::anyhow!(other)),
        }
    }
}

/// Shorthand.
pub type CoreResult<T> = Result<T, CoreError>;
