//! A response sent before the request body was read to its end closes the connection
//! (`Connection: close`).
//!
//! Why: the unread rest of the body is still on the connection, so the server cannot find the
//! next request on it and closes it after the response. A client that was not told so keeps the
//! connection for its next request and writes that into a socket nobody reads: a broken pipe or a
//! reset instead of an answer. Such early answers are the refusals: 401/403 before a write's
//! body, 413, 415, 503 for a shed prediction, a 408.

use axum::extract::Request;
use axum::http::{HeaderValue, header};
use axum::response::Response;

use super::request_body::{self, BodyRead};

/// The step's part on the answer: `Connection: close` when the body was not read to its end.
pub fn close_when_unread(read: &BodyRead, response: &mut Response) {
    if read.unread() {
        response
            .headers_mut()
            .insert(header::CONNECTION, HeaderValue::from_static("close"));
    }
}

/// Adds `Connection: close` to a response whose request body was not read to its end: the
/// step around `next`. It also puts the body behind the limit of `body_limit` bytes
/// (`request_body`: one wrapper does both).
pub async fn close_when_body_unread<F, Fut>(
    body_limit: usize,
    mut req: Request,
    next: F,
) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let read = request_body::guard(&mut req, body_limit);
    let mut response = next(req).await;
    close_when_unread(&read, &mut response);
    response
}
