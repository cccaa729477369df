//! `/healthz`, `/readyz`, `/metrics`.

use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use serde_json::{Value, json};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::service::Service;

/// The routes of this file.
pub fn router() -> OpenApiRouter<Service> {
    OpenApiRouter::new()
        .routes(routes!(healthz))
        .routes(routes!(readyz))
        .routes(routes!(metrics))
}

/// The process is alive.
#[utoipa::path(get, path = "/healthz", tag = "health", responses((status = 200, body = Object, example = json!({"status": "ok"}))))]
async fn healthz() -> axum::Json<Value> {
    axum::Json(json!({"status": "ok"}))
}

/// The database answers and the workers run.
#[utoipa::path(get, path = "/readyz", tag = "health",
    responses((status = 200, body = Object, example = json!({"status": "ready"})), (status = 503, body = Object, example = json!({"status": "unavailable"}))))]
async fn readyz(State(s): State<Service>) -> impl IntoResponse {
    if s.ready().await {
        (StatusCode::OK, axum::Json(json!({"status": "ready"})))
    } else {
        (
            StatusCode::SERVICE_UNAVAILABLE,
            axum::Json(json!({"status": "unavailable"})),
        )
    }
}

/// Prometheus text exposition.
#[utoipa::path(get, path = "/metrics", tag = "health",
    responses((status = 200, content_type = "text/plain", body = String, example = json!("# TYPE mtgp_http_requests_total counter\n"))))]
async fn metrics(State(s): State<Service>) -> impl IntoResponse {
    if let Ok(counts) = s.store.job_counts().await {
        for state in ["queued", "running", "succeeded", "failed", "cancelled"] {
            let n = counts
                .iter()
                .find(|(st, _)| st == state)
                .map_or(0, |(_, n)| *n);
            metrics::gauge!("mtgp_jobs", "state" => state).set(n as f64);
        }
    }
    metrics::gauge!("mtgp_models_cached").set(s.cache.len() as f64);
    let handle = crate::telemetry::metrics_handle();
    handle.run_upkeep();
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        handle.render(),
    )
}
