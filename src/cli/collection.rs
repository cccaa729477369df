//! `mtgp collection`: the flags of `mtgp_lab::collection::run`.

use std::path::PathBuf;

use mtgp_lab::collection::{DEFAULT_MAX_ROWS, Settings};

use super::study::{StudyArgs, count, written};

/// `mtgp collection` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectionArgs {
    #[command(flatten)]
    pub study: StudyArgs,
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
        let s = args.study;
        Settings {
            preset: s.preset,
            repeats: count(s.repeats),
            seed: s.seed,
            restarts: count(s.restarts),
            max_iterations: count(s.max_iterations),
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
    written(scores.len(), &settings.out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use mtgp_lab::experiment::{DEFAULT_MAX_ITERATIONS, DEFAULT_REPEATS, DEFAULT_RESTARTS};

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
