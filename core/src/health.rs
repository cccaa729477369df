//! Readiness (`/readyz`) and the gauges `/metrics` reads.

use std::sync::Arc;

use mtgp_store::{JobState, Store};

use crate::jobs::WorkerPool;
use crate::{CoreResult, LoadedModels};

/// What the health endpoints ask.
#[derive(Clone)]
pub struct Health {
    store: Store,
    workers: Arc<WorkerPool>,
    loaded: LoadedModels,
}

impl Health {
    pub(crate) fn new(store: Store, workers: Arc<WorkerPool>, loaded: LoadedModels) -> Self {
        Self {
            store,
            workers,
            loaded,
        }
    }

    /// Database reachable and every worker thread running.
    pub async fn ready(&self) -> bool {
        self.workers.alive() == self.workers.size() && self.store.ping().await
    }

    /// Training jobs per state (every state, zeros included).
    pub async fn job_counts(&self) -> CoreResult<Vec<(JobState, i64)>> {
        let counts = self.store.job_counts().await?;
        Ok(JobState::ALL
            .into_iter()
            .map(|state| {
                let n = counts.iter().find(|(s, _)| *s == state).map_or(0, |c| c.1);
                (state, n)
            })
            .collect())
    }

    /// Models whose factors are in memory.
    pub fn models_cached(&self) -> usize {
        self.loaded.cached()
    }
}
