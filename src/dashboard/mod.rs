//! The dashboard: a single offline web page ([`page`]) and the server-side SVG plots it embeds
//! ([`plots`]). Neither part knows about HTTP or the database: the HTTP layer fills the plot input
//! structs from a model and serves the strings these functions return. The plot endpoints' query
//! parameters are specified in `docs/dashboard.md`.

pub mod page;
pub mod plots;
pub mod query;
