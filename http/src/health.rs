//! `/healthz`, `/readyz`, `/metrics`.

use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::IntoResponse;
use metrics_exporter_prometheus::PrometheusHandle;
use mtgp_core::Health;
use serde_json::{Value, json};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::AppState;

/// The routes of this file.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(healthz))
        .routes(routes!(readyz))
        .routes(routes!(metrics))
}

/// The process is alive.
#[utoipa::path(get, path = "/healthz", tag = "health", responses((status = 200, description = "the process is up", body = Object, example = json!({"status": "ok"}))))]
async fn healthz() -> axum::Json<Value> {
    axum::Json(json!({"status": "ok"}))
}

/// The database answers and the workers run.
#[utoipa::path(get, path = "/readyz", tag = "health",
    responses((status = 200, description = "the database answers and the service takes requests", body = Object, example = json!({"status": "ready"})), (status = 503, description = "the database does not answer or the service is shutting down", body = Object, example = json!({"status": "unavailable"}))))]
async fn readyz(State(s): State<Health>) -> impl IntoResponse {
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
    responses((status = 200, description = "the metrics in Prometheus' text format", content_type = "text/plain", body = String, example = json!("# TYPE mtgp_http_requests_total counter\n"))))]
async fn metrics(
    State(s): State<Health>,
    State(handle): State<PrometheusHandle>,
) -> impl IntoResponse {
    if let Ok(counts) = s.job_counts().await {
        for (state, n) in counts {
            metrics::gauge!("mtgp_jobs", "state" => state.as_str()).set(n as f64);
        }
    }
    metrics::gauge!("mtgp_models_cached").set(s.models_cached() as f64);
    handle.run_upkeep();
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        handle.render(),
    )
}
