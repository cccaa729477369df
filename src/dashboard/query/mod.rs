//! The plot endpoints' query parameters (`docs/dashboard.md` §1), parsed and checked without any
//! HTTP type: the HTTP layer hands over the decoded `(name, value)` pairs, resolves the result
//! against the model with the functions here, and maps a [`QueryError`] to a 422 naming the field.

mod params;
mod slice;

pub use params::{BandQuery, DEFAULT_GRID, GRID_RANGE, PlotQuery};
pub use slice::{
    BandSlice, axis_label, band_title, resolve_band_slice, resolve_output, resolve_tasks,
};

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
