//! The request timeout: a request still unanswered after `--request-timeout-secs` gets a 408
//! problem+json (tower-http's timeout layer answers with an empty body).

use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::extract::Request;
use axum::http::StatusCode;
use axum::response::Response;
use tokio::time::Sleep;

use super::error::problem;

/// The step as a layer of its own (the tests' stacks).
#[cfg(test)]
pub(crate) async fn request_timeout(
    axum::extract::State(limit): axum::extract::State<Duration>,
    req: Request,
    next: axum::middleware::Next,
) -> Response {
    request_timeout_then(limit, Instant::now(), req, |req| next.run(req)).await
}

/// When a request runs out of time, and its timer once it has one.
pub struct Deadline {
    limit: Duration,
    at: tokio::time::Instant,
    timer: Option<Pin<Box<Sleep>>>,
}

impl Deadline {
    /// `limit` after the request arrived at `started`.
    pub fn new(limit: Duration, started: Instant) -> Self {
        Self {
            limit,
            at: tokio::time::Instant::from_std(started + limit),
            timer: None,
        }
    }

    /// The 408 once the deadline has passed; otherwise pending, woken then. Asked only when the
    /// answer is not ready: most are on their first poll, and a timer costs a clock read and
    /// the runtime's handle, so it is made on the first call.
    pub fn poll_expired(&mut self, cx: &mut Context<'_>) -> Poll<Response> {
        let at = self.at;
        let timer = self
            .timer
            .get_or_insert_with(|| Box::pin(tokio::time::sleep_until(at)));
        timer.as_mut().poll(cx).map(|()| timed_out(self.limit))
    }
}

/// Runs the rest of the stack until `limit` after the request arrived at `started`: the step
/// around `next`.
pub async fn request_timeout_then<F, Fut>(
    limit: Duration,
    started: Instant,
    req: Request,
    next: F,
) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let mut deadline = Deadline::new(limit, started);
    let mut answer = std::pin::pin!(next(req));
    std::future::poll_fn(|cx| {
        if let Poll::Ready(response) = answer.as_mut().poll(cx) {
            return Poll::Ready(response);
        }
        deadline.poll_expired(cx)
    })
    .await
}

fn timed_out(limit: Duration) -> Response {
    problem(
        StatusCode::REQUEST_TIMEOUT,
        "timeout",
        "Request timeout",
        format!(
            "the request took longer than {} s (--request-timeout-secs); \
             send fewer points per request",
            limit.as_secs_f64()
        ),
        vec![],
    )
}

#[cfg(test)]
mod tests {
    use axum::Router;
    use axum::body::{Body, to_bytes};
    use axum::http::header;
    use axum::middleware;
    use axum::routing::get;
    use tower::ServiceExt;

    use super::*;

    fn app(limit: Duration) -> Router {
        Router::new()
            .route(
                "/slow",
                get(|| async {
                    tokio::time::sleep(Duration::from_secs(3600)).await;
                    "never"
                }),
            )
            .route("/fast", get(|| async { "ok" }))
            .layer(middleware::from_fn_with_state(limit, request_timeout))
    }

    async fn call(app: Router, path: &str) -> (StatusCode, String, serde_json::Value) {
        let response = app
            .oneshot(Request::get(path).body(Body::empty()).unwrap())
            .await
            .unwrap();
        let status = response.status();
        let media = response
            .headers()
            .get(header::CONTENT_TYPE)
            .map(|v| v.to_str().unwrap().to_owned())
            .unwrap_or_default();
        let body = to_bytes(response.into_body(), usize::MAX).await.unwrap();
        let json = serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null);
        (status, media, json)
    }

    #[tokio::test]
    async fn a_slow_request_gets_a_408_problem_with_a_detail() {
        let (status, media, body) = call(app(Duration::from_millis(50)), "/slow").await;
        assert_eq!(status, StatusCode::REQUEST_TIMEOUT);
        assert_eq!(media, "application/problem+json");
        assert_eq!(body["status"], 408);
        assert_eq!(body["type"], "https://mtgp.dev/problems/timeout");
        assert!(
            body["detail"].as_str().unwrap().contains("0.05 s"),
            "{body}"
        );
    }

    #[tokio::test]
    async fn a_quick_request_passes_through() {
        let response = app(Duration::from_secs(1))
            .oneshot(Request::get("/fast").body(Body::empty()).unwrap())
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK);
        let body = to_bytes(response.into_body(), usize::MAX).await.unwrap();
        assert_eq!(&body[..], b"ok");
    }
}
