//! `mtgp experiment`: the flags of `mtgp_lab::experiment::run`.

use std::path::PathBuf;

use mtgp_lab::experiment::{
    DEFAULT_MAX_ITERATIONS, DEFAULT_OUT, DEFAULT_REPEATS, DEFAULT_RESTARTS, Direction, Settings,
};
use mtgp_lab::sim::Preset;

/// `--direction`'s parser: the two maps by name.
fn direction() -> impl clap::builder::TypedValueParser<Value = Direction> {
    super::one_of(Direction::ALL.map(|d| (d.name(), d.about())))
}

/// `mtgp experiment` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ExperimentArgs {
    /// Which data set: `small` (input p1), `big` or `trajectory` (inputs p1..p3).
    #[arg(long, value_parser = super::simulate::preset())]
    pub preset: Preset,
    /// Forward (c4 from pressures) or inverse (p1 from c4 for small, from c1..c3 for big and
    /// trajectory).
    #[arg(long, value_parser = direction(), default_value_t = Direction::Forward)]
    pub direction: Direction,
    /// Random draws of the training subset per cell.
    #[arg(long, default_value_t = DEFAULT_REPEATS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub repeats: u64,
    /// Seed of the simulator, the split, the draws and the fits.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Optimizer restarts per fit.
    #[arg(long, default_value_t = DEFAULT_RESTARTS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub restarts: u64,
    /// L-BFGS iterations per restart.
    #[arg(long, default_value_t = DEFAULT_MAX_ITERATIONS as u64, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_iterations: u64,
    /// Only these methods (names as in results.csv; default: all of the direction).
    #[arg(long, value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Only these training amounts, % (default: 5,10,20,70,90).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=100))]
    pub amounts: Option<Vec<u32>>,
    /// Only these numbers of previously seen tasks, 0..=5 (default: all).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u64).range(0..=5))]
    pub prev: Option<Vec<u64>>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// Directory for results.csv, results.md and the figures (created if missing).
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Carry on from the fits already in `--out`'s results.csv (same preset, direction, seed,
    /// restarts and iterations); more repeats, methods, amounts or previously seen tasks may be
    /// asked for.
    #[arg(long)]
    pub resume: bool,
}

impl From<ExperimentArgs> for Settings {
    fn from(args: ExperimentArgs) -> Self {
        // clap's ranges keep every count within usize.
        let count = |n: u64| usize::try_from(n).unwrap_or(usize::MAX);
        Settings {
            preset: args.preset,
            direction: args.direction,
            repeats: count(args.repeats),
            seed: args.seed,
            restarts: count(args.restarts),
            max_iterations: count(args.max_iterations),
            methods: args.methods,
            amounts: args.amounts,
            previous: args.prev.map(|p| p.into_iter().map(count).collect()),
            threads: args.threads.map(count),
            out: args.out,
            quiet: args.quiet,
            resume: args.resume,
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use mtgp_lab::experiment::{Method, Problem};

    use super::*;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        args: ExperimentArgs,
    }

    #[test]
    fn the_defaults_are_the_settings_defaults() {
        let args = Command::try_parse_from(["experiment", "--preset", "big"]).unwrap();
        assert_eq!(Settings::from(args.args), Settings::new(Preset::Big));
    }

    #[test]
    fn flags_build_the_plan_and_bad_ones_are_errors() {
        let parse = |flags: &[&str]| {
            Command::try_parse_from(std::iter::once("experiment").chain(flags.iter().copied()))
                .map(|c| c.args)
        };
        let args = parse(&["--preset", "small", "--repeats", "3", "--quiet"]).unwrap();
        let plan = Settings::from(args).plan().unwrap();
        assert_eq!((plan.repeats, plan.direction), (3, Direction::Forward));
        assert_eq!(plan.methods.len(), 6);
        let inverse = parse(&["--preset", "small", "--direction", "inverse"]).unwrap();
        assert_eq!(
            Settings::from(inverse).plan().unwrap().methods,
            [Method::InvInv, Method::FwdInv, Method::Independent]
        );
        let big_inverse = parse(&["--preset", "big", "--direction", "inverse"]).unwrap();
        let problem = Problem::new(Preset::Big, 0).unwrap();
        assert_eq!(
            problem.dim(Settings::from(big_inverse).plan().unwrap().direction),
            3
        );
        assert!(parse(&["--preset", "small", "--repeats", "0"]).is_err());
        let subset = parse(&[
            "--preset",
            "big",
            "--methods",
            "mtgp-features-cv,independent",
            "--amounts",
            "5,90",
            "--prev",
            "0,5",
        ])
        .map(Settings::from)
        .unwrap()
        .plan()
        .unwrap();
        assert_eq!(subset.methods, [Method::FeaturesCv, Method::Independent]);
        assert_eq!(
            (subset.amounts_pct, subset.previous),
            (vec![5, 90], vec![0, 5])
        );
        let wrong_method = parse(&["--preset", "small", "--methods", "inv-inv"]).unwrap();
        assert!(
            Settings::from(wrong_method)
                .plan()
                .unwrap_err()
                .to_string()
                .contains("inv-inv")
        );
        assert!(parse(&["--preset", "small", "--prev", "6"]).is_err());
        assert!(parse(&["--preset", "small", "--amounts", "0"]).is_err());
        assert!(parse(&["--preset", "small", "--direction", "sideways"]).is_err());
        assert!(parse(&[]).is_err());
    }
}
