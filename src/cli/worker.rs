//! `mtgp worker`: training workers without the HTTP service, for a deployment where API processes
//! and worker processes share one database. Jobs are claimed from the same queue `serve` fills;
//! SIGTERM/SIGINT hand running jobs back to it.

use std::time::Duration;

use clap::Args;
use mtgp_core::jobs::WorkerSettings;
use mtgp_core::{Core, CoreSettings};

use crate::shutdown_signal;
use crate::telemetry::{self, LogFormat};

/// The database flag `serve`, `worker` and `token` share.
#[derive(Debug, Clone, Args)]
pub struct DatabaseArgs {
    /// Database URL (an SQLite file is created if missing).
    #[arg(long, env = "MTGP_DATABASE_URL", default_value = "sqlite://mtgp.db")]
    pub database_url: String,
}

/// The training workers' flags `serve` and `worker` share.
#[derive(Debug, Clone, Args)]
pub struct WorkerArgs {
    /// Training worker threads (default: the number of CPUs).
    #[arg(long, env = "MTGP_WORKERS")]
    pub workers: Option<usize>,
    /// Seconds a training job's lease lasts without a heartbeat (a crashed worker's job is re-queued after this).
    #[arg(long, env = "MTGP_LEASE_SECS", default_value_t = WorkerSettings::default().lease.as_secs())]
    pub lease_secs: u64,
    /// Milliseconds between heartbeats of a running job (progress writes, cancel checks).
    #[arg(long, env = "MTGP_HEARTBEAT_MS", default_value_t = WorkerSettings::default().heartbeat.as_millis() as u64)]
    pub heartbeat_ms: u64,
}

impl WorkerArgs {
    /// Worker threads to start.
    pub fn threads(&self) -> usize {
        self.workers.unwrap_or_else(mtgp_core::default_workers)
    }

    /// Lease and heartbeat (the poll as given), clamped to sane minima.
    pub fn settings(&self, poll: Duration) -> WorkerSettings {
        WorkerSettings {
            lease: Duration::from_secs(self.lease_secs.max(1)),
            heartbeat: Duration::from_millis(self.heartbeat_ms.max(10)),
            poll,
        }
    }
}

/// `mtgp worker` flags: the training workers alone, against the database a `serve` also uses.
#[derive(Debug, Clone, Args)]
pub struct WorkerCommand {
    #[command(flatten)]
    pub database: DatabaseArgs,
    #[command(flatten)]
    pub workers: WorkerArgs,
    /// Log format.
    #[arg(long, env = "MTGP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Milliseconds an idle worker waits before looking for queued jobs again.
    #[arg(long, env = "MTGP_POLL_MS", default_value_t = WorkerSettings::default().poll.as_millis() as u64)]
    pub poll_ms: u64,
}

/// Runs the workers until SIGINT/SIGTERM.
pub fn run(args: WorkerCommand) -> anyhow::Result<()> {
    telemetry::init_logging(args.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let threads = args.workers.threads().max(1);
        let settings = CoreSettings {
            workers: threads,
            // This process answers no request: nothing to prepare models for.
            warm_models: false,
            worker: args
                .workers
                .settings(Duration::from_millis(args.poll_ms.max(10))),
            ..CoreSettings::new(&args.database.database_url)
        };
        let core = Core::start(settings).await?;
        tracing::info!(workers = threads, "working");
        shutdown_signal().await;
        // Running fits stop at their next heartbeat and their jobs go back to the queue.
        core.shutdown().await?;
        tracing::info!("stopped");
        Ok(())
    })
}
