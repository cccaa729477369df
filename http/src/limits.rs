//! Limits of the HTTP layer: the request body size (413) and the number of predictions admitted
//! at once (503 with `Retry-After`), both answered as problem+json on `/v1` and as the Open
//! Inference Protocol's `{"error": ...}` on `/v2`.
//!
//! The body limit itself is held by the request body's wrapper (`request_body`: reading stops
//! once a body, streamed or not, passes it); this step answers a declared `Content-Length` over
//! the limit before any byte is read, and names the limit in every 413.
//!
//! Predictions are shed rather than queued: a request past the limit is answered at once, so a
//! burst cannot pile up an unbounded queue in front of the prediction batcher (`mtgp-core`'s
//! `predict`). A permit is
//! held from admission to the response; the batcher coalesces the admitted requests as before, so
//! the limit costs two atomic operations per request (admission and release).

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use axum::extract::{MatchedPath, Request};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::Response;
use mtgp_core::FieldError;

use super::error::{answer, is_oip};

/// The routes the prediction concurrency limit covers.
const PREDICTION_ROUTES: [&str; 4] = [
    "/v1/models/{id}/predict",
    "/v1/models/{id}/evaluate",
    "/v1/models/{id}/suggest",
    "/v2/models/{id}/infer",
];

/// How many predictions run at once, and what a shed client is told.
#[derive(Debug, Clone)]
pub struct PredictionGate {
    /// Predictions admitted and not yet answered.
    running: Arc<AtomicUsize>,
    limit: usize,
    retry_after_secs: u64,
}

impl PredictionGate {
    /// At most `limit` predictions at once (at least 1); shed ones retry after `retry_after_secs`.
    pub fn new(limit: usize, retry_after_secs: u64) -> Self {
        let limit = limit.max(1);
        Self {
            running: Arc::default(),
            limit,
            retry_after_secs,
        }
    }

    /// A permit when fewer than `limit` predictions run. A counter rather than a semaphore: a
    /// prediction never waits for a permit, so admitting one is a compare-and-swap and releasing
    /// it a decrement, with no waiter list behind a lock.
    pub fn admit(&self) -> Option<Permit> {
        self.running
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < self.limit).then_some(n + 1)
            })
            .ok()
            .map(|_| Permit(self.running.clone()))
    }

    /// Whether the gate covers `req` (a prediction route).
    pub fn covers(req: &Request) -> bool {
        req.extensions()
            .get::<MatchedPath>()
            .is_some_and(|p| PREDICTION_ROUTES.contains(&p.as_str()))
    }

    /// The 503 of a prediction shed on `path`, counted.
    pub fn shed(&self, path: &str) -> Response {
        metrics::counter!("mtgp_predictions_shed_total").increment(1);
        let mut response = limit_response(
            is_oip(path),
            StatusCode::SERVICE_UNAVAILABLE,
            "overloaded",
            "Too many predictions at once",
            format!(
                "{} predictions are already running, the most allowed \
                 (--max-concurrent-predictions); retry after {} s",
                self.limit, self.retry_after_secs
            ),
            "max_concurrent_predictions",
        );
        response.headers_mut().insert(
            header::RETRY_AFTER,
            HeaderValue::from(self.retry_after_secs),
        );
        response
    }
}

/// One admitted prediction, released when dropped.
pub struct Permit(Arc<AtomicUsize>);

impl Drop for Permit {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A problem (on `/v1`) or an OIP error (on `/v2`: `oip`) with `status`, naming `field`.
fn limit_response(
    oip: bool,
    status: StatusCode,
    kind: &str,
    title: &str,
    detail: String,
    field: &str,
) -> Response {
    let errors = vec![FieldError::new(field, detail.clone())];
    answer(oip, status, kind, title, detail, errors)
}

fn too_large(oip: bool, limit: usize) -> Response {
    limit_response(
        oip,
        StatusCode::PAYLOAD_TOO_LARGE,
        "too-large",
        "Request body too large",
        format!("the request body is larger than {limit} bytes (--body-limit-mb)"),
        "body",
    )
}

/// The body limit's part before the request goes on: the 413 of a `Content-Length` over
/// `limit`.
pub fn declared_too_large(limit: usize, req: &Request) -> Option<Response> {
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    declared
        .is_some_and(|n| n > limit as u64)
        .then(|| too_large(is_oip(req.uri().path()), limit))
}

/// The body limit's part on the answer to a request on `/v2` (`oip`) or not: a 413 from below
/// (a body that turned out larger than `limit`) named as the step names it.
pub fn named_too_large(limit: usize, oip: bool, response: Response) -> Response {
    if response.status() == StatusCode::PAYLOAD_TOO_LARGE {
        return too_large(oip, limit);
    }
    response
}

/// 413 for a body over `limit` bytes: at once when `Content-Length` says so, and in place of the
/// extractor's answer when a body (streamed or not) turned out to be larger.
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn body_limit<F, Fut>(limit: usize, req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    if let Some(refused) = declared_too_large(limit, &req) {
        return refused;
    }
    let oip = is_oip(req.uri().path());
    named_too_large(limit, oip, next(req).await)
}

/// The step as a layer of its own (the tests' stacks).
#[cfg(test)]
pub(crate) async fn shed_predictions(
    axum::extract::State(state): axum::extract::State<PredictionGate>,
    req: Request,
    next: axum::middleware::Next,
) -> Response {
    shed_predictions_then(&state, req, |req| next.run(req)).await
}

/// Admits a prediction when a permit is free; otherwise 503 with `Retry-After`.
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn shed_predictions_then<F, Fut>(gate: &PredictionGate, req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    if !PredictionGate::covers(&req) {
        return next(req).await;
    }
    let Some(_permit) = gate.admit() else {
        return gate.shed(req.uri().path());
    };
    next(req).await
}

#[cfg(test)]
mod tests {
    use axum::Router;
    use axum::body::{Body, to_bytes};
    use axum::middleware;
    use axum::routing::post;
    use tokio::sync::Notify;
    use tower::ServiceExt;

    use super::*;

    /// A router whose predict route waits for `release`, behind a gate of one permit.
    fn app(started: Arc<Notify>, release: Arc<Notify>) -> Router {
        let held = move || {
            let (started, release) = (started.clone(), release.clone());
            async move {
                started.notify_one();
                release.notified().await;
                "done"
            }
        };
        Router::new()
            .route("/v1/models/{id}/predict", post(held))
            .route("/v1/models/{id}/cancel", post(|| async { "other" }))
            .layer(middleware::from_fn_with_state(
                PredictionGate::new(1, 7),
                shed_predictions,
            ))
    }

    fn post_to(path: &str) -> Request {
        Request::post(path).body(Body::empty()).unwrap()
    }

    #[tokio::test]
    async fn a_prediction_past_the_limit_is_shed_with_retry_after_and_others_pass() {
        let (started, release) = (Arc::new(Notify::new()), Arc::new(Notify::new()));
        let router = app(started.clone(), release.clone());
        let first = tokio::spawn(router.clone().oneshot(post_to("/v1/models/a/predict")));
        started.notified().await;

        let shed = router
            .clone()
            .oneshot(post_to("/v1/models/b/predict"))
            .await
            .unwrap();
        assert_eq!(shed.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(shed.headers()[header::RETRY_AFTER], "7");
        let body: serde_json::Value =
            serde_json::from_slice(&to_bytes(shed.into_body(), usize::MAX).await.unwrap()).unwrap();
        assert_eq!(body["status"], 503);
        assert_eq!(body["errors"][0]["field"], "max_concurrent_predictions");

        // Routes outside the limit are not counted.
        let other = router
            .clone()
            .oneshot(post_to("/v1/models/a/cancel"))
            .await
            .unwrap();
        assert_eq!(other.status(), StatusCode::OK);

        release.notify_one();
        assert_eq!(first.await.unwrap().unwrap().status(), StatusCode::OK);
        // The permit is back.
        let again = tokio::spawn(router.oneshot(post_to("/v1/models/c/predict")));
        started.notified().await;
        release.notify_one();
        assert_eq!(again.await.unwrap().unwrap().status(), StatusCode::OK);
    }
}
