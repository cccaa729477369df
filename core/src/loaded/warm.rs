//! Ready models prepared before their first request asks: factored, with the pieces a first
//! prediction or adaptation would make (`Posterior::prepare`), in the cache. A model made ready by
//! this process's workers is prepared at once; one made ready elsewhere (an `mtgp worker`) within
//! a poll; at start, the newest ready models that fit the cache budget together.

use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// How far each poll looks back before the previous one.
const LOOK_BACK: Duration = Duration::from_secs(5);

use tokio::sync::watch;

use super::{LoadedModel, LoadedModels};
use crate::{CoreResult, blocking};

impl LoadedModels {
    /// Loads and prepares model `id` into the cache unless it is there (a request for it
    /// meanwhile waits for this load instead of making its own). False when it was cached.
    pub async fn warm(&self, id: &str) -> CoreResult<bool> {
        if self.cache.contains(id) {
            return Ok(false);
        }
        self.cache
            .get_or_load(id, || self.load_prepared(id))
            .await?;
        Ok(true)
    }

    /// At start: the newest ready models, prepared, as many as fit the budget beside the ones
    /// cached; the newest ends most recently used. Returns how many were loaded.
    pub async fn warm_newest(&self) -> CoreResult<usize> {
        let mut room = self.cache.budget().saturating_sub(self.cache.bytes());
        let mut warmed = Vec::new();
        for (id, _) in self.store.ready_models_since("").await? {
            if self.cache.contains(&id) {
                continue;
            }
            let model = match self.load_prepared(&id).await {
                Ok(model) => model,
                Err(e) => {
                    tracing::warn!(model_id = %id, error = %e, "preparing a ready model failed");
                    continue;
                }
            };
            let bytes = model.memory_bytes();
            if bytes > room {
                break;
            }
            room -= bytes;
            warmed.push(Arc::new(model));
        }
        let n = warmed.len();
        for model in warmed.into_iter().rev() {
            self.cache.insert(model);
        }
        Ok(n)
    }

    async fn load_prepared(&self, id: &str) -> CoreResult<LoadedModel> {
        let model = self.load(id).await?;
        blocking(move || {
            for (_, posterior) in model.outputs() {
                posterior.prepare();
            }
            model
        })
        .await
    }
}

/// Prepares the newest ready models, then every model that becomes ready: those `ready` sends
/// (this process's workers) at once, the others found by a query every `poll`. Ends when `stop`
/// turns true.
pub(crate) async fn watch(
    loaded: LoadedModels,
    mut ready: tokio::sync::mpsc::UnboundedReceiver<String>,
    poll: Duration,
    mut stop: watch::Receiver<bool>,
) {
    let started = Instant::now();
    let mut since = mtgp_store::time_text(SystemTime::now() - LOOK_BACK);
    match loaded.warm_newest().await {
        Ok(n) if n > 0 => tracing::info!(
            models = n,
            ms = started.elapsed().as_millis() as u64,
            "prepared the newest ready models"
        ),
        Ok(_) => {}
        Err(e) => tracing::warn!(error = %e, "preparing the ready models failed"),
    }
    let mut ticks = tokio::time::interval(poll);
    ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = stop.changed() => return,
            id = ready.recv() => match id {
                Some(id) => warm_one(&loaded, &id).await,
                None => return,
            },
            _ = ticks.tick() => {
                // A model's status time is written before its transaction commits: look back
                // over the last few polls so one committed late is not missed.
                let now = mtgp_store::time_text(SystemTime::now() - LOOK_BACK);
                match loaded.store.ready_models_since(&since).await {
                    Ok(models) => {
                        since = now;
                        for (id, _) in models {
                            warm_one(&loaded, &id).await;
                        }
                    }
                    Err(e) => tracing::debug!(error = %e, "listing newly ready models failed"),
                }
            }
        }
        if *stop.borrow() {
            return;
        }
    }
}

async fn warm_one(loaded: &LoadedModels, id: &str) {
    let started = Instant::now();
    match loaded.warm(id).await {
        Ok(true) => tracing::debug!(
            model_id = %id,
            ms = started.elapsed().as_millis() as u64,
            "prepared a ready model"
        ),
        Ok(false) => {}
        // Deleted meanwhile, or replaced: the first request will say so.
        Err(e) => tracing::debug!(model_id = %id, error = %e, "preparing a ready model failed"),
    }
}
