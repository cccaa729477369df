//! The flags the studies of the simulator share (`mtgp collection`, `mtgp sharing`): the data
//! set, the draws, the seed and the fit budget.

use std::path::Path;

use mtgp_lab::experiment::{DEFAULT_MAX_ITERATIONS, DEFAULT_REPEATS, DEFAULT_RESTARTS};
use mtgp_lab::sim::Preset;

/// Data set, draws, seed and fit budget.
#[derive(Debug, Clone, clap::Args)]
pub struct StudyArgs {
    /// Which data set: `small` (input p1), `big` or `trajectory` (inputs p1..p3).
    #[arg(long, value_parser = super::simulate::preset())]
    pub preset: Preset,
    /// Draws of the new load's rows.
    #[arg(long, default_value_t = DEFAULT_REPEATS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub repeats: u64,
    /// Seed of the simulator, the split, the draws and the fits.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Optimizer restarts of each fit on the previously seen loads.
    #[arg(long, default_value_t = DEFAULT_RESTARTS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub restarts: u64,
    /// L-BFGS iterations per restart.
    #[arg(long, default_value_t = DEFAULT_MAX_ITERATIONS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_iterations: u64,
}

/// A count flag as a `usize` (clap's ranges keep every count within it).
pub fn count(n: u64) -> usize {
    usize::try_from(n).unwrap_or(usize::MAX)
}

/// Says how many scores a study wrote, and where its table is.
pub fn written(scores: usize, out: &Path) {
    eprintln!(
        "{scores} scores; {} written",
        out.join("results.md").display()
    );
}
