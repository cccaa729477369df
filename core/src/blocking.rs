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

/// `f` of every item, in order, half of the items on a second thread when there are two or
/// more (blocking: call it off the runtime). The items are independent numeric work, each reading
/// its own data, so two cores do two at once.
pub fn in_two_halves<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> CoreResult<R> + Sync,
) -> CoreResult<Vec<R>> {
    let run = |part: &[T]| part.iter().map(&f).collect::<CoreResult<Vec<R>>>();
    if items.len() < 2 {
        return run(items);
    }
    let (first, second) = items.split_at(items.len() / 2);
    let (a, b) = std::thread::scope(|scope| {
        let other = scope.spawn(|| run(first));
        let mine = run(second);
        (other.join(), mine)
    });
    let mut all =
        a.map_err(|_| CoreError::Internal(anyhow::anyhow!("a worker thread panicked")))??;
    all.extend(b?);
    Ok(all)
}
