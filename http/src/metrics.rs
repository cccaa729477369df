//! `mtgp_http_requests_total{route,method,status}` and
//! `mtgp_http_request_duration_seconds{route,method}`, labelled by the route template (never by
//! ids). The handles of each label set are made once per thread and kept: a request then only
//! looks them up in its thread's table (no label strings built, no registry search, no lock).

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::response::Response;
use metrics::{Counter, Histogram};

/// The handles of one route and method of one stack, and of the statuses it answered so far.
struct Kept {
    /// The stack's [`RequestMetrics`].
    owner: u64,
    route: Box<str>,
    method: Method,
    duration: Histogram,
    counts: Vec<(u16, Counter)>,
}

thread_local! {
    /// The kept handles of this thread: a request looks its handles up in its own thread's
    /// table, so no lock or reference count is passed between the cores on every request. The
    /// handles of one label set on several threads record into the same metric.
    static KEPT: RefCell<Vec<Kept>> = const { RefCell::new(Vec::new()) };
}

/// Which kept handles a stack records with; cheap to clone.
#[derive(Clone)]
pub struct RequestMetrics(u64);

impl Default for RequestMetrics {
    fn default() -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        Self(NEXT.fetch_add(1, Ordering::Relaxed))
    }
}

impl RequestMetrics {
    /// Records one request of `method` on `route` that answered `status` after `seconds`.
    fn record(&self, route: &str, method: &Method, status: u16, seconds: f64) {
        KEPT.with_borrow_mut(|kept| {
            let found = kept
                .iter()
                .position(|k| k.owner == self.0 && k.method == *method && *k.route == *route);
            let k = match found {
                Some(i) => &mut kept[i],
                None => {
                    kept.push(self.register(route, method));
                    kept.last_mut().expect("just pushed")
                }
            };
            k.duration.record(seconds);
            match k.counts.iter().find(|(s, _)| *s == status) {
                Some((_, count)) => count.increment(1),
                None => {
                    let count = metrics::counter!("mtgp_http_requests_total",
                        "route" => route.to_owned(), "method" => method.to_string(),
                        "status" => status.to_string());
                    count.increment(1);
                    k.counts.push((status, count));
                }
            }
        });
    }

    fn register(&self, route: &str, method: &Method) -> Kept {
        Kept {
            owner: self.0,
            route: route.into(),
            method: method.clone(),
            duration: metrics::histogram!("mtgp_http_request_duration_seconds",
                "route" => route.to_owned(), "method" => method.to_string()),
            counts: Vec::new(),
        }
    }
}

/// What a request's count and duration are labelled by, read before it goes on.
pub struct Pending {
    route: Option<MatchedPath>,
    method: Method,
}

/// The step's part before the request goes on.
pub fn begin(req: &Request) -> Pending {
    Pending {
        route: req.extensions().get::<MatchedPath>().cloned(),
        method: req.method().clone(),
    }
}

impl Pending {
    /// The step's part on the answer, `status`, of a request that arrived at `started`.
    pub fn end(self, metrics: &RequestMetrics, status: u16, started: Instant) {
        let route = self.route.as_ref().map_or("unmatched", MatchedPath::as_str);
        metrics.record(route, &self.method, status, started.elapsed().as_secs_f64());
    }
}

/// The step around `next`, for a request that arrived at `started`.
pub async fn record<F, Fut>(
    metrics: &RequestMetrics,
    req: Request,
    started: Instant,
    next: F,
) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let pending = begin(&req);
    let response = next(req).await;
    pending.end(metrics, response.status().as_u16(), started);
    response
}
