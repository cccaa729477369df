//! mtgp: learns one multi-task Gaussian process model of a compliant robot across the loads it
//! lifts, trains it in durable background jobs, and serves predictions with variances over HTTP.
//!
//! This package is the top of the workspace (`docs/design.md` §3): the command line ([`cli`]),
//! the process's allocator ([`allocator`]), the configuration that assembles each layer's
//! settings ([`config`]), logging and the metrics recorder ([`telemetry`]), and [`App`], the
//! running service: `mtgp-core`'s use cases behind `mtgp-http`'s router.

pub mod allocator;
pub mod cli;
pub mod config;
pub mod float_mode;
pub mod telemetry;

use mtgp_core::Core;
use tokio::net::TcpListener;

use config::Config;

/// A started application: database open and migrated, workers running, not yet listening.
pub struct App {
    core: Core,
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
        let core = Core::start(config.core.clone()).await?;
        let upkeep = tokio::spawn(metrics_upkeep());
        Ok(Self {
            core,
            config,
            upkeep,
        })
    }

    /// The use cases (tests step the workers through `core().workers()`).
    pub fn core(&self) -> &Core {
        &self.core
    }

    /// Serves on `listener` until `shutdown` resolves; then stops accepting, finishes in-flight
    /// requests, hands running jobs back to the queue and closes the database.
    pub async fn serve(
        self,
        listener: TcpListener,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let router = mtgp_http::app(
            &self.core,
            telemetry::metrics_handle().clone(),
            &self.config.http,
        );
        tracing::info!(addr = %listener.local_addr()?, workers = self.config.core.workers, "listening");
        axum::serve(listener, router)
            .with_graceful_shutdown(shutdown)
            .await?;
        self.upkeep.abort();
        self.core.shutdown().await?;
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
