//! The request's id and tracing span: the outermost step of the service's stack (`edge`).
//!
//! * `x-request-id`: the client's, when it sent one, else a random UUID; the response carries it.
//! * The span `request{request_id, method, uri}` around everything below, so every log line of a
//!   request names it (up to its answer's head: the service sends no streaming bodies, whose
//!   polling would come after).
//! * The events of an HTTP trace, under the targets and with the fields log filters select them
//!   by (`tower_http=debug`, README): `started processing request` and `finished processing
//!   request` (DEBUG, with the latency in ms and the status), and `response failed` (ERROR) for a
//!   5xx answer.
//!
//! Why a step of its own rather than tower-http's request-id, trace and propagate layers: those
//! are three services around every route, each wrapping the request's future (and the trace layer
//! the response's body) once more per request; as one step they cost one future among the
//! others (docs/performance.md, "Where a single-point prediction's time goes").

use std::fmt;
use std::time::{Duration, Instant};

use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue};
use axum::response::Response;
use tracing::{Instrument, Level, Span};

/// The request id's header.
pub const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// A latency as the trace events print it: whole milliseconds.
struct Millis(Duration);

impl fmt::Display for Millis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ms", self.0.as_millis())
    }
}

/// The request's id: the client's, or a fresh random one set on the request.
fn request_id(req: &mut Request) -> HeaderValue {
    if let Some(id) = req.headers().get(REQUEST_ID) {
        return id.clone();
    }
    let mut text = uuid::Uuid::encode_buffer();
    let text = uuid::Uuid::new_v4().hyphenated().encode_lower(&mut text);
    let id = HeaderValue::from_str(text).expect("a hyphenated UUID is a header value");
    req.headers_mut().insert(REQUEST_ID, id.clone());
    id
}

/// A request's id and span, from its arrival to its answer.
pub struct Trace {
    id: HeaderValue,
    span: Span,
}

/// The step's part before the request goes on: its id (set on the request when it had none),
/// its span, and the `started processing request` event.
pub fn begin(req: &mut Request) -> Trace {
    let id = request_id(req);
    let span = tracing::info_span!(
        "request",
        request_id = %id.to_str().unwrap_or_default(),
        method = %req.method(),
        uri = %req.uri()
    );
    tracing::event!(target: "tower_http::trace::on_request", parent: &span, Level::DEBUG,
        "started processing request");
    Trace { id, span }
}

impl Trace {
    /// The span everything below the step runs in.
    pub fn span(&self) -> &Span {
        &self.span
    }

    /// The step's part once the request that arrived at `started` has its answer: the events,
    /// and the id on the response unless a step below set one.
    ///
    /// The latency is read off the clock only for an event a subscriber takes (the fields of a
    /// disabled event are not evaluated).
    pub fn end(self, started: Instant, response: &mut Response) {
        let status = response.status();
        tracing::event!(target: "tower_http::trace::on_response", parent: &self.span,
            Level::DEBUG, latency = %Millis(started.elapsed()), status = status.as_u16(),
            "finished processing request");
        if status.is_server_error() {
            tracing::event!(target: "tower_http::trace::on_failure", parent: &self.span,
                Level::ERROR, classification = %format_args!("Status code: {status}"),
                latency = %Millis(started.elapsed()), "response failed");
        }
        response.headers_mut().entry(REQUEST_ID).or_insert(self.id);
    }
}

/// The step around `next`, for a request that arrived at `started`.
pub async fn traced<F, Fut>(mut req: Request, started: Instant, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let trace = begin(&mut req);
    let mut response = next(req).instrument(trace.span.clone()).await;
    trace.end(started, &mut response);
    response
}

#[cfg(test)]
mod tests {
    use axum::body::Body;
    use axum::http::StatusCode;

    use super::*;

    async fn answer(req: Request, status: StatusCode) -> Response {
        let seen = req.headers()[REQUEST_ID].clone();
        let mut response = Response::new(Body::empty());
        *response.status_mut() = status;
        // What the handler saw, to compare with what the client gets.
        response
            .extensions_mut()
            .insert(seen.to_str().unwrap().to_owned());
        response
    }

    #[tokio::test]
    async fn a_clients_id_is_kept_and_a_missing_one_is_made_and_returned() {
        let mut req = Request::new(Body::empty());
        req.headers_mut()
            .insert(REQUEST_ID, HeaderValue::from_static("abc-123"));
        let response = traced(req, Instant::now(), |r| answer(r, StatusCode::OK)).await;
        assert_eq!(response.headers()[REQUEST_ID], "abc-123");

        let a = traced(Request::new(Body::empty()), Instant::now(), |r| {
            answer(r, StatusCode::INTERNAL_SERVER_ERROR)
        })
        .await;
        let b = traced(Request::new(Body::empty()), Instant::now(), |r| {
            answer(r, StatusCode::OK)
        })
        .await;
        let (a_id, b_id) = (
            a.headers()[REQUEST_ID].to_str().unwrap(),
            b.headers()[REQUEST_ID].to_str().unwrap(),
        );
        // The handler saw the id the response carries; each request has its own UUID.
        assert_eq!(a.extensions().get::<String>().unwrap(), a_id);
        assert!(uuid::Uuid::parse_str(a_id).is_ok() && uuid::Uuid::parse_str(b_id).is_ok());
        assert_ne!(a_id, b_id);
        assert_eq!(a.status(), StatusCode::INTERNAL_SERVER_ERROR);
    }

    /// A writer into a shared buffer, for the subscriber under test.
    #[derive(Clone, Default)]
    struct Captured(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

    impl std::io::Write for Captured {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_trace_events_carry_their_targets_the_span_and_the_status() {
        let out = Captured::default();
        let writer = out.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_env_filter("tower_http=debug,mtgp_http=info")
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .finish();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        tracing::subscriber::with_default(subscriber, || {
            runtime.block_on(async {
                let mut req = Request::new(Body::empty());
                *req.uri_mut() = "/v1/models/m/predict".parse().unwrap();
                req.headers_mut()
                    .insert(REQUEST_ID, HeaderValue::from_static("req-7"));
                traced(req, Instant::now(), |r| {
                    answer(r, StatusCode::SERVICE_UNAVAILABLE)
                })
                .await;
            })
        });
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        let span = "request{request_id=req-7 method=GET uri=/v1/models/m/predict}";
        for (line, (level, target, message)) in lines.iter().zip([
            (
                "DEBUG",
                "tower_http::trace::on_request",
                "started processing request",
            ),
            (
                "DEBUG",
                "tower_http::trace::on_response",
                "finished processing request",
            ),
            ("ERROR", "tower_http::trace::on_failure", "response failed"),
        ]) {
            for part in [level, target, message, span] {
                assert!(line.contains(part), "{part} not in {line}");
            }
        }
        assert!(
            lines[1].contains("status=503") && lines[1].contains(" ms"),
            "{}",
            lines[1]
        );
        assert!(
            lines[2].contains("classification=Status code: 503 Service Unavailable"),
            "{}",
            lines[2]
        );
    }

    #[tokio::test]
    async fn an_id_the_answer_already_carries_is_left_as_it_is() {
        let response = traced(Request::new(Body::empty()), Instant::now(), |_| async {
            let mut response = Response::new(Body::empty());
            response
                .headers_mut()
                .insert(REQUEST_ID, HeaderValue::from_static("set-below"));
            response
        })
        .await;
        let ids: Vec<_> = response.headers().get_all(REQUEST_ID).iter().collect();
        assert_eq!(ids, ["set-below"]);
    }

    #[test]
    fn a_latency_prints_in_whole_milliseconds() {
        assert_eq!(Millis(Duration::from_micros(2_750)).to_string(), "2 ms");
    }
}
