//! The dashboard's routes: the page at `/`, the SVG plots and the progress stream
//! (`docs/dashboard.md`). Handlers are thin: the query pairs go to `Plots`, the last event id to
//! `Models::next_event`.

use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::response::{Html, IntoResponse, Response};
use mtgp_core::models::{self, NextEvent};
use mtgp_core::{Models, Plots};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use super::events;
use super::page::index_html;
use crate::AppState;
use crate::error::{ApiResult, Problem};
use crate::extract::Path;

/// The routes of the dashboard.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(dashboard))
        .routes(routes!(band_plot))
        .routes(routes!(features_plot))
        .routes(routes!(similarity_plot))
        .routes(routes!(model_events))
}

/// The decoded query pairs, repeated names kept in order (`task=0g&task=430g`).
fn query_pairs(uri: &Uri) -> Vec<(String, String)> {
    form_urlencoded::parse(uri.query().unwrap_or_default().as_bytes())
        .into_owned()
        .collect()
}

fn svg(document: String) -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], document).into_response()
}

/// An abbreviated plot, as the examples show it.
const SVG_EXAMPLE: &str = "<svg width=\"640\" height=\"400\" viewBox=\"0 0 640 400\" xmlns=\"http://www.w3.org/2000/svg\" class=\"mtgp-plot mtgp-band\" role=\"img\" aria-label=\"c4 over p1\"><title>c4 over p1</title>…</svg>";

/// The dashboard: one HTML page with its style and scripts inlined (no external asset).
#[utoipa::path(get, path = "/", tag = "dashboard",
    responses((status = 200, description = "The dashboard page", content_type = "text/html", body = String,
        example = json!("<!doctype html><html lang=\"en\">…</html>"))))]
async fn dashboard() -> Html<&'static str> {
    Html(index_html())
}

/// Predictive mean with a ±2σ band per task over one input, the others held fixed, with the
/// training rows (thesis Fig. 3.5/3.9). Parameters as in `docs/dashboard.md` §1.1.
#[utoipa::path(get, path = "/v1/models/{id}/plots/band.svg", tag = "dashboard",
    params(
        ("id" = String, Path, description = "Model id"),
        ("output" = Option<String>, Query, description = "Output column (default: the model's first)", example = "c4"),
        ("task" = Option<Vec<String>>, Query, description = "Task to draw; may repeat (default: every task)", style = Form, explode, example = json!(["430g"])),
        ("input" = Option<String>, Query, description = "Input swept along x (default: the first)", example = "p1"),
        ("fixed" = Option<String>, Query, description = "Held values of the other inputs, `col:value` joined by `,` (default: their training means)", example = "p2:1.5,p3:1.5"),
        ("grid" = Option<usize>, Query, description = "Grid points, 2–1000 (default 100)", example = 100, minimum = 2, maximum = 1000),
        ("from" = Option<f64>, Query, description = "Start of the x range (default: the training minimum)"),
        ("to" = Option<f64>, Query, description = "End of the x range (default: the training maximum)"),
        ("include_noise" = Option<bool>, Query, description = "Band from the noisy variance (default false)"),
        ("suggest" = Option<usize>, Query, description = "Mark this many inputs, 0–20, to measure next for each drawn task the model was adapted to: the grid's points `POST /v1/models/{id}/suggest` picks for it, numbered in order (default 0)", minimum = 0, maximum = 20),
        ("width" = Option<u32>, Query, description = "Pixels, 200–4000 (default 640)", minimum = 200, maximum = 4000),
        ("height" = Option<u32>, Query, description = "Pixels, 150–4000 (default 400)", minimum = 150, maximum = 4000),
    ),
    responses((status = 200, description = "The plot, a standalone SVG document", content_type = "image/svg+xml", body = String,
            example = json!(SVG_EXAMPLE)),
        (status = 404, body = Problem, description = "unknown model"), (status = 409, body = Problem, description = "model not ready"),
        (status = 422, body = Problem, description = "a bad query parameter, named in `errors[].field`")))]
async fn band_plot(
    State(s): State<Plots>,
    Path(id): Path<String>,
    uri: Uri,
) -> ApiResult<Response> {
    Ok(svg(s.band(&id, &query_pairs(&uri)).await?))
}

/// The learned task features as a labelled scatter, one scale on both axes (thesis Fig. 3.4).
#[utoipa::path(get, path = "/v1/models/{id}/plots/features.svg", tag = "dashboard",
    params(
        ("id" = String, Path, description = "Model id"),
        ("output" = Option<String>, Query, description = "Output column (default: the model's first)", example = "c4"),
        ("width" = Option<u32>, Query, description = "Pixels, 200–4000 (default 640)", minimum = 200, maximum = 4000),
        ("height" = Option<u32>, Query, description = "Pixels, 150–4000 (default 400)", minimum = 150, maximum = 4000),
    ),
    responses((status = 200, description = "The plot, a standalone SVG document", content_type = "image/svg+xml", body = String,
            example = json!(SVG_EXAMPLE.replace("band", "features"))),
        (status = 404, body = Problem, description = "unknown model"), (status = 409, body = Problem, description = "model not ready"),
        (status = 422, body = Problem, description = "a bad query parameter, or a model without task features")))]
async fn features_plot(
    State(s): State<Plots>,
    Path(id): Path<String>,
    uri: Uri,
) -> ApiResult<Response> {
    Ok(svg(s.features(&id, &query_pairs(&uri)).await?))
}

/// The task similarity matrix `K_t` of one output as a heat map (viridis, with a colour bar).
#[utoipa::path(get, path = "/v1/models/{id}/plots/similarity.svg", tag = "dashboard",
    params(
        ("id" = String, Path, description = "Model id"),
        ("output" = Option<String>, Query, description = "Output column (default: the model's first)", example = "c4"),
        ("width" = Option<u32>, Query, description = "Pixels, 200–4000 (default 640)", minimum = 200, maximum = 4000),
        ("height" = Option<u32>, Query, description = "Pixels, 150–4000 (default 400)", minimum = 150, maximum = 4000),
    ),
    responses((status = 200, description = "The plot, a standalone SVG document", content_type = "image/svg+xml", body = String,
            example = json!(SVG_EXAMPLE.replace("band", "similarity"))),
        (status = 404, body = Problem, description = "unknown model"), (status = 409, body = Problem, description = "model not ready"),
        (status = 422, body = Problem, description = "a bad query parameter, or a model without task similarity")))]
async fn similarity_plot(
    State(s): State<Plots>,
    Path(id): Path<String>,
    uri: Uri,
) -> ApiResult<Response> {
    Ok(svg(s.similarity(&id, &query_pairs(&uri)).await?))
}

/// One server-sent event as a client parses it (`retry`, `id`, `event`, `data` lines); a keep-alive
/// holds only `retry`.
#[derive(utoipa::ToSchema)]
#[schema(example = json!({"retry": 100, "id": "5d0c7e7f3a9b2e41", "event": "progress", "data": "{\"id\":\"5a1c…\",\"status\":\"training\",\"progress\":{\"restart\":2},\"error\":null}"}))]
#[allow(dead_code)] // documents the stream; the events are written by `events::to_sse`
pub struct ServerSentEvent {
    /// Milliseconds before reconnecting.
    retry: Option<u64>,
    /// Pass back as `Last-Event-ID`.
    id: Option<String>,
    /// `progress` (queued or training) or `status` (final).
    event: Option<String>,
    /// The model's `{id, status, progress, error}` as JSON text.
    data: Option<String>,
}

/// Server-sent events of a model's status and progress: each response holds the next change as
/// one event (`progress` while queued or training, `status` for the final state) and a `retry`
/// to reconnect at once with `Last-Event-ID`; `204` once the client holds the final state.
#[utoipa::path(get, path = "/v1/models/{id}/events", tag = "dashboard",
    params(("id" = String, Path, description = "Model id"),
        ("Last-Event-ID" = Option<String>, Header, description = "The id of the last event received")),
    responses((status = 200, description = "One event", content_type = "text/event-stream", body = ServerSentEvent,
            example = json!("retry: 100\nid: 5d0c7e7f3a9b2e41\nevent: progress\ndata: {\"id\":\"5a1c…\",\"status\":\"training\",\"progress\":{\"restart\":2,\"restarts\":3,\"iteration\":41,\"best_objective\":-512.3,\"outputs_done\":0,\"outputs_total\":1},\"error\":null}\n\n")),
        (status = 204, description = "The client holds the final state: stop"),
        (status = 404, body = Problem, description = "unknown model")))]
async fn model_events(
    State(s): State<Models>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let last = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .map(str::trim);
    let body = match s.next_event(&id, last, models::POLL, models::HOLD).await? {
        NextEvent::Done => return Ok(StatusCode::NO_CONTENT.into_response()),
        NextEvent::Event(e) => events::to_sse(&e),
        NextEvent::KeepAlive => events::keep_alive_sse(),
    };
    let mut response = body.into_response();
    let h = response.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/event-stream"),
    );
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    Ok(response)
}
