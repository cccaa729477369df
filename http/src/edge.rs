//! The service's own steps as one tower layer: the request id and tracing span, the connection
//! guard, metrics, auth, the request timeout, the body limit, prediction shedding and idempotent
//! replays, in that order (outermost first), each a function of its module.
//!
//! Why one layer, and why written out as a service: every layer around a route costs, per
//! request, a clone of the service below it, a boxed future and a move of the request into each
//! step's future (docs/performance.md, "Where a single-point prediction's time goes"). Here a
//! request whose steps need not wait for anything before the handler (every one but those
//! presenting a bearer token where one is checked, or an `Idempotency-Key` on a storing `POST`)
//! goes through the steps' parts before the handler in [`Service::call`], by reference, and the
//! route's own future is polled in place, the parts on the answer applied when it is ready.
//! The others run the same steps as `async` functions nested around the route (one boxed future),
//! which is also how the tests drive a step alone.

use std::convert::Infallible;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll, ready};
use std::time::{Duration, Instant};

use axum::extract::Request;
use axum::response::Response;
use mtgp_core::Idempotency;
use tower::{Layer, Service};

use super::auth::{self, Guard};
use super::connection;
use super::error::is_oip;
use super::idempotency;
use super::limits::{self, Permit, PredictionGate};
use super::metrics::{self, RequestMetrics};
use super::request_body::{self, BodyRead};
use super::request_span::{self, Trace};
use super::timeout::{self, Deadline};

/// What the steps need; cheap to clone.
#[derive(Clone)]
pub struct Edge(Arc<Steps>);

struct Steps {
    metrics: RequestMetrics,
    guard: Arc<Guard>,
    timeout: Duration,
    body_limit: usize,
    gate: PredictionGate,
    replays: (Idempotency, usize),
}

impl Edge {
    /// The steps over their settings.
    pub fn new(
        guard: Arc<Guard>,
        timeout: Duration,
        body_limit: usize,
        gate: PredictionGate,
        idempotency: Idempotency,
    ) -> Self {
        Self(Arc::new(Steps {
            metrics: RequestMetrics::default(),
            guard,
            timeout,
            body_limit,
            gate,
            replays: (idempotency, body_limit),
        }))
    }
}

impl<S> Layer<S> for Edge {
    type Service = EdgeService<S>;

    fn layer(&self, inner: S) -> EdgeService<S> {
        EdgeService {
            inner,
            edge: self.clone(),
        }
    }
}

/// The steps around a route.
#[derive(Clone)]
pub struct EdgeService<S> {
    inner: S,
    edge: Edge,
}

impl<S> Service<Request> for EdgeService<S>
where
    S: Service<Request, Response = Response, Error = Infallible> + Clone + Send + 'static,
    S::Future: Send + Unpin + 'static,
{
    type Response = Response;
    type Error = Infallible;
    type Future = EdgeFuture<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, mut req: Request) -> EdgeFuture<S::Future> {
        // One clock read for the steps that time the request (the trace, metrics, the timeout).
        let started = Instant::now();
        let s = &*self.edge.0;
        let auth = auth::check(&s.guard, &req);
        if matches!(auth, auth::Check::Verify(_)) || idempotency::keyed(&req).is_some() {
            return self.waiting(req, started);
        }
        // Nothing before the handler logs: the span is entered only around the answer's polls.
        let trace = request_span::begin(&mut req);
        let body = request_body::guard(&mut req, s.body_limit);
        let pending = metrics::begin(&req);
        let finish = Finish {
            started,
            trace,
            body,
            pending,
        };
        let before = match auth {
            auth::Check::Refused(response) => Err(response),
            _ => limits::declared_too_large(s.body_limit, &req).map_or(Ok(()), Err),
        };
        let permit = match before {
            Ok(()) if PredictionGate::covers(&req) => match s.gate.admit() {
                Some(permit) => Ok(Some(permit)),
                None => Err(s.gate.shed(req.uri().path())),
            },
            Ok(()) => Ok(None),
            Err(refused) => Err(refused),
        };
        let state = match permit {
            Ok(permit) => State::Running(Running {
                oip: is_oip(req.uri().path()),
                answer: self.inner.call(req),
                deadline: Deadline::new(s.timeout, started),
                body_limit: s.body_limit,
                permit,
                metrics: s.metrics.clone(),
                finish,
            }),
            Err(refused) => State::Answered(Some(finish.apply(&s.metrics, refused))),
        };
        EdgeFuture(state)
    }
}

impl<S> EdgeService<S>
where
    S: Service<Request, Response = Response, Error = Infallible> + Clone + Send + 'static,
    S::Future: Send + 'static,
{
    /// A request that may wait before its handler: the steps nested as `async` functions.
    fn waiting(&mut self, req: Request, started: Instant) -> EdgeFuture<S::Future> {
        // The ready service goes with the request; a fresh clone stays for the next.
        let clone = self.inner.clone();
        let mut inner = std::mem::replace(&mut self.inner, clone);
        let edge = self.edge.clone();
        let next = move |req| {
            let answer = inner.call(req);
            async move {
                match answer.await {
                    Ok(response) => response,
                    Err(never) => match never {},
                }
            }
        };
        EdgeFuture(State::Nested(Box::pin(async move {
            nested(&edge, started, req, next).await
        })))
    }
}

/// The steps as `async` functions around `next`, in the order of the module's list.
async fn nested<F, Fut>(edge: &Edge, started: Instant, req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let s = &*edge.0;
    request_span::traced(req, started, |req| {
        connection::close_when_body_unread(s.body_limit, req, |req| {
            metrics::record(&s.metrics, req, started, |req| {
                auth::authenticate(&s.guard, req, |req| {
                    timeout::request_timeout_then(s.timeout, started, req, |req| {
                        limits::body_limit(s.body_limit, req, |req| {
                            limits::shed_predictions_then(&s.gate, req, |req| {
                                idempotency::replay_retries(&s.replays, req, next)
                            })
                        })
                    })
                })
            })
        })
    })
    .await
}

/// The answer of a request through the steps.
pub struct EdgeFuture<F>(State<F>);

enum State<F> {
    /// Answered by a step before the handler (the steps' parts on the answer applied), or
    /// taken.
    Answered(Option<Response>),
    /// At the handler, its future polled in place.
    Running(Running<F>),
    /// Through the nested steps.
    Nested(Pin<Box<dyn Future<Output = Response> + Send>>),
}

/// A request at its handler, and what the steps do with the answer.
struct Running<F> {
    answer: F,
    deadline: Deadline,
    /// For the body limit's part on the answer.
    body_limit: usize,
    oip: bool,
    /// The prediction gate's, held until the answer.
    permit: Option<Permit>,
    metrics: RequestMetrics,
    finish: Finish,
}

/// The parts on the answer of the steps above auth: metrics, the connection guard, the trace.
struct Finish {
    started: Instant,
    trace: Trace,
    body: BodyRead,
    pending: metrics::Pending,
}

impl Finish {
    fn apply(self, metrics: &RequestMetrics, mut response: Response) -> Response {
        {
            let _entered = self.trace.span().enter();
            self.pending
                .end(metrics, response.status().as_u16(), self.started);
            connection::close_when_unread(&self.body, &mut response);
        }
        self.trace.end(self.started, &mut response);
        response
    }
}

impl<F> Running<F>
where
    F: Future<Output = Result<Response, Infallible>> + Unpin,
{
    /// The handler's answer, or the timeout's; the body limit's part applied to the first.
    /// Polled in the request's span.
    fn poll_answer(&mut self, cx: &mut Context<'_>) -> Poll<Response> {
        let _entered = self.finish.trace.span().enter();
        if let Poll::Ready(answered) = Pin::new(&mut self.answer).poll(cx) {
            let response = match answered {
                Ok(response) => response,
                Err(never) => match never {},
            };
            self.permit = None;
            return Poll::Ready(limits::named_too_large(self.body_limit, self.oip, response));
        }
        self.deadline.poll_expired(cx)
    }
}

impl<F> Future for EdgeFuture<F>
where
    F: Future<Output = Result<Response, Infallible>> + Unpin,
{
    type Output = Result<Response, Infallible>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let state = &mut self.get_mut().0;
        let response = match state {
            State::Answered(response) => response.take().expect("polled after its answer"),
            State::Nested(nested) => ready!(nested.as_mut().poll(cx)),
            State::Running(running) => {
                let response = ready!(running.poll_answer(cx));
                // Drops the handler's future (a timed-out one is cancelled) and the permit.
                let State::Running(running) = std::mem::replace(state, State::Answered(None))
                else {
                    unreachable!("matched above")
                };
                let Running {
                    metrics, finish, ..
                } = running;
                finish.apply(&metrics, response)
            }
        };
        Poll::Ready(Ok(response))
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use axum::Router;
    use axum::body::{Body, to_bytes};
    use axum::http::{HeaderMap, StatusCode, header};
    use axum::middleware::{self, Next};
    use axum::routing::{get, post};
    use mtgp_core::{Core, CoreSettings};
    use tower::ServiceExt;

    use super::*;
    use crate::auth::{AuthMode, AuthSettings};
    use crate::extract;
    use crate::request_span::REQUEST_ID;

    /// Routes that read their body, leave it unread, wait past the timeout and fail.
    fn routes() -> Router {
        Router::new()
            .route(
                "/v1/models/{id}/predict",
                post(|body: extract::Body| async move { body.bytes.len().to_string() }),
            )
            .route(
                "/v2/models/{id}/infer",
                post(|body: extract::Body| async move { body.bytes.len().to_string() }),
            )
            .route("/v1/models/{id}/cancel", post(|| async { "cancelled" }))
            .route(
                "/v1/models/{id}/slow",
                get(|| async {
                    tokio::time::sleep(Duration::from_secs(3600)).await;
                    "never"
                }),
            )
            .route(
                "/v1/models/{id}/fail",
                get(|| async { StatusCode::INTERNAL_SERVER_ERROR }),
            )
    }

    /// The cases, each a fresh request.
    async fn requests() -> Vec<Request> {
        let post_to = |path: &str| Request::post(path.to_owned());
        vec![
            post_to("/v1/models/m/predict")
                .body(Body::from("0123456789"))
                .unwrap(),
            // A second prediction: the first one's permit (the gate admits one) is back.
            post_to("/v1/models/m/predict")
                .header(REQUEST_ID, "client-id")
                .body(Body::from("01234567"))
                .unwrap(),
            post_to("/v1/models/m/predict")
                .body(Body::from("0123456789abcdefXYZ"))
                .unwrap(),
            post_to("/v1/models/m/predict")
                .body(request_body::streamed(&["01234567", "89abcdef", "XYZ"]).await)
                .unwrap(),
            post_to("/v2/models/m/infer")
                .body(Body::from("0123456789abcdefXYZ"))
                .unwrap(),
            post_to("/v1/models/m/cancel")
                .body(Body::from("unread"))
                .unwrap(),
            Request::get("/v1/models/m/slow")
                .header(header::CONTENT_TYPE, "text/plain")
                .body(Body::empty())
                .unwrap(),
            Request::get("/v1/models/m/fail")
                .body(Body::empty())
                .unwrap(),
            Request::get("/nowhere").body(Body::empty()).unwrap(),
        ]
    }

    /// Status, headers (the made-up request id replaced by a mark) and body.
    async fn seen(router: &Router, req: Request) -> (StatusCode, HeaderMap, Vec<u8>) {
        let client_id = req.headers().contains_key(REQUEST_ID);
        let response = router.clone().oneshot(req).await.unwrap();
        let status = response.status();
        let mut headers = response.headers().clone();
        let id = headers[REQUEST_ID].to_str().unwrap().to_owned();
        if !client_id {
            assert!(uuid::Uuid::parse_str(&id).is_ok(), "{id}");
            headers.insert(REQUEST_ID, "made".parse().unwrap());
        }
        let body = to_bytes(response.into_body(), usize::MAX).await.unwrap();
        (status, headers, body.to_vec())
    }

    #[tokio::test]
    async fn the_steps_in_place_answer_as_the_nested_steps_do() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("edge.db").display());
        let core = Core::start(CoreSettings {
            workers: 0,
            ..CoreSettings::new(url)
        })
        .await
        .unwrap();
        let auth = AuthSettings {
            mode: AuthMode::Writes,
            ..AuthSettings::default()
        };
        let edge = Edge::new(
            Guard::shared(core.tokens(), &auth),
            Duration::from_millis(100),
            16,
            PredictionGate::new(1, 3),
            core.idempotency().clone(),
        );
        let in_place = routes().layer(edge.clone());
        let nested_steps = routes().layer(middleware::from_fn(move |req: Request, next: Next| {
            let edge = edge.clone();
            async move { nested(&edge, Instant::now(), req, |req| next.run(req)).await }
        }));
        let expected = [
            StatusCode::OK,
            StatusCode::OK,
            StatusCode::PAYLOAD_TOO_LARGE,
            StatusCode::PAYLOAD_TOO_LARGE,
            StatusCode::PAYLOAD_TOO_LARGE,
            StatusCode::UNAUTHORIZED,
            StatusCode::REQUEST_TIMEOUT,
            StatusCode::INTERNAL_SERVER_ERROR,
            StatusCode::NOT_FOUND,
        ];
        for ((a, b), status) in requests()
            .await
            .into_iter()
            .zip(requests().await)
            .zip(expected)
        {
            let what = format!("{} {}", a.method(), a.uri());
            let fast = seen(&in_place, a).await;
            let slow = seen(&nested_steps, b).await;
            assert_eq!(fast.0, status, "{what}");
            assert_eq!(fast, slow, "{what}");
        }
        // What the cases show besides their status: a body read, the client's id kept, the
        // limit named (on `/v2` as its error), an early refusal closing the connection.
        let answers: Vec<_> = {
            let mut all = Vec::new();
            for req in requests().await {
                all.push(seen(&in_place, req).await);
            }
            all
        };
        assert_eq!(answers[0].2, b"10");
        assert_eq!(answers[1].1[REQUEST_ID], "client-id");
        for (i, text) in [(2, "16 bytes"), (3, "16 bytes"), (4, "16 bytes")] {
            assert!(String::from_utf8_lossy(&answers[i].2).contains(text), "{i}");
        }
        assert!(answers[4].2.starts_with(b"{\"error\""));
        assert_eq!(answers[5].1[header::CONNECTION], "close");
        assert!(answers[5].1.contains_key(header::WWW_AUTHENTICATE));
        assert!(!answers[0].1.contains_key(header::CONNECTION));
        core.shutdown().await.unwrap();
    }
}
