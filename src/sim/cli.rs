//! `mtgp simulate`.

/// `mtgp simulate` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {}

/// Runs `mtgp simulate`.
pub fn run(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("simulate is not built yet")
}
