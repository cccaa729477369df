//! The HTTP API of mtgp: axum routers, the steps around them (request id and tracing span,
//! metrics, authentication, timeout, body limit, prediction shedding, connection guard), the
//! errors and extractors, the OpenAPI document, the Open Inference Protocol view and the
//! dashboard. Handlers are thin: extract, call one use case of `mtgp-core`, respond.

mod auth;
mod connection;
mod dashboard;
mod datasets;
mod edge;
mod error;
mod extract;
mod health;
mod idempotency;
mod limits;
mod metrics;
mod models;
mod oip;
pub mod openapi;
mod request_body;
mod request_span;
mod state;
mod timeout;

use std::time::Duration;

use axum::Router;
use axum::http::header;
use axum::routing::get;
use metrics_exporter_prometheus::PrometheusHandle;
use mtgp_core::Core;

pub use auth::{
    AuthMode, AuthSettings, DEFAULT_CACHE_TTL, DEFAULT_OPEN_PATHS, check_exposure, parse_open_paths,
};
pub use dashboard::page::index_html;
pub use state::AppState;

/// Settings of the HTTP layer.
#[derive(Debug, Clone)]
pub struct HttpSettings {
    /// Largest request body in bytes.
    pub body_limit: usize,
    /// Longest a request may take.
    pub timeout: Duration,
    /// Who may do what.
    pub auth: AuthSettings,
    /// Predictions (predict, evaluate, suggest, OIP infer) admitted at once; more are shed with a 503.
    pub max_concurrent_predictions: usize,
    /// The `Retry-After` of a shed prediction, in seconds.
    pub retry_after_secs: u64,
}

impl Default for HttpSettings {
    fn default() -> Self {
        Self {
            body_limit: 16 << 20,
            timeout: Duration::from_secs(60),
            auth: AuthSettings::default(),
            max_concurrent_predictions: 256,
            retry_after_secs: 1,
        }
    }
}

/// The whole application over `core`; `metrics` renders `GET /metrics`.
pub fn app(core: &Core, metrics: PrometheusHandle, settings: &HttpSettings) -> Router {
    let (router, mut doc) = openapi::routes().split_for_parts();
    auth::openapi::describe(&mut doc);
    let guard = auth::Guard::shared(core.tokens(), &settings.auth);
    let doc_json = openapi::json(&doc);
    router
        .route(
            "/openapi.json",
            get(move || async move { ([(header::CONTENT_TYPE, "application/json")], doc_json) }),
        )
        .fallback(error::not_found)
        .method_not_allowed_fallback(error::method_not_allowed)
        .with_state(AppState::new(core.clone(), metrics))
        .layer(edge::Edge::new(
            guard,
            settings.timeout,
            settings.body_limit,
            limits::PredictionGate::new(
                settings.max_concurrent_predictions,
                settings.retry_after_secs,
            ),
            core.idempotency().clone(),
        ))
}
