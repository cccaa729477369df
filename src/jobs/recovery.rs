//! Handing back the jobs of workers that are gone: at start-up and with every sweep of a worker.
//!
//! Two rules, both right whether one process or several share the database: a job whose lease ran
//! out goes back to the queue (its holder stopped heartbeating, wherever it ran), and so, at once, does
//! a job whose holder is certainly dead ([`owner::is_certainly_dead`]: on this host, pid gone), so a
//! `kill -9` followed by a restart recovers without waiting for the lease. A live process's job is
//! left alone.

use super::owner;
use super::worker::{Worker, WorkerPool, WorkerSettings};
use crate::store::{Store, StoreError, now_millis};

/// Re-queues (or fails, once their attempts are used up) the running jobs of expired leases and
/// of dead holders; `me` is this process's owner id. Returns how many went back to the queue.
pub async fn requeue_abandoned(store: &Store, me: &str) -> Result<u64, StoreError> {
    let mut requeued = store.requeue_expired(now_millis()).await?;
    for holder in store.running_owners().await? {
        if owner::is_certainly_dead(&holder, me) {
            let n = store.requeue_owner(&holder).await?;
            if n > 0 {
                tracing::info!(holder, jobs = n, "re-queued the jobs of an exited process");
            }
            requeued += n;
        }
    }
    Ok(requeued)
}

/// Starts `n` worker threads on `store` for this process: a fresh owner id, then the jobs of
/// exited processes handed back (so a restart after `kill -9` resumes at once), then the threads.
pub async fn start_pool(
    store: &Store,
    settings: WorkerSettings,
    n: usize,
) -> Result<WorkerPool, StoreError> {
    let me = owner::new_owner();
    let requeued = requeue_abandoned(store, &me).await?;
    if requeued > 0 {
        tracing::info!(jobs = requeued, "re-queued jobs of exited processes");
    }
    tracing::debug!(owner = me, "worker identity");
    let worker = Worker::new(
        store.clone(),
        tokio::runtime::Handle::current(),
        settings,
        me,
    );
    Ok(WorkerPool::start(worker, n))
}
