//! The dashboard: a single offline web page ([`page`]) and the server-side SVG plots it embeds,
//! drawn by `mtgp_plot`. Neither part knows about HTTP or the database: the use cases of the plot
//! endpoints (`render`, methods of [`crate::service::Service`]) fill the plot input structs from a
//! cached model, and the HTTP layer serves the strings they return. [`events`] is the progress
//! stream. The endpoints' query parameters are specified in `docs/dashboard.md`.

pub mod events;
pub mod page;
pub mod query;
mod render;
