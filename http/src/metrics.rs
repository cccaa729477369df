//! `mtgp_http_requests_total{route,method,status}` and
//! `mtgp_http_request_duration_seconds{route,method}`, labelled by the route template (never by
//! ids). The handles of each label set are made once and kept: a request then only looks them up
//! (no label strings built, no registry search).

use std::collections::HashMap;
use std::sync::{Arc, RwLock};
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::http::Method;
use axum::response::{IntoResponse, Response};
use metrics::{Counter, Histogram};

/// The handles of one route's label sets.
#[derive(Default)]
struct Route {
    /// Per method.
    durations: Vec<(Method, Histogram)>,
    /// Per method and status.
    counts: Vec<(Method, u16, Counter)>,
}

/// The kept handles, by route template; cheap to clone.
#[derive(Clone, Default)]
pub struct RequestMetrics(Arc<RwLock<HashMap<String, Route>>>);

impl RequestMetrics {
    /// Records one request of `method` on `route` that answered `status` after `seconds`.
    fn record(&self, route: &str, method: &Method, status: u16, seconds: f64) {
        let known = self.0.read().ok().and_then(|routes| {
            let r = routes.get(route)?;
            let d = r.durations.iter().find(|(m, _)| m == method)?.1.clone();
            let c = r
                .counts
                .iter()
                .find(|(m, s, _)| m == method && *s == status)?
                .2
                .clone();
            Some((d, c))
        });
        let (duration, count) = match known {
            Some(handles) => handles,
            None => self.register(route, method, status),
        };
        duration.record(seconds);
        count.increment(1);
    }

    /// Makes (once) and keeps the handles of a label set first seen.
    fn register(&self, route: &str, method: &Method, status: u16) -> (Histogram, Counter) {
        let (route_label, method_label) = (route.to_owned(), method.to_string());
        let duration = metrics::histogram!("mtgp_http_request_duration_seconds",
            "route" => route_label.clone(), "method" => method_label.clone());
        let count = metrics::counter!("mtgp_http_requests_total",
            "route" => route_label, "method" => method_label, "status" => status.to_string());
        if let Ok(mut routes) = self.0.write() {
            let r = routes.entry(route.to_owned()).or_default();
            if !r.durations.iter().any(|(m, _)| m == method) {
                r.durations.push((method.clone(), duration.clone()));
            }
            if !r.counts.iter().any(|(m, s, _)| m == method && *s == status) {
                r.counts.push((method.clone(), status, count.clone()));
            }
        }
        (duration, count)
    }
}

/// The middleware.
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn record<F, Fut>(state: &RequestMetrics, req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let m = state;
    let route = req.extensions().get::<MatchedPath>().cloned();
    let method = req.method().clone();
    let started = Instant::now();
    let response = next(req).await;
    let route = route.as_ref().map_or("unmatched", MatchedPath::as_str);
    m.record(
        route,
        &method,
        response.status().as_u16(),
        started.elapsed().as_secs_f64(),
    );
    response.into_response()
}
