//! `mtgp collection`: the flags of `mtgp_lab::collection::run`.

use std::path::PathBuf;

use mtgp_lab::collection::{DEFAULT_MAX_ROWS, Settings};
use mtgp_lab::experiment::{DEFAULT_MAX_ITERATIONS, DEFAULT_REPEATS, DEFAULT_RESTARTS};
use mtgp_lab::sim::Preset;

/// `mtgp collection` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectionArgs {
    /// Which data set: `small` (input p1), `big` or `trajectory` (inputs p1..p3).
    #[arg(long, value_parser = super::simulate::preset())]
    pub preset: Preset,
    /// Draws of the random order of the new load's rows.
    #[arg(long, default_value_t = DEFAULT_REPEATS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub repeats: u64,
    /// Seed of the simulator, the split, the draws and the fit.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Optimizer restarts of the fit on the previously seen loads.
    #[arg(long, default_value_t = DEFAULT_RESTARTS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub restarts: u64,
    /// L-BFGS iterations per restart of that fit.
    #[arg(long, default_value_t = DEFAULT_MAX_ITERATIONS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_iterations: u64,
    /// The largest number of the new load's rows (from 2).
    #[arg(long, default_value_t = DEFAULT_MAX_ROWS as u64, value_parser = clap::value_parser!(u64).range(2..))]
    pub max_rows: u64,
    /// Previously seen loads the model is fitted on, the first of 0, 600, 78, 200, 300 g.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=5))]
    pub prev: u64,
    /// Directory for results.csv, results.md and collection.svg (created if missing).
    #[arg(long, default_value = "collection-out")]
    pub out: PathBuf,
}

impl From<CollectionArgs> for Settings {
    fn from(args: CollectionArgs) -> Self {
        // clap's ranges keep every count within usize.
        let count = |n: u64| usize::try_from(n).unwrap_or(usize::MAX);
        Settings {
            preset: args.preset,
            repeats: count(args.repeats),
            seed: args.seed,
            restarts: count(args.restarts),
            max_iterations: count(args.max_iterations),
            max_rows: count(args.max_rows),
            previous: count(args.prev),
            out: args.out,
        }
    }
}

/// Runs the study and says where its files are.
pub fn run(args: CollectionArgs) -> anyhow::Result<()> {
    let settings = Settings::from(args);
    let scores = mtgp_lab::collection::run(&settings)?;
    eprintln!(
        "{} scores; {} written",
        scores.len(),
        settings.out.join("results.md").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        args: CollectionArgs,
    }

    #[test]
    fn defaults_and_bad_flags() {
        let parse = |flags: &[&str]| {
            Command::try_parse_from(std::iter::once("collection").chain(flags.iter().copied()))
                .map(|c| Settings::from(c.args))
        };
        let s = parse(&["--preset", "big"]).unwrap();
        assert_eq!(
            (
                s.repeats,
                s.restarts,
                s.max_iterations,
                s.max_rows,
                s.previous
            ),
            (
                DEFAULT_REPEATS,
                DEFAULT_RESTARTS,
                DEFAULT_MAX_ITERATIONS,
                DEFAULT_MAX_ROWS,
                5
            )
        );
        assert_eq!(
            parse(&["--preset", "small", "--prev", "1"])
                .unwrap()
                .previous,
            1
        );
        for bad in [
            ["--prev", "0"],
            ["--prev", "6"],
            ["--max-rows", "1"],
            ["--repeats", "0"],
        ] {
            let flags = ["--preset", "small", bad[0], bad[1]];
            assert!(parse(&flags).is_err(), "{bad:?}");
        }
    }
}
