//! mtgp's use cases, between the HTTP edge and the database and GP engine. Nothing here knows
//! about HTTP: a handler extracts its request, calls one method of one service and answers.
//!
//! * [`Datasets`]: datasets, tasks and all-or-nothing uploads of their rows;
//! * [`Models`]: model configs validated into training jobs, status and progress, cancel, delete;
//! * [`Predictor`]: the one prediction pipeline (v1, the Open Inference Protocol, the dashboard):
//!   the task resolved once, concurrent small predictions batched, numerics off the runtime;
//! * [`Adapter`]: a new load from a few rows, against the parent's cached factor;
//! * [`Suggester`]: which inputs to measure next for a task;
//! * [`Idempotency`]: retried storing requests answered once (`Idempotency-Key`);
//! * [`Tokens`]: issuing, listing, revoking and verifying API tokens;
//! * [`Plots`]: the dashboard's SVG plots of a ready model, drawn by `mtgp-plot`;
//! * [`jobs`]: the durable queue's workers;
//! * [`Core`] assembles them over one database and one pool of training workers.
//!
//! The math these use cases call is `mtgp-gp`'s (`docs/design.md` §1); the tables they read and
//! write are `mtgp-store`'s (§2).

pub mod adapt;
mod blocking;
pub mod datasets;
mod error;
mod health;
pub mod idempotency;
pub mod jobs;
pub mod json;
mod limits;
pub mod loaded;
mod model_config;
pub mod models;
mod names;
pub mod plots;
pub mod predict;
mod report;
mod request_key;
pub mod suggest;
pub mod tokens;

use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use mtgp_gp::Parallelism;
use mtgp_store::Store;

pub use adapt::Adapter;
pub use blocking::{blocking, in_two_halves};
pub use datasets::Datasets;
pub use error::{CoreError, CoreResult, FieldError};
pub use health::Health;
pub use idempotency::Idempotency;
pub use limits::Limits;
pub use loaded::LoadedModels;
pub use models::Models;
pub use plots::Plots;
pub use predict::Predictor;
pub use suggest::Suggester;
pub use tokens::Tokens;

use jobs::{WorkerPool, WorkerSettings};

/// What the use cases are started with.
#[derive(Debug, Clone)]
pub struct CoreSettings {
    /// The database (`sqlite://…`).
    pub database_url: String,
    /// Training worker threads (0: none; tests then drive `Worker::run_one`).
    pub workers: usize,
    /// Bytes of cached model factors.
    pub model_cache_bytes: usize,
    /// Lease, heartbeat and polling of the workers.
    pub worker: WorkerSettings,
    /// What one request may ask for.
    pub limits: Limits,
    /// Threads for the dense work of a fit and of factoring a loaded model.
    pub parallelism: Parallelism,
    /// Prepare ready models before their first request (`loaded::warm`): a process that serves
    /// requests wants this, one that only trains does not.
    pub warm_models: bool,
    /// How often models made ready by other processes are looked for, to prepare them.
    pub warm_poll: Duration,
}

impl CoreSettings {
    /// Defaults for a database URL: one worker per CPU, 512 MiB of cached factors.
    pub fn new(database_url: impl Into<String>) -> Self {
        Self {
            database_url: database_url.into(),
            workers: default_workers(),
            model_cache_bytes: 512 << 20,
            worker: WorkerSettings::default(),
            limits: Limits::default(),
            parallelism: two_cores(),
            warm_models: true,
            warm_poll: Duration::from_secs(1),
        }
    }
}

/// Two of rayon's threads for matrices of 700 rows and more: on two cores, the size from which a
/// second thread pays for its hand-over (docs/performance.md).
pub fn two_cores() -> Parallelism {
    Parallelism::rayon(2, 700)
}

/// Training worker threads by default: one per CPU.
pub fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Every use case over one database and one worker pool; cheap to clone.
#[derive(Clone)]
pub struct Core {
    datasets: Datasets,
    models: Models,
    predictor: Predictor,
    adapter: Adapter,
    suggester: Suggester,
    tokens: Tokens,
    plots: Plots,
    health: Health,
    idempotency: Idempotency,
    store: Store,
    loaded: LoadedModels,
    workers: Arc<WorkerPool>,
    /// Turned true at shutdown: ends the task preparing ready models.
    stop: Arc<tokio::sync::watch::Sender<bool>>,
}

impl Core {
    /// Opens the database (creating it, running migrations), hands the jobs of exited processes
    /// back to the queue, and starts the worker threads.
    pub async fn start(settings: CoreSettings) -> anyhow::Result<Self> {
        let store = Store::connect(&settings.database_url)
            .await
            .with_context(|| {
                format!(
                    "opening {}",
                    mtgp_store::mask_password(&settings.database_url)
                )
            })?;
        let workers = Arc::new(
            jobs::start_pool(
                &store,
                settings.worker.clone(),
                settings.parallelism,
                settings.workers,
            )
            .await?,
        );
        Ok(Self::assemble(store, workers, &settings))
    }

    fn assemble(store: Store, workers: Arc<WorkerPool>, settings: &CoreSettings) -> Self {
        let limits = &settings.limits;
        let loaded = LoadedModels::new(
            store.clone(),
            settings.model_cache_bytes,
            settings.parallelism,
        );
        let (stop, stopped) = tokio::sync::watch::channel(false);
        if settings.warm_models {
            let (ready, readied) = tokio::sync::mpsc::unbounded_channel();
            workers.on_ready(move |id| {
                let _ = ready.send(id);
            });
            tokio::spawn(loaded::watch(
                loaded.clone(),
                readied,
                settings.warm_poll,
                stopped,
            ));
        }
        tokio::spawn(loaded::drop_deleted(
            loaded.clone(),
            loaded::DELETED_CHECK,
            stop.subscribe(),
        ));
        let models = Models::new(store.clone(), workers.clone(), loaded.clone(), limits);
        let predictor = Predictor::new(store.clone(), loaded.clone(), limits);
        let datasets = Datasets::new(store.clone(), limits);
        let suggester = Suggester::new(store.clone(), loaded.clone(), predictor.clone(), limits);
        Self {
            idempotency: Idempotency::new(store.clone(), datasets.clone(), models.clone()),
            datasets,
            suggester: suggester.clone(),
            plots: Plots::new(predictor.clone(), models.clone(), suggester),
            predictor,
            adapter: Adapter::new(store.clone(), loaded.clone(), models.clone(), limits),
            tokens: Tokens::new(store.clone()),
            health: Health::new(store.clone(), workers.clone(), loaded.clone()),
            loaded,
            models,
            store,
            workers,
            stop: Arc::new(stop),
        }
    }

    /// Datasets, tasks and uploads.
    pub fn datasets(&self) -> &Datasets {
        &self.datasets
    }
    /// Models and their training.
    pub fn models(&self) -> &Models {
        &self.models
    }
    /// Predictions and evaluations.
    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }
    /// Adaptation to a new load.
    pub fn adapter(&self) -> &Adapter {
        &self.adapter
    }
    /// Which inputs to measure next.
    pub fn suggester(&self) -> &Suggester {
        &self.suggester
    }
    /// API tokens.
    pub fn tokens(&self) -> &Tokens {
        &self.tokens
    }
    /// The dashboard's plots.
    pub fn plots(&self) -> &Plots {
        &self.plots
    }
    /// Retried storing requests.
    pub fn idempotency(&self) -> &Idempotency {
        &self.idempotency
    }
    /// Readiness and the gauges of `/metrics`.
    pub fn health(&self) -> &Health {
        &self.health
    }
    /// The ready models in memory.
    pub fn loaded(&self) -> &LoadedModels {
        &self.loaded
    }
    /// The training workers (tests step them with `workers().worker().run_one()`).
    pub fn workers(&self) -> &Arc<WorkerPool> {
        &self.workers
    }

    /// Stops the workers (running fits hand their jobs back to the queue) and closes the
    /// database.
    pub async fn shutdown(&self) -> anyhow::Result<()> {
        self.stop.send_replace(true);
        let pool = self.workers.clone();
        tokio::task::spawn_blocking(move || pool.shutdown()).await?;
        self.store.close().await;
        Ok(())
    }
}
