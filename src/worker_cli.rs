//! `mtgp worker`: training workers without the HTTP service, for a deployment where API processes
//! and worker processes share one database. Jobs are claimed from the same queue `serve` fills;
//! SIGTERM/SIGINT hand running jobs back to it.

use anyhow::Context;

use crate::config::WorkerArgs;
use crate::store::Store;
use crate::{jobs, shutdown_signal, telemetry};

/// Runs the workers until SIGINT/SIGTERM.
pub fn run(args: WorkerArgs) -> anyhow::Result<()> {
    telemetry::init_logging(args.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let store = Store::connect(&args.database_url)
            .await
            .with_context(|| format!("opening {}", args.database_url))?;
        let threads = args.threads();
        let pool = jobs::recovery::start_pool(&store, args.settings(), threads).await?;
        tracing::info!(workers = threads, "working");
        shutdown_signal().await;
        // Running fits stop at their next heartbeat and their jobs go back to the queue.
        tokio::task::spawn_blocking(move || pool.shutdown()).await?;
        store.close().await;
        tracing::info!("stopped");
        Ok(())
    })
}
