//! Numeric work off the async runtime: its worker threads only parse, route and answer, so one
//! large request never delays the others.

use crate::{CoreError, CoreResult};

/// Runs `f` on the blocking pool, keeping the current tracing span.
pub async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> CoreResult<T> {
    let span = tracing::Span::current();
    tokio::task::spawn_blocking(move || span.in_scope(f))
        .await
        .map_err(|e| CoreError::Internal(anyhow::anyhow!("blocking task failed: {e}")))
}
