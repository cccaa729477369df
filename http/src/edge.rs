//! The service's own layers as one middleware: the request id and tracing span, the connection
//! guard, metrics, auth, the request timeout, the body limit, prediction shedding and idempotent
//! replays, in that order (outermost first), each a function of its module.
//!
//! Why one: an axum `from_fn` layer clones the whole stack below it and boxes it on every request;
//! eight such layers cost about a third of a single-point prediction's throughput
//! (docs/performance.md, "Where a single-point prediction's time goes"). Composed here, the steps
//! call each other directly: one clone, one box per request.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::{Request, State};
use axum::middleware::Next;
use axum::response::Response;
use mtgp_core::Idempotency;

use super::auth::{self, Guard};
use super::limits::{self, PredictionGate};
use super::metrics::{self, RequestMetrics};
use super::{connection, idempotency, request_span, timeout};

/// What the steps need; cheap to clone (the layer holds one copy per request).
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

/// The middleware.
pub async fn edge(State(edge): State<Edge>, req: Request, next: Next) -> Response {
    let s = &*edge.0;
    // One clock read for the steps that time the request (the trace, metrics, the timeout).
    let started = Instant::now();
    request_span::traced(req, started, |req| {
        connection::close_when_body_unread(req, |req| {
            metrics::record(&s.metrics, req, started, |req| {
                auth::authenticate(&s.guard, req, |req| {
                    timeout::request_timeout_then(s.timeout, started, req, |req| {
                        limits::body_limit(s.body_limit, req, |req| {
                            limits::shed_predictions_then(&s.gate, req, |req| {
                                idempotency::replay_retries(&s.replays, req, |req| next.run(req))
                            })
                        })
                    })
                })
            })
        })
    })
    .await
}
