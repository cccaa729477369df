//! The dashboard: the single offline page ([`page`]), its SVG plot endpoints and the progress
//! stream as server-sent events ([`events`]); query parameters and plots are `mtgp-core`'s
//! `Plots` use case (`docs/dashboard.md`).

mod events;
pub mod page;
mod routes;

pub use routes::router;
