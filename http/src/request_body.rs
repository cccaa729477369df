//! The request body as the service's steps hand it on: read against the body limit
//! (`--body-limit-mb`), and noting whether it was read to its end (for the connection guard,
//! `connection`). One wrapper for both, so a request with a body costs one allocation for them.
//!
//! The limit holds for every body, streamed or not: reading stops with [`BodyTooLarge`] at the
//! first frame past it, which the extractors (`extract`) answer with a 413. A `Content-Length`
//! over the limit is refused before any byte is read (`limits`).

use std::fmt;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};

use axum::body::{Body, Bytes, HttpBody};
use axum::extract::Request;
use http_body::{Frame, SizeHint};
use http_body_util::BodyExt;

/// A body read past the limit.
#[derive(Debug)]
pub struct BodyTooLarge;

impl fmt::Display for BodyTooLarge {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("the request body is larger than the limit")
    }
}

impl std::error::Error for BodyTooLarge {}

/// A request body read against a limit, recording whether it was read to its end.
struct Guarded {
    inner: Body,
    /// Bytes it may still yield.
    remaining: usize,
    finished: Arc<AtomicBool>,
}

impl HttpBody for Guarded {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let polled = Pin::new(&mut self.inner).poll_frame(cx);
        match &polled {
            Poll::Ready(Some(Ok(frame))) => {
                let len = frame.data_ref().map_or(0, Bytes::len);
                if len > self.remaining {
                    return Poll::Ready(Some(Err(axum::Error::new(BodyTooLarge))));
                }
                self.remaining -= len;
                if self.inner.is_end_stream() {
                    self.finished.store(true, Ordering::Relaxed);
                }
            }
            Poll::Ready(None) => self.finished.store(true, Ordering::Relaxed),
            _ => {}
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

/// Whether a request's body was read to its end (nothing to know for a body that had ended
/// already, such as an empty one).
pub struct BodyRead(Option<Arc<AtomicBool>>);

impl BodyRead {
    /// Whether the body was left unread, in part or whole.
    pub fn unread(&self) -> bool {
        self.0
            .as_ref()
            .is_some_and(|finished| !finished.load(Ordering::Relaxed))
    }
}

/// Puts `req`'s body, unless it has ended, behind `limit` bytes and the record of its reading.
pub fn guard(req: &mut Request, limit: usize) -> BodyRead {
    if req.body().is_end_stream() {
        return BodyRead(None);
    }
    let finished = Arc::new(AtomicBool::new(false));
    let inner = std::mem::take(req.body_mut());
    *req.body_mut() = Body::new(Guarded {
        inner,
        remaining: limit,
        finished: finished.clone(),
    });
    BodyRead(Some(finished))
}

/// Why a body could not be read.
pub enum ReadError {
    /// Past the limit.
    TooLarge,
    /// The connection failed or the client sent a malformed body.
    Failed(axum::Error),
}

/// The whole of a body (one frame's bytes as they are, without a copy).
pub async fn read(body: Body) -> Result<Bytes, ReadError> {
    body.collect()
        .await
        .map(|collected| collected.to_bytes())
        .map_err(|e| {
            let mut source: Option<&(dyn std::error::Error + 'static)> = Some(&e);
            while let Some(error) = source {
                if error.is::<BodyTooLarge>() {
                    return ReadError::TooLarge;
                }
                source = error.source();
            }
            ReadError::Failed(e)
        })
}

/// A body that yields `chunks` one frame each, with no length known in advance (the tests'
/// streamed uploads).
#[cfg(test)]
pub(crate) async fn streamed(chunks: &[&'static str]) -> Body {
    let (mut frames, body) =
        http_body_util::channel::Channel::<Bytes, std::convert::Infallible>::new(chunks.len());
    for c in chunks {
        frames
            .send_data(Bytes::from_static(c.as_bytes()))
            .await
            .unwrap();
    }
    Body::new(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn post(body: Body) -> Request {
        Request::post("/").body(body).unwrap()
    }

    fn request(body: &'static str) -> Request {
        post(Body::from(body))
    }

    #[tokio::test]
    async fn a_body_within_the_limit_is_read_whole_and_marked_read() {
        let mut req = request("0123456789");
        let read = guard(&mut req, 10);
        assert!(read.unread());
        let bytes = super::read(req.into_body()).await.ok().unwrap();
        assert_eq!(&bytes[..], b"0123456789");
        assert!(!read.unread());
    }

    #[tokio::test]
    async fn a_body_past_the_limit_stops_as_too_large_streamed_or_not() {
        let whole = request("0123456789");
        let streamed_past = post(streamed(&["0123", "4567", "89"]).await);
        for mut req in [whole, streamed_past] {
            let read = guard(&mut req, 9);
            let answer = super::read(req.into_body()).await;
            assert!(matches!(answer, Err(ReadError::TooLarge)));
            assert!(read.unread());
        }
        let mut req = post(streamed(&["0123", "4567", "89"]).await);
        guard(&mut req, 10);
        let bytes = super::read(req.into_body()).await.ok().unwrap();
        assert_eq!(&bytes[..], b"0123456789");
    }

    #[tokio::test]
    async fn an_ended_body_is_left_as_it_is_and_an_unread_one_is_told() {
        let mut req = Request::get("/").body(Body::empty()).unwrap();
        let read = guard(&mut req, 0);
        assert!(!read.unread());
        let mut req = request("x");
        let read = guard(&mut req, 10);
        drop(req);
        assert!(read.unread());
    }
}
