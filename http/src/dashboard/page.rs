//! The dashboard's single page: HTML, CSS and vanilla JavaScript embedded in the binary, no CDN
//! and no external asset, so it works offline. It reads the service's own endpoints (`openapi/openapi.json`)
//! and the plot endpoints of `docs/dashboard.md`:
//!
//! * `#/` — the overview: `GET /readyz`, `GET /v1/datasets`, `GET /v1/datasets/{id}/tasks`, and
//!   `GET /v1/models` polled every second for status and training progress.
//! * `#/models/{id}` — one model: `GET /v1/models/{id}` (also polled; `GET /v1/models/{id}/events`
//!   is followed when the server offers it), the band, features and similarity SVGs,
//!   hyperparameters and restarts from `training.outputs`, lineage from `parent`.

use std::sync::OnceLock;

const SHELL: &str = include_str!("page/index.html");
const STYLE: &str = include_str!("page/style.css");
/// The scripts in load order: helpers and router first, then the two views.
const SCRIPTS: [&str; 3] = [
    include_str!("page/app.js"),
    include_str!("page/overview.js"),
    include_str!("page/model.js"),
];

/// The whole page, `text/html; charset=utf-8`, with its style and scripts inlined.
pub fn index_html() -> &'static str {
    static PAGE: OnceLock<String> = OnceLock::new();
    PAGE.get_or_init(|| {
        SHELL
            .replace("/*@STYLE@*/", STYLE)
            .replace("/*@SCRIPT@*/", &script())
    })
}

/// The scripts joined in load order.
fn script() -> String {
    SCRIPTS.join("\n")
}

#[cfg(test)]
mod tests;
