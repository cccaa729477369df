//! `mtgp simulate`: the flags of `mtgp_lab::sim::write_csv`.

use std::path::PathBuf;

use mtgp_lab::sim::{DEFAULT_LOADS, Preset, Settings};

/// `--preset`'s parser: the simulator's presets by name.
pub(crate) fn preset() -> impl clap::builder::TypedValueParser<Value = Preset> {
    super::one_of(Preset::ALL.map(|p| (p.name(), p.about())))
}

/// `mtgp simulate` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {
    /// Which pressures are swept: `small` (chamber 1, 51 rows per load), `big` (chambers 1–3 on a
    /// grid, 216 rows per load) or `trajectory` (chambers 1–3 along a seeded smooth random path,
    /// each load its own, 216 rows per load).
    #[arg(long, value_parser = preset())]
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

impl From<SimulateArgs> for Settings {
    fn from(args: SimulateArgs) -> Self {
        Settings {
            preset: args.preset,
            seed: args.seed,
            loads: args.loads,
            hysteresis_bar: args.hysteresis,
            out: args.out,
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use mtgp_lab::sim::write_csv;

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
        assert_eq!(Settings::from(args), Settings::new(Preset::Small));
    }

    #[test]
    fn bad_flags_are_errors() {
        assert!(parse(&[]).is_err(), "--preset is required");
        assert!(parse(&["--preset", "medium"]).is_err());
        assert!(parse(&["--preset", "big", "--loads", "0,abc"]).is_err());
        assert!(parse(&["--preset", "big", "--seed", "-1"]).is_err());
        for loads in ["0,700", "78,78"] {
            let args = parse(&["--preset", "small", "--loads", loads]).unwrap();
            let message = write_csv(&args.into()).unwrap_err().to_string();
            assert!(message.contains("load"), "{message}");
        }
    }

    #[test]
    fn out_names_the_file() {
        let args = parse(&[
            "--preset",
            "big",
            "--out",
            "/tmp/x.csv",
            "--hysteresis",
            "0.04",
        ]);
        let settings = Settings::from(args.unwrap());
        assert_eq!(settings.out.as_deref(), Some("/tmp/x.csv".as_ref()));
        assert_eq!(
            (settings.preset, settings.hysteresis_bar),
            (Preset::Big, 0.04)
        );
    }
}
