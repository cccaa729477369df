//! Which rows of a new load to measure (`mtgp collection`): the new task's error on its
//! validation rows against the number of its rows, 2 to 20, when the rows are those
//! `POST /v1/models/{id}/suggest` picks (`mtgp_gp::suggest` on the adapted model, one row at a
//! time), random rows of the new task's pool, or evenly spaced ones.
//!
//! The data, the new task (430 g), its validation rows and its pool are those of the thesis's
//! protocol ([`crate::experiment::Problem`]); the model is fitted once on all rows of the first
//! previously seen tasks (five by default; 2-D task features, marginal likelihood); every
//! number of rows of every strategy is an adaptation of that model to those rows
//! (`Posterior::adapt`, its default options), scored on the validation rows. Draw `r` shuffles the
//! pool with the protocol's own stream: random takes its first rows; suggestion starts from its
//! first two and adds the candidate (a pool row not yet measured) that lowers the integrated
//! variance over the pool most; evenly spaced rows are the same in every draw.

mod report;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, anyhow};
use mtgp_gp::{
    AdaptOptions, Criterion, NewTask, Parallelism, Posterior, PredictOptions, SuggestTask, fit,
    nll, rmse, suggest,
};

use crate::experiment::{Direction, Method, Problem};
use crate::sim::{self, Preset};

pub use report::{write_figure, write_table};

/// Rows of the new task the curves start from.
pub const FIRST_ROWS: usize = 2;
/// Rows of the new task the curves end at, unless asked otherwise.
pub const DEFAULT_MAX_ROWS: usize = 20;

/// How the new task's rows are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Greedily by `suggest` (integrated variance over the pool).
    Suggest,
    /// At random from the pool.
    Random,
    /// Evenly spaced through the pool, ordered by input.
    Even,
}

impl Strategy {
    /// Every strategy, in the order of the tables and figures.
    pub const ALL: [Strategy; 3] = [Strategy::Suggest, Strategy::Random, Strategy::Even];

    /// Its name in `results.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Suggest => "suggest",
            Strategy::Random => "random",
            Strategy::Even => "evenly-spaced",
        }
    }
}

/// What `mtgp collection` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Which data set.
    pub preset: Preset,
    /// Draws of the random order.
    pub repeats: usize,
    /// Seed of the simulator, the split, the draws and the fit.
    pub seed: u64,
    /// Restarts of the fit on the previously seen tasks.
    pub restarts: usize,
    /// L-BFGS iterations per restart of that fit.
    pub max_iterations: usize,
    /// The largest number of the new task's rows.
    pub max_rows: usize,
    /// Previously seen tasks the model is fitted on, the first of the protocol's order (1 to 5).
    pub previous: usize,
    /// Directory for `results.csv`, `results.md` and `collection.svg`.
    pub out: PathBuf,
}

/// One scored adaptation.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// The strategy.
    pub strategy: Strategy,
    /// The draw.
    pub repeat: usize,
    /// Rows of the new task.
    pub rows: usize,
    /// RMSE on the validation rows (m).
    pub rmse: f64,
    /// Mean negative log predictive density on the validation rows (noisy variance).
    pub nll: f64,
}

/// The forward map's data of `problem` (`c4` from the pressures).
const DIRECTION: Direction = Direction::Forward;

/// Runs the study and writes its files; returns every score.
pub fn run(settings: &Settings) -> anyhow::Result<Vec<Score>> {
    let started = Instant::now();
    let problem = Problem::new(settings.preset, settings.seed)?;
    let max_rows = settings.max_rows.min(problem.pool.len());
    if max_rows < FIRST_ROWS {
        return Err(anyhow!("at least {FIRST_ROWS} rows of the new task"));
    }
    let parent = fit_previous(&problem, settings)?;
    let (validation_x, validation_y) = problem.new_task_rows(DIRECTION, &problem.validation);
    // The scores of the model adapted to `rows` (`child`).
    let score_child = |strategy, repeat, rows: usize, child: &Posterior| -> anyhow::Result<Score> {
        let task = child.task(&new_task_name()).expect("the adapted task");
        let p = child.predict(task, &validation_x, PredictOptions::default())?;
        Ok(Score {
            strategy,
            repeat,
            rows,
            rmse: rmse(&p, &validation_y),
            nll: nll(&p, &validation_y),
        })
    };
    let score = |strategy, repeat, rows: &[usize]| -> anyhow::Result<Score> {
        score_child(
            strategy,
            repeat,
            rows.len(),
            &adapted(&parent, &problem, rows)?,
        )
    };
    let mut scores = Vec::new();
    let even = evenly_spaced(&problem, max_rows);
    for rows in FIRST_ROWS..=max_rows {
        scores.push(score(Strategy::Even, 0, &even[rows - FIRST_ROWS])?);
    }
    for repeat in 0..settings.repeats {
        let order = problem.training_rows(100, repeat);
        for rows in FIRST_ROWS..=max_rows {
            scores.push(score(Strategy::Random, repeat, &order[..rows])?);
        }
        // Each adaptation is scored and then suggests the next row.
        let mut chosen = order[..FIRST_ROWS].to_vec();
        loop {
            let child = adapted(&parent, &problem, &chosen)?;
            scores.push(score_child(
                Strategy::Suggest,
                repeat,
                chosen.len(),
                &child,
            )?);
            if chosen.len() == max_rows {
                break;
            }
            chosen.push(next_suggested(&child, &problem, &chosen)?);
        }
    }
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    report::write_csv(&settings.out.join("results.csv"), &scores)?;
    write_table(
        &settings.out.join("results.md"),
        settings,
        &scores,
        started.elapsed().as_secs_f64(),
    )?;
    write_figure(&settings.out.join("collection.svg"), settings, &scores)?;
    Ok(scores)
}

/// The model of the five previously seen tasks (all their rows), factored.
fn fit_previous(problem: &Problem, settings: &Settings) -> anyhow::Result<Posterior> {
    let previous = settings.previous.clamp(1, problem.new_index());
    let (mut inputs, mut tasks, mut outputs) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..previous {
        let (x, y) = problem.task_rows(DIRECTION, t);
        inputs.extend(x);
        tasks.extend(std::iter::repeat_n(t, y.len()));
        outputs.extend(y);
    }
    let names = problem.task_names(previous)[..previous].to_vec();
    let data = mtgp_gp::TrainingData::new(
        inputs,
        problem.dim(DIRECTION),
        tasks,
        outputs,
        names,
        Vec::new(),
    )?;
    let mut spec = Method::FeaturesMll.spec(settings.restarts, settings.seed, None);
    spec.options.max_iterations = settings.max_iterations;
    let never = AtomicBool::new(false);
    let parallelism = Parallelism::rayon(2, 700);
    let model = fit(data, &spec, parallelism, &mut |_| {}, &never)?.model;
    Ok(model.posterior_with(parallelism)?)
}

/// `parent` adapted to rows `rows` of the new task.
fn adapted(parent: &Posterior, problem: &Problem, rows: &[usize]) -> anyhow::Result<Posterior> {
    let (inputs, outputs) = problem.new_task_rows(DIRECTION, rows);
    let task = NewTask {
        name: new_task_name(),
        attributes: Vec::new(),
        inputs,
        outputs,
    };
    Ok(parent.adapt(task, AdaptOptions::default())?.posterior)
}

/// The pool row `suggest` picks on `child` (the model adapted to rows `chosen`), among the pool
/// rows not yet chosen.
fn next_suggested(child: &Posterior, problem: &Problem, chosen: &[usize]) -> anyhow::Result<usize> {
    let task = child.task(&new_task_name()).expect("the adapted task");
    let open: Vec<usize> = problem
        .pool
        .iter()
        .copied()
        .filter(|i| !chosen.contains(i))
        .collect();
    let (candidates, _) = problem.new_task_rows(DIRECTION, &open);
    let posterior = child.candidate_posterior(
        SuggestTask::Known(task),
        &candidates,
        Parallelism::SEQUENTIAL,
    )?;
    let picked = suggest(
        vec![posterior],
        1,
        Criterion::IntegratedVariance,
        Parallelism::SEQUENTIAL,
    )?;
    Ok(open[picked.picks[0].candidate])
}

/// For each number of rows from [`FIRST_ROWS`] to `max_rows`, that many pool rows evenly spaced
/// through the pool sorted by input (lexicographically for several inputs).
fn evenly_spaced(problem: &Problem, max_rows: usize) -> Vec<Vec<usize>> {
    let mut sorted = problem.pool.clone();
    let key = |i: usize| problem.encode(problem.new_task_row(i), DIRECTION).0;
    sorted.sort_by(|&a, &b| {
        key(a)
            .iter()
            .zip(key(b).iter())
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let last = sorted.len() - 1;
    (FIRST_ROWS..=max_rows)
        .map(|k| {
            (0..k)
                .map(|j| sorted[(j * last + (k - 1) / 2) / (k - 1)])
                .collect()
        })
        .collect()
}

/// The new task's name in the simulator's data.
pub fn new_task_name() -> String {
    sim::task_name(crate::experiment::protocol::NEW_TASK_G)
}

#[cfg(test)]
mod tests;
