//! mtgp: learns one multi-task Gaussian process model of a compliant robot across the loads it
//! lifts, trains it in durable background jobs, and serves predictions with variances over HTTP.

pub mod config;
pub mod dashboard;
pub mod experiment;
pub mod sim;

/// Runs `mtgp serve` until SIGINT/SIGTERM.
pub fn serve_from_args(_args: config::ServeArgs) -> anyhow::Result<()> {
    anyhow::bail!("serve is not built yet")
}
