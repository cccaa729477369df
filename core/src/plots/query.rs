//! The plot endpoints' query parameters (`docs/dashboard.md` §1), parsed and checked without any
//! HTTP type: the HTTP edge hands over the decoded `(name, value)` pairs; a [`QueryError`] becomes
//! a 422 naming the field.

mod params;
mod slice;

pub use params::{BandQuery, PlotQuery};
pub use slice::{axis_label, band_title, resolve_band_slice, resolve_output, resolve_tasks};

/// A query parameter that is not acceptable: which one, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct QueryError {
    /// The query parameter, e.g. `fixed`.
    pub field: String,
    /// What is wrong with it, for the problem's `errors[].message`.
    pub message: String,
}

pub(crate) fn bad(field: &str, message: impl Into<String>) -> QueryError {
    QueryError {
        field: field.to_string(),
        message: message.into(),
    }
}

#[cfg(test)]
mod tests;
