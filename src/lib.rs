//! mtgp: learns one multi-task Gaussian process model of a compliant robot across the loads it
//! lifts, trains it in durable background jobs, and serves predictions with variances over HTTP.

pub mod cli;
pub mod config;
pub mod dashboard;
pub mod float_mode;
pub mod http;
pub mod jobs;
pub mod service;
pub mod store;
pub mod telemetry;
pub mod token_cli;
pub mod worker_cli;

use std::sync::Arc;

use anyhow::Context;
use tokio::net::TcpListener;

use config::Config;
use service::Service;
use store::Store;

/// A started application: database open and migrated, workers running, not yet listening.
pub struct App {
    /// The use cases (tests reach the worker through `service.workers`).
    pub service: Service,
    config: Config,
    upkeep: tokio::task::JoinHandle<()>,
}

/// The Prometheus recorder keeps every histogram sample until it is drained, which only a scrape
/// of `/metrics` or an upkeep does: without this, an unscraped server's memory grows with every
/// request.
async fn metrics_upkeep() {
    let mut tick = tokio::time::interval(std::time::Duration::from_secs(5));
    loop {
        tick.tick().await;
        telemetry::metrics_handle().run_upkeep();
    }
}

impl App {
    /// Opens the database (creating the file, running migrations), re-queues the jobs of exited
    /// processes, and starts the worker threads.
    pub async fn start(config: Config) -> anyhow::Result<Self> {
        telemetry::metrics_handle();
        let store = Store::connect(&config.database_url)
            .await
            .with_context(|| format!("opening {}", config.database_url))?;
        let pool = Arc::new(
            jobs::recovery::start_pool(&store, config.worker.clone(), config.workers).await?,
        );
        let service = Service::new(store, config.model_cache_bytes, pool);
        let upkeep = tokio::spawn(metrics_upkeep());
        Ok(Self {
            service,
            config,
            upkeep,
        })
    }

    /// Serves on `listener` until `shutdown` resolves; then stops accepting, finishes in-flight
    /// requests, hands running jobs back to the queue and closes the database.
    pub async fn serve(
        self,
        listener: TcpListener,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let router = http::app(self.service.clone(), &self.config.http);
        tracing::info!(addr = %listener.local_addr()?, workers = self.config.workers, "listening");
        axum::serve(listener, router)
            .with_graceful_shutdown(shutdown)
            .await?;
        self.upkeep.abort();
        let pool = self.service.workers.clone();
        tokio::task::spawn_blocking(move || pool.shutdown()).await?;
        self.service.store.close().await;
        tracing::info!("stopped");
        Ok(())
    }
}

/// Starts the app and serves on `listener` until `shutdown` resolves.
pub async fn run(
    config: Config,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    App::start(config).await?.serve(listener, shutdown).await
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
    tracing::info!("shutting down");
}

/// Runs `mtgp serve` until SIGINT/SIGTERM.
pub fn serve_from_args(args: config::ServeArgs) -> anyhow::Result<()> {
    telemetry::init_logging(args.log_format);
    let config = Config::from(&args);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = TcpListener::bind(&args.addr)
            .await
            .with_context(|| format!("binding {}", args.addr))?;
        http::auth::check_exposure(listener.local_addr()?, &config.http.auth)?;
        run(config, listener, shutdown_signal()).await
    })
}

/// Runs `mtgp worker` (training workers only, no HTTP) until SIGINT/SIGTERM.
pub fn worker_from_args(args: config::WorkerArgs) -> anyhow::Result<()> {
    worker_cli::run(args)
}
