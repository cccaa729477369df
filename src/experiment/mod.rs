//! The thesis's evaluation protocol, offline, on the simulator (`mtgp experiment`).
//!
//! The new task is 430 g; 25 % of its rows are held out for validation; the training amounts are
//! {5, 10, 20, 70, 90} % of the rest; the previously seen tasks 0, 600, 78, 200, 300 g are added
//! in that order with all their rows; every cell is repeated over `R` random draws of the
//! training subset. Output `c4` from `p1` (small) or `p1..p3` (big); the inverse direction
//! learns `p1` from `c4` (small) or from `c1..c3` (big). See [`protocol`] for the data and methods, [`runner`] for the
//! fits, [`report`] for the tables and [`figures`] for the plots.

pub mod figures;
pub mod journal;
pub mod protocol;
pub mod report;
pub mod runner;

#[cfg(test)]
mod tests;

use std::path::PathBuf;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};

use journal::Journal;

pub use protocol::{Direction, Method, Problem};
pub use runner::{Cell, Outcome, Plan, Results};

use crate::sim::Preset;

/// `mtgp experiment` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ExperimentArgs {
    /// Which data set: `small` (input p1) or `big` (inputs p1..p3).
    #[arg(long, value_enum)]
    pub preset: Preset,
    /// Forward (c4 from pressures) or inverse (p1 from c4 for small, from c1..c3 for big).
    #[arg(long, value_enum, default_value_t = Direction::Forward)]
    pub direction: Direction,
    /// Random draws of the training subset per cell.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub repeats: u64,
    /// Seed of the simulator, the split, the draws and the fits.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Optimizer restarts per fit.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub restarts: u64,
    /// L-BFGS iterations per restart.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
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
    #[arg(long, default_value = "experiment-out")]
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

impl ExperimentArgs {
    /// The plan these flags ask for.
    pub fn plan(&self) -> anyhow::Result<Plan> {
        let mut plan = Plan::full(
            self.preset,
            self.direction,
            self.repeats as usize,
            self.seed,
        );
        plan.restarts = self.restarts as usize;
        plan.max_iterations = self.max_iterations as usize;
        if let Some(names) = &self.methods {
            let allowed = Method::all(self.direction);
            plan.methods = names
                .iter()
                .map(|name| {
                    allowed
                        .iter()
                        .copied()
                        .find(|m| m.name() == name)
                        .with_context(|| {
                            let known: Vec<&str> = allowed.iter().map(|m| m.name()).collect();
                            format!(
                                "unknown method {name:?} for the {} direction; known: {}",
                                self.direction.name(),
                                known.join(", ")
                            )
                        })
                })
                .collect::<anyhow::Result<_>>()?;
        }
        if let Some(amounts) = &self.amounts {
            plan.amounts_pct = amounts.clone();
        }
        if let Some(prev) = &self.prev {
            plan.previous = prev.iter().map(|&p| p as usize).collect();
        }
        if plan.methods.is_empty() || plan.amounts_pct.is_empty() || plan.previous.is_empty() {
            bail!("--methods, --amounts and --prev must each name at least one value");
        }
        if let Some(threads) = self.threads {
            plan.threads = threads as usize;
        }
        Ok(plan)
    }
}

/// Runs `mtgp experiment`.
pub fn run(args: ExperimentArgs) -> anyhow::Result<()> {
    let plan = args.plan()?;
    let problem = Problem::new(plan.preset, plan.seed)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} fits, eta {eta}",
            )
            .context("progress bar template")?
            .progress_chars("=> "),
        );
        bar
    };
    let (journal, earlier) = Journal::open(&args.out, &plan, args.resume)?;
    let journal_error = std::sync::Mutex::new(None);
    let record = |outcome: &Outcome| {
        if let Err(e) = journal.append(plan.direction, outcome) {
            journal_error
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get_or_insert(e);
        }
    };
    let results = runner::run(
        &plan,
        &problem,
        &bar,
        &figures::keep_for(&plan),
        earlier,
        &record,
    );
    if let Some(e) = journal_error
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
    {
        return Err(e);
    }
    journal.finish(plan.direction)?;
    report::write_all(&results, &problem, &args.out)?;
    figures::write_all(&results, &problem, &args.out)?;
    let failed = results
        .outcomes
        .iter()
        .filter(|o| o.error.is_some())
        .count();
    if !args.quiet {
        eprintln!(
            "{} fits ({failed} failed) in {:.0} s; wrote {}",
            results.outcomes.len(),
            results.wall_seconds,
            args.out.display()
        );
    }
    Ok(())
}
