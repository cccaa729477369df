//! `mtgp simulate` without its command line: simulate the trunk for some loads and write the CSV.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::Context;

use super::{DEFAULT_LOADS, Preset, SimError, SimParams, csv, dataset_with};

/// What to simulate and where to write it.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Which pressures are swept.
    pub preset: Preset,
    /// Seed of the measurement noise; the same seed gives the same numbers.
    pub seed: u64,
    /// Loads in grams (0..=600, no repeats), one task each, in this order.
    pub loads: Vec<u32>,
    /// Width of the pressure hysteresis (play operator), bar; 0 turns it off.
    pub hysteresis_bar: f64,
    /// The CSV file to write; `None` writes to standard output.
    pub out: Option<PathBuf>,
}

impl Settings {
    /// `preset` for the thesis's loads, seed 0, no hysteresis, to standard output.
    pub fn new(preset: Preset) -> Self {
        Self {
            preset,
            seed: 0,
            loads: DEFAULT_LOADS.to_vec(),
            hysteresis_bar: 0.0,
            out: None,
        }
    }
}

/// Simulates the data set of `settings` and writes it as CSV ([`csv::write`]).
pub fn write_csv(settings: &Settings) -> anyhow::Result<()> {
    let params = SimParams {
        play_width_bar: settings.hysteresis_bar,
        ..SimParams::default()
    };
    let rows = dataset_with(&params, settings.preset, settings.seed, &settings.loads)?;
    match &settings.out {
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
    use super::*;

    #[test]
    fn bad_loads_are_errors_naming_the_load() {
        for loads in [vec![0, 700], vec![78, 78]] {
            let settings = Settings {
                loads,
                ..Settings::new(Preset::Small)
            };
            let message = write_csv(&settings).unwrap_err().to_string();
            assert!(message.contains("load"), "{message}");
        }
    }

    #[test]
    fn writes_the_file_given_by_out() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("small.csv");
        let settings = Settings {
            loads: vec![0, 430],
            seed: 4,
            out: Some(path.clone()),
            ..Settings::new(Preset::Small)
        };
        write_csv(&settings).unwrap();
        let rows = csv::read(File::open(&path).unwrap()).unwrap();
        assert_eq!(
            rows,
            super::super::dataset(Preset::Small, 4, &[0, 430]).unwrap()
        );
        let missing = Settings {
            out: Some("/nonexistent/dir/x.csv".into()),
            ..Settings::new(Preset::Small)
        };
        assert!(
            write_csv(&missing)
                .unwrap_err()
                .to_string()
                .contains("/nonexistent/dir/x.csv")
        );
    }
}
