//! A response sent before the request body was read to its end closes the connection
//! (`Connection: close`).
//!
//! Why: the unread rest of the body is still on the connection, so the server cannot find the
//! next request on it and closes it after the response. A client that was not told so keeps the
//! connection for its next request and writes that into a socket nobody reads: a broken pipe or a
//! reset instead of an answer. Such early answers are the refusals: 401/403 before a write's
//! body, 413, 415, 503 for a shed prediction, a 408.

use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};

use axum::body::{Body, Bytes, HttpBody};
use axum::extract::Request;
use axum::http::{HeaderValue, header};
use axum::response::Response;
use http_body::{Frame, SizeHint};

/// A request body that records whether it was read to its end.
struct Tracked {
    inner: Body,
    finished: Arc<AtomicBool>,
}

impl HttpBody for Tracked {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let polled = Pin::new(&mut self.inner).poll_frame(cx);
        let ended = match &polled {
            Poll::Ready(None) => true,
            Poll::Ready(Some(Ok(_))) => self.inner.is_end_stream(),
            _ => false,
        };
        if ended {
            self.finished.store(true, Ordering::Relaxed);
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// Adds `Connection: close` to a response whose request body was not read to its end.
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn close_when_body_unread<F, Fut>(req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    if req.body().is_end_stream() {
        return next(req).await;
    }
    let finished = Arc::new(AtomicBool::new(false));
    let tracked = finished.clone();
    let req = req.map(|inner| {
        Body::new(Tracked {
            inner,
            finished: tracked,
        })
    });
    let mut response = next(req).await;
    if !finished.load(Ordering::Relaxed) {
        response
            .headers_mut()
            .insert(header::CONNECTION, HeaderValue::from_static("close"));
    }
    response
}
