//! `mtgp sharing`: the flags of `mtgp_lab::sharing::run`.

use std::path::PathBuf;

use mtgp_lab::sharing::Settings;

use super::study::{StudyArgs, count, written};

/// `mtgp sharing` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct SharingArgs {
    #[command(flatten)]
    pub study: StudyArgs,
    /// Directory for results.csv and results.md (created if missing).
    #[arg(long, default_value = "sharing-out")]
    pub out: PathBuf,
}

impl From<SharingArgs> for Settings {
    fn from(args: SharingArgs) -> Self {
        let s = args.study;
        Settings {
            preset: s.preset,
            repeats: count(s.repeats),
            seed: s.seed,
            restarts: count(s.restarts),
            max_iterations: count(s.max_iterations),
            out: args.out,
        }
    }
}

/// Runs the study and says where its files are.
pub fn run(args: SharingArgs) -> anyhow::Result<()> {
    let settings = Settings::from(args);
    let scores = mtgp_lab::sharing::run(&settings)?;
    written(scores.len(), &settings.out);
    Ok(())
}
