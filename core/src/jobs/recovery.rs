//! Handing back the jobs of workers that are gone: at start-up and with every sweep of a worker.
//!
//! Two rules, both right whether one process or several share the database: a job whose lease ran
//! out goes back to the queue (its holder stopped heartbeating, wherever it ran), and so, at once, does
//! a job whose holder is certainly dead ([`owner::is_certainly_dead`]: on this host, pid gone), so a
//! `kill -9` followed by a restart recovers without waiting for the lease. A live process's job is
//! left alone.

use mtgp_store::{Store, StoreError, now_millis};

use super::owner;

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
