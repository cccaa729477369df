//! `Idempotency-Key` on the POSTs that store: a retry of a request already stored gets the first
//! answer again, marked `Idempotent-Replayed: true`, and stores nothing; the same key with
//! another request is a 422. `mtgp-core`'s `idempotency` keeps the keys with the writes.

use axum::body::Body;
use axum::extract::{MatchedPath, Request};
use axum::http::{HeaderName, HeaderValue, Method, StatusCode, header};
use axum::response::{IntoResponse, Response};
use mtgp_core::Idempotency;
use mtgp_core::idempotency::{Operation, RequestKey};

use super::error::ApiError;

/// The request header.
pub const IDEMPOTENCY_KEY: HeaderName = HeaderName::from_static("idempotency-key");
/// The header marking a replayed answer.
pub const REPLAYED: HeaderName = HeaderName::from_static("idempotent-replayed");

/// `Location: <collection>/<id>` of a created resource (ids are UUIDs: nothing to escape).
pub fn location(collection: &str, id: &str) -> [(HeaderName, HeaderValue); 1] {
    let value = HeaderValue::from_str(&format!("{collection}/{id}"))
        .unwrap_or_else(|_| HeaderValue::from_static("/"));
    [(header::LOCATION, value)]
}

/// Where a replayed answer's resource is, as the first answer said.
fn replayed_location(op: Operation, body: &str) -> Option<HeaderValue> {
    let collection = match op {
        Operation::CreateDataset => "/v1/datasets",
        Operation::CreateModel | Operation::Adapt => "/v1/models",
        Operation::CreateTask | Operation::Upload => return None,
    };
    let v: serde_json::Value = serde_json::from_str(body).ok()?;
    HeaderValue::from_str(&format!("{collection}/{}", v["id"].as_str()?)).ok()
}

/// The storing operations, by route.
fn operation(route: &str) -> Option<Operation> {
    Some(match route {
        "/v1/datasets" => Operation::CreateDataset,
        "/v1/datasets/{dataset}/tasks" => Operation::CreateTask,
        "/v1/datasets/{dataset}/observations" => Operation::Upload,
        "/v1/models" => Operation::CreateModel,
        "/v1/models/{id}/adapt" => Operation::Adapt,
        _ => return None,
    })
}

/// The operation and key of a storing `POST` with an `Idempotency-Key`: the requests the step
/// looks up; it lets every other through untouched.
pub fn keyed(req: &Request) -> Option<(Operation, &HeaderValue)> {
    let op = req
        .extensions()
        .get::<MatchedPath>()
        .and_then(|p| operation(p.as_str()))?;
    if req.method() != Method::POST {
        return None;
    }
    Some((op, req.headers().get(IDEMPOTENCY_KEY)?))
}

/// The middleware (state: the use case and the body limit in bytes).
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn replay_retries<F, Fut>(state: &(Idempotency, usize), req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let Some((op, value)) = keyed(&req) else {
        return next(req).await;
    };
    let value = value.clone();
    // Boxed: the store's future would otherwise sit in every request's future, which the layers
    // above move on each call (docs/performance.md).
    Box::pin(replay_or_run(state, (op, value), req, next)).await
}

/// A `POST` of operation `op` with key `value`: the first answer replayed, or `next` run with
/// the key noted.
async fn replay_or_run<Fut: Future<Output = Response>>(
    (idempotency, body_limit): &(Idempotency, usize),
    (op, value): (Operation, HeaderValue),
    req: Request,
    next: impl FnOnce(Request) -> Fut,
) -> Response {
    let (mut parts, body) = req.into_parts();
    // The fingerprint covers the body: read it here (within the limit), hand it on as read.
    let Ok(bytes) = axum::body::to_bytes(body, *body_limit).await else {
        return ApiError::TooLarge.into_response();
    };
    let content_type = parts
        .headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    let target = parts
        .uri
        .path_and_query()
        .map_or(parts.uri.path(), |p| p.as_str());
    let key = match value.to_str() {
        Ok(text) => RequestKey::new(text, "POST", target, content_type, &bytes),
        Err(_) => RequestKey::new("", "POST", target, content_type, &bytes),
    };
    let key = match key {
        Ok(key) => key,
        Err(e) => return ApiError::from(e).into_response(),
    };
    match idempotency.replay(&key, op).await {
        Ok(Some(first)) => {
            let status = StatusCode::from_u16(first.status).unwrap_or(StatusCode::OK);
            let location = replayed_location(op, &first.body);
            let mut response = (
                status,
                [
                    (
                        header::CONTENT_TYPE,
                        HeaderValue::from_static("application/json"),
                    ),
                    (REPLAYED, HeaderValue::from_static("true")),
                ],
                first.body,
            )
                .into_response();
            if let Some(location) = location {
                response.headers_mut().insert(header::LOCATION, location);
            }
            response
        }
        Ok(None) => {
            parts.extensions.insert(key);
            next(Request::from_parts(parts, Body::from(bytes))).await
        }
        Err(e) => ApiError::from(e).into_response(),
    }
}
