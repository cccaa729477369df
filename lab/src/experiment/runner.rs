//! Runs the cells of an experiment on all cores: one fit per (method, amount, previously seen
//! tasks, repeat), each on its own thread's turn, results in cell order.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use indicatif::ProgressBar;
use mtgp_gp::{FittedModel, GpError, Parallelism, PredictOptions, fit, nll, rmse};

use super::protocol::{AMOUNTS_PCT, Direction, Method, Problem};
use crate::sim::Preset;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Which data set.
    pub preset: Preset,
    /// Forward or inverse map.
    pub direction: Direction,
    /// Methods to fit.
    pub methods: Vec<Method>,
    /// Training amounts of the new task, %.
    pub amounts_pct: Vec<u32>,
    /// Numbers of previously seen tasks, each in 0..=5.
    pub previous: Vec<usize>,
    /// Random draws of the training subset.
    pub repeats: usize,
    /// Seed of the simulator, the validation split, the draws and the fits.
    pub seed: u64,
    /// Optimizer restarts per fit.
    pub restarts: usize,
    /// L-BFGS iterations per restart.
    pub max_iterations: usize,
    /// Worker threads.
    pub threads: usize,
}

impl Plan {
    /// The whole protocol of the thesis (§3), with the default optimizer budget.
    pub fn full(preset: Preset, direction: Direction, repeats: usize, seed: u64) -> Self {
        Self {
            preset,
            direction,
            methods: Method::all(direction),
            amounts_pct: AMOUNTS_PCT.to_vec(),
            previous: (0..=5).collect(),
            repeats,
            seed,
            restarts: super::DEFAULT_RESTARTS,
            max_iterations: super::DEFAULT_MAX_ITERATIONS,
            threads: std::thread::available_parallelism().map_or(1, usize::from),
        }
    }

    /// Every cell, `independent` only under 0 previously seen tasks.
    pub fn cells(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        for &method in &self.methods {
            for &amount_pct in &self.amounts_pct {
                for &previous in &self.previous {
                    if !method.uses_previous_tasks() && previous != self.previous[0] {
                        continue;
                    }
                    let previous = if method.uses_previous_tasks() {
                        previous
                    } else {
                        0
                    };
                    for repeat in 0..self.repeats {
                        cells.push(Cell {
                            method,
                            amount_pct,
                            previous,
                            repeat,
                        });
                    }
                }
            }
        }
        cells
    }
}

/// One fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    /// The method.
    pub method: Method,
    /// Training share of the new task, %.
    pub amount_pct: u32,
    /// Previously seen tasks.
    pub previous: usize,
    /// Which draw of the training subset.
    pub repeat: usize,
}

/// A cell's result.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The cell.
    pub cell: Cell,
    /// Mean validation nLL (NaN when the fit failed).
    pub nll: f64,
    /// Validation RMSE (NaN when the fit failed).
    pub rmse: f64,
    /// Wall seconds of the fit (for `fwd-inv`, the forward fit included).
    pub fit_seconds: f64,
    /// Why the fit failed.
    pub error: Option<String>,
    /// The fitted model of the new task's direction (kept for figures; dropped otherwise).
    pub model: Option<FittedModel>,
}

/// Everything an experiment produced.
#[derive(Debug)]
pub struct Results {
    /// The plan it ran.
    pub plan: Plan,
    /// One per cell, in [`Plan::cells`] order.
    pub outcomes: Vec<Outcome>,
    /// How many of them were recorded by an earlier run and not fitted again.
    pub resumed: usize,
    /// Wall seconds of the whole run.
    pub wall_seconds: f64,
}

/// Runs every cell of `plan` on `problem` with `plan.threads` threads, ticking `bar` once per cell
/// and handing each scored fit to `record` as it completes. `keep_model` says which cells keep
/// their fitted model (for figures). Cells in `earlier` (fits of a previous run) are not fitted
/// again, unless their model is to be kept.
pub fn run(
    plan: &Plan,
    problem: &Problem,
    bar: &ProgressBar,
    keep_model: &(dyn Fn(&Cell) -> bool + Sync),
    earlier: Vec<Outcome>,
    record: &(dyn Fn(&Outcome) + Sync),
) -> Results {
    let started = Instant::now();
    let all = plan.cells();
    let mut reused: Vec<Option<Outcome>> = all
        .iter()
        .map(|cell| {
            earlier
                .iter()
                .find(|o| o.cell == *cell && !keep_model(cell))
                .cloned()
        })
        .collect();
    let resumed = reused.iter().flatten().count();
    let cells: Vec<Cell> = all
        .iter()
        .zip(&reused)
        .filter(|(_, r)| r.is_none())
        .map(|(c, _)| *c)
        .collect();
    // Largest training sets first, so the last cells to finish are cheap ones.
    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost(problem, &cells[i])));
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; cells.len()]);
    bar.set_length(cells.len() as u64);
    std::thread::scope(|scope| {
        for _ in 0..plan.threads.max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = order.get(k) else { break };
                    let cell = cells[index];
                    let mut outcome = run_cell(plan, problem, cell);
                    record(&outcome);
                    if !keep_model(&cell) {
                        outcome.model = None;
                    }
                    slots.lock().unwrap_or_else(|e| e.into_inner())[index] = Some(outcome);
                    bar.inc(1);
                }
            });
        }
    });
    let mut fresh = slots
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten();
    let outcomes = reused
        .iter_mut()
        .filter_map(|r| r.take().or_else(|| fresh.next()))
        .collect();
    bar.finish_and_clear();
    Results {
        plan: plan.clone(),
        outcomes,
        resumed,
        wall_seconds: started.elapsed().as_secs_f64(),
    }
}

/// Rows in the training set, cubed: the order of a fit's cost.
fn cost(problem: &Problem, cell: &Cell) -> usize {
    let n = cell.previous * problem.rows_per_task()
        + problem.pool.len() * cell.amount_pct as usize / 100;
    n * n * n
}

/// Fits one cell and scores it on the validation rows; a failed fit is an outcome with its error.
pub fn run_cell(plan: &Plan, problem: &Problem, cell: Cell) -> Outcome {
    let started = Instant::now();
    let result = fit_cell(plan, problem, cell);
    let fit_seconds = started.elapsed().as_secs_f64();
    let scored = result.and_then(|model| {
        let (inputs, outputs) = problem.new_task_rows(plan.direction, &problem.validation);
        let posterior = model.posterior_with(Parallelism::rayon(2, 700))?;
        let new_task = &model.data().task_names()[model.data().task_count() - 1];
        let new_task = posterior.task(new_task).expect("the model's own task");
        let prediction = posterior.predict(new_task, &inputs, PredictOptions::default())?;
        Ok((
            nll(&prediction, &outputs),
            rmse(&prediction, &outputs),
            model,
        ))
    });
    match scored {
        Ok((nll, rmse, model)) => Outcome {
            cell,
            nll,
            rmse,
            fit_seconds,
            error: None,
            model: Some(model),
        },
        Err(e) => Outcome {
            cell,
            nll: f64::NAN,
            rmse: f64::NAN,
            fit_seconds,
            error: Some(e.to_string()),
            model: None,
        },
    }
}

/// The fitted model of a cell. The fit seed depends on the repeat only, so the methods and the
/// numbers of previously seen tasks of one repeat start from the same stream.
fn fit_cell(plan: &Plan, problem: &Problem, cell: Cell) -> Result<FittedModel, GpError> {
    let new_rows = problem.training_rows(cell.amount_pct, cell.repeat);
    let seed = plan.seed.wrapping_add(cell.repeat as u64);
    let never = AtomicBool::new(false);
    let fixed = if cell.method == Method::FwdInv {
        let forward = problem.training_data(Direction::Forward, cell.previous, &new_rows)?;
        let mut spec = Method::FeaturesCv.spec(plan.restarts, seed, None);
        spec.options.max_iterations = plan.max_iterations;
        let model = fit(
            forward,
            &spec,
            Parallelism::rayon(2, 700),
            &mut |_| {},
            &never,
        )?
        .model;
        model.task_features()
    } else {
        None
    };
    let data = problem.training_data(plan.direction, cell.previous, &new_rows)?;
    let mut spec = cell.method.spec(plan.restarts, seed, fixed);
    spec.options.max_iterations = plan.max_iterations;
    Ok(fit(data, &spec, Parallelism::rayon(2, 700), &mut |_| {}, &never)?.model)
}
