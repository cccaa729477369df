//! The HTTP API: routers, tower layers (request id, tracing, metrics, body limit, timeout), and the
//! OpenAPI document. Handlers are thin: extract, one service call, respond.

pub mod auth;
pub mod connection;
pub mod dashboard;
pub mod datasets;
pub mod error;
pub mod extract;
pub mod health;
pub mod limits;
pub mod models;
pub mod oip;
pub mod openapi;
pub mod timeout;

use std::time::{Duration, Instant};

use axum::extract::{DefaultBodyLimit, MatchedPath, Request};
use axum::http::{HeaderName, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Extension, Router};
use tower::ServiceBuilder;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

use crate::service::Service;

/// Limits of the HTTP layer.
#[derive(Debug, Clone)]
pub struct HttpSettings {
    /// Largest request body in bytes.
    pub body_limit: usize,
    /// Longest a request may take.
    pub timeout: Duration,
    /// Who may do what.
    pub auth: auth::AuthSettings,
    /// Predictions (predict, evaluate, OIP infer) admitted at once; more are shed with a 503.
    pub max_concurrent_predictions: usize,
    /// The `Retry-After` of a shed prediction, in seconds.
    pub retry_after_secs: u64,
    /// Rows, points, restarts, iterations and training models per dataset.
    pub limits: crate::service::validate::Limits,
}

const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// The whole application.
pub fn app(service: Service, settings: &HttpSettings) -> Router {
    let (router, mut doc) = openapi::routes().split_for_parts();
    auth::openapi::describe(&mut doc);
    let guard = auth::Guard::shared(service.store.clone(), &settings.auth);
    let doc_json = doc.to_pretty_json().unwrap_or_default();
    router
        .route(
            "/openapi.json",
            get(move || async move { ([(header::CONTENT_TYPE, "application/json")], doc_json) }),
        )
        .fallback(error::not_found)
        .method_not_allowed_fallback(error::method_not_allowed)
        .with_state(service)
        .layer(
            ServiceBuilder::new()
                .layer(SetRequestIdLayer::new(REQUEST_ID, MakeRequestUuid))
                .layer(TraceLayer::new_for_http().make_span_with(|req: &Request| {
                    let id = req
                        .headers()
                        .get(REQUEST_ID)
                        .and_then(|v| v.to_str().ok())
                        .unwrap_or_default();
                    tracing::info_span!("request", request_id = %id, method = %req.method(), uri = %req.uri())
                }))
                .layer(PropagateRequestIdLayer::new(REQUEST_ID))
                .layer(middleware::from_fn(connection::close_when_body_unread))
                .layer(middleware::from_fn(record_metrics))
                .layer(middleware::from_fn_with_state(guard, auth::authenticate))
                .layer(middleware::from_fn_with_state(settings.timeout, timeout::request_timeout))
                .layer(middleware::from_fn_with_state(settings.body_limit, limits::body_limit))
                .layer(middleware::from_fn_with_state(
                    limits::PredictionGate::new(
                        settings.max_concurrent_predictions,
                        settings.retry_after_secs,
                    ),
                    limits::shed_predictions,
                ))
                .layer(Extension(settings.limits.clone()))
                .layer(DefaultBodyLimit::max(settings.body_limit)),
        )
}

/// `mtgp_http_requests_total{route,method,status}` and `mtgp_http_request_duration_seconds{route,method}`,
/// labelled by the route template (never by ids).
async fn record_metrics(req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched".to_owned(), |p| p.as_str().to_owned());
    let method = req.method().to_string();
    let started = Instant::now();
    let response = next.run(req).await;
    let status = response.status().as_u16().to_string();
    metrics::histogram!("mtgp_http_request_duration_seconds", "route" => route.clone(), "method" => method.clone())
        .record(started.elapsed().as_secs_f64());
    metrics::counter!("mtgp_http_requests_total", "route" => route, "method" => method, "status" => status).increment(1);
    response.into_response()
}
