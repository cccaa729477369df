//! Models deleted elsewhere leave this process's cache: several `serve` replicas share one
//! database, each with its own cache, and a model deleted through one must stop answering on
//! all. Every [`DELETED_CHECK`], the cached ids are looked up in one query and the missing ones
//! dropped; a deleted model therefore answers on another replica for at most that long (plus
//! the query). Ready models never change otherwise, so their presence is the whole version.

use std::collections::HashSet;
use std::time::Duration;

use tokio::sync::watch;

use super::LoadedModels;

/// How often the cached models are checked against the database.
pub const DELETED_CHECK: Duration = Duration::from_secs(1);

/// Drops cached models that the database no longer has, every `every`, until `stopped` turns
/// true.
pub(crate) async fn drop_deleted(
    loaded: LoadedModels,
    every: Duration,
    mut stopped: watch::Receiver<bool>,
) {
    let mut tick = tokio::time::interval(every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stopped.changed() => return,
        }
        if *stopped.borrow() {
            return;
        }
        let cached = loaded.cache.ids();
        if cached.is_empty() {
            continue;
        }
        match loaded.store.existing_models(&cached).await {
            Ok(existing) => {
                let existing: HashSet<String> = existing.into_iter().collect();
                for id in cached.iter().filter(|id| !existing.contains(*id)) {
                    tracing::info!(model_id = %id, "deleted elsewhere; dropped from the cache");
                    loaded.cache.remove(id);
                }
            }
            Err(e) => tracing::debug!(error = %e, "checking cached models failed"),
        }
    }
}
