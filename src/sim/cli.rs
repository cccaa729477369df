//! `mtgp simulate`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::Context;

use super::{DEFAULT_LOADS, Preset, SimError, SimParams, csv, dataset_with};

/// `mtgp simulate` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {
    /// Which pressures are swept: `small` (chamber 1, 51 rows per load) or `big` (chambers 1–3,
    /// 216 rows per load).
    #[arg(long, value_enum)]
    pub preset: Preset,
    /// Seed of the measurement noise; the same seed gives the same numbers.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Loads in grams (0..=600, no repeats), one task each, in this order.
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_LOADS)]
    pub loads: Vec<u32>,
    /// Width of the pressure hysteresis (play operator), bar; 0 turns it off.
    #[arg(long, default_value_t = 0.0)]
    pub hysteresis: f64,
    /// Write the CSV here instead of to standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `mtgp simulate`.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let params = SimParams {
        play_width_bar: args.hysteresis,
        ..SimParams::default()
    };
    let rows = dataset_with(&params, args.preset, args.seed, &args.loads)?;
    match &args.out {
        Some(path) => {
            let file =
                File::create(path).with_context(|| format!("creating {}", path.display()))?;
            let mut out = BufWriter::new(file);
            csv::write(&rows, &mut out).with_context(|| format!("writing {}", path.display()))?;
            out.flush()
                .with_context(|| format!("writing {}", path.display()))?;
        }
        None => {
            let stdout = std::io::stdout().lock();
            match csv::write(&rows, stdout) {
                // A reader that closes the pipe early (`mtgp simulate | head`) is not a failure.
                Err(SimError::Csv(e)) if is_broken_pipe(&e) => {}
                result => result.context("writing to standard output")?,
            }
        }
    }
    Ok(())
}

fn is_broken_pipe(error: &::csv::Error) -> bool {
    matches!(error.kind(), ::csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::BrokenPipe)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        args: SimulateArgs,
    }

    fn parse(flags: &[&str]) -> Result<SimulateArgs, clap::Error> {
        Command::try_parse_from(std::iter::once("simulate").chain(flags.iter().copied()))
            .map(|c| c.args)
    }

    #[test]
    fn defaults_are_the_thesis_loads_and_seed_0() {
        let args = parse(&["--preset", "small"]).unwrap();
        assert_eq!(args.loads, DEFAULT_LOADS);
        assert_eq!(args.seed, 0);
        assert!(args.out.is_none());
    }

    #[test]
    fn bad_flags_are_errors() {
        assert!(parse(&[]).is_err(), "--preset is required");
        assert!(parse(&["--preset", "medium"]).is_err());
        assert!(parse(&["--preset", "big", "--loads", "0,abc"]).is_err());
        assert!(parse(&["--preset", "big", "--seed", "-1"]).is_err());
        for loads in ["0,700", "78,78"] {
            let args = parse(&["--preset", "small", "--loads", loads]).unwrap();
            let message = run(args).unwrap_err().to_string();
            assert!(message.contains("load"), "{message}");
        }
    }

    #[test]
    fn writes_the_file_given_by_out() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("small.csv");
        let args = parse(&[
            "--preset",
            "small",
            "--loads",
            "0,430",
            "--seed",
            "4",
            "--out",
            path.to_str().unwrap(),
        ])
        .unwrap();
        run(args).unwrap();
        let rows = csv::read(File::open(&path).unwrap()).unwrap();
        assert_eq!(
            rows,
            super::super::dataset(Preset::Small, 4, &[0, 430]).unwrap()
        );
        let missing = parse(&["--preset", "small", "--out", "/nonexistent/dir/x.csv"]).unwrap();
        assert!(
            run(missing)
                .unwrap_err()
                .to_string()
                .contains("/nonexistent/dir/x.csv")
        );
    }
}
