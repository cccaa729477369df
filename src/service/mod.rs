//! Use cases: datasets and ingest, model config validation, the model cache, predict, adapt,
//! evaluate. Handlers call one function here; nothing here knows about HTTP.

pub mod adapt;
pub mod batch;
pub mod cache;
pub mod datasets;
pub mod error;
pub mod ingest;
pub mod model_config;
pub mod models;
pub mod predict;
pub mod types;
pub mod validate;

use std::sync::Arc;

pub use error::{FieldError, ServiceError, ServiceResult};

use crate::jobs::WorkerPool;
use crate::store::Store;
use batch::Batcher;
use cache::ModelCache;

/// Everything a use case needs; cheap to clone.
#[derive(Clone)]
pub struct Service {
    /// The database.
    pub store: Store,
    /// Posteriors of ready models.
    pub cache: Arc<ModelCache>,
    /// The training workers (woken when a job is queued).
    pub workers: Arc<WorkerPool>,
    /// Coalesces concurrent predictions of one model.
    pub batcher: Arc<Batcher>,
}

impl Service {
    /// A service over `store` with a cache of `cache_bytes` and the given workers.
    pub fn new(store: Store, cache_bytes: usize, workers: Arc<WorkerPool>) -> Self {
        Self {
            store,
            cache: Arc::new(ModelCache::new(cache_bytes)),
            workers,
            batcher: Arc::default(),
        }
    }

    /// Database reachable and every worker thread running.
    pub async fn ready(&self) -> bool {
        self.workers.alive() == self.workers.size() && self.store.ping().await
    }
}

/// Runs `f` on the blocking pool, keeping the current tracing span.
pub async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> ServiceResult<T> {
    let span = tracing::Span::current();
    tokio::task::spawn_blocking(move || span.in_scope(f))
        .await
        .map_err(|e| ServiceError::Internal(anyhow::anyhow!("blocking task failed: {e}")))
}
