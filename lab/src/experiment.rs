//! The thesis's evaluation protocol, offline, on the simulator (`mtgp experiment`).
//!
//! The new task is 430 g; 25 % of its rows are held out for validation; the training amounts are
//! {5, 10, 20, 70, 90} % of the rest; the previously seen tasks 0, 600, 78, 200, 300 g are added
//! in that order with all their rows; every cell is repeated over `R` random draws of the
//! training subset. Output `c4` from `p1` (small) or `p1..p3` (big, trajectory); the inverse
//! direction learns `p1` from `c4` (small) or from `c1..c3` (big, trajectory). See [`protocol`] for the data and
//! methods, [`runner`] for the fits, [`journal`] for `results.csv`, [`report`] for the tables and
//! [`figures`] for the plots.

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

pub use protocol::{Direction, Method, PREVIOUS_ORDER_G, Problem};
pub use runner::{Cell, Outcome, Plan, Results};

use crate::sim::Preset;

/// Random draws of the training subset per cell, unless asked otherwise.
pub const DEFAULT_REPEATS: usize = 10;
/// Optimizer restarts per fit, unless asked otherwise.
pub const DEFAULT_RESTARTS: usize = 10;
/// L-BFGS iterations per restart, unless asked otherwise.
pub const DEFAULT_MAX_ITERATIONS: usize = 200;
/// The output directory, unless asked otherwise.
pub const DEFAULT_OUT: &str = "experiment-out";

/// What `mtgp experiment` runs and where it writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Which data set.
    pub preset: Preset,
    /// Forward or inverse map.
    pub direction: Direction,
    /// Random draws of the training subset per cell, at least 1.
    pub repeats: usize,
    /// Seed of the simulator, the split, the draws and the fits.
    pub seed: u64,
    /// Optimizer restarts per fit, at least 1.
    pub restarts: usize,
    /// L-BFGS iterations per restart, at least 1.
    pub max_iterations: usize,
    /// Only these methods, by their names in `results.csv` (`None`: all of the direction).
    pub methods: Option<Vec<String>>,
    /// Only these training amounts, % in 1..=100 (`None`: [`protocol::AMOUNTS_PCT`]).
    pub amounts: Option<Vec<u32>>,
    /// Only these numbers of previously seen tasks, each in 0..=5 (`None`: all).
    pub previous: Option<Vec<usize>>,
    /// Worker threads, at least 1 (`None`: all cores).
    pub threads: Option<usize>,
    /// Directory for `results.csv`, `results.md` and the figures (created if missing).
    pub out: PathBuf,
    /// No progress bar and no summary line.
    pub quiet: bool,
    /// Carry on from the fits already in `out`'s `results.csv` (same preset, direction, seed,
    /// restarts and iterations); more repeats, methods, amounts or previously seen tasks may be
    /// asked for.
    pub resume: bool,
}

impl Settings {
    /// The whole protocol on `preset`, forward, with the default budget, into [`DEFAULT_OUT`].
    pub fn new(preset: Preset) -> Self {
        Self {
            preset,
            direction: Direction::Forward,
            repeats: DEFAULT_REPEATS,
            seed: 0,
            restarts: DEFAULT_RESTARTS,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            methods: None,
            amounts: None,
            previous: None,
            threads: None,
            out: PathBuf::from(DEFAULT_OUT),
            quiet: false,
            resume: false,
        }
    }

    /// The plan these settings ask for; an error names a setting out of its range.
    pub fn plan(&self) -> anyhow::Result<Plan> {
        for (name, value) in [
            ("repeats", self.repeats),
            ("restarts", self.restarts),
            ("max_iterations", self.max_iterations),
            ("threads", self.threads.unwrap_or(1)),
        ] {
            if value == 0 {
                bail!("{name} must be at least 1");
            }
        }
        let mut plan = Plan::full(self.preset, self.direction, self.repeats, self.seed);
        plan.restarts = self.restarts;
        plan.max_iterations = self.max_iterations;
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
            if let Some(bad) = amounts.iter().find(|a| !(1..=100).contains(*a)) {
                bail!("amount {bad} % is outside 1..=100");
            }
            plan.amounts_pct = amounts.clone();
        }
        if let Some(previous) = &self.previous {
            if let Some(bad) = previous.iter().find(|&&p| p > PREVIOUS_ORDER_G.len()) {
                bail!(
                    "{bad} previously seen tasks is more than the {} there are",
                    PREVIOUS_ORDER_G.len()
                );
            }
            plan.previous = previous.clone();
        }
        if plan.methods.is_empty() || plan.amounts_pct.is_empty() || plan.previous.is_empty() {
            bail!("--methods, --amounts and --prev must each name at least one value");
        }
        if let Some(threads) = self.threads {
            plan.threads = threads;
        }
        Ok(plan)
    }
}

/// Runs `mtgp experiment`: every fit of the plan (journalled as it finishes), then the tables and
/// the figures.
pub fn run(settings: &Settings) -> anyhow::Result<()> {
    let plan = settings.plan()?;
    let problem = Problem::new(plan.preset, plan.seed)?;
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let bar = if settings.quiet {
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
    let (journal, earlier) = Journal::open(&settings.out, &plan, settings.resume)?;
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
    report::write_all(&results, &problem, &settings.out)?;
    figures::write_all(&results, &problem, &settings.out)?;
    let failed = results
        .outcomes
        .iter()
        .filter(|o| o.error.is_some())
        .count();
    if !settings.quiet {
        eprintln!(
            "{} fits ({failed} failed) in {:.0} s; wrote {}",
            results.outcomes.len(),
            results.wall_seconds,
            settings.out.display()
        );
    }
    Ok(())
}
