//! The thesis's evaluation protocol, offline.

/// `mtgp experiment` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ExperimentArgs {}

/// Runs `mtgp experiment`.
pub fn run(_args: ExperimentArgs) -> anyhow::Result<()> {
    anyhow::bail!("experiment is not built yet")
}
