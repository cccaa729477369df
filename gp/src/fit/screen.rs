//! Cheap multi-start (docs/design.md §1.6): most restarts exist only to find the right basin, so
//! each is first *screened* — optimized to a loose tolerance, on a stratified subset of each task's
//! rows when the part has more than [`SCREEN_ROWS`] — and only the [`POLISHED`] best are then
//! *polished*: optimized from where their screening ended, on all rows, to the tight tolerance.
//! With no more starts than that, each is optimized on all rows directly.
//!
//! A part whose rows hold a grid the marginal likelihood's structure pays for (docs/design.md
//! §1.10) is screened on all rows: the structure is cheaper than a dense subset.
//!
//! Screening on all rows is the start of the polishing run itself, so a polished optimum is the one
//! a full optimization from the same start reaches. On a subset it is a different objective whose
//! optimum lies near the full one (the same kernel seen through fewer rows); polishing then moves
//! from near the optimum to it.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

use super::Coordinates;
use super::restarts::{Restart, Tracker, best_first, maximize_restarts};
use crate::error::GpError;
use crate::folds;
use crate::kronecker::grid;
use crate::layout::Layout;
use crate::objective::{self, Evaluation, PathCounts, Workspace};
use crate::optimize::{Outcome, Settings, Tolerance};
use crate::parallelism::Parallelism;
use crate::spec::{ModelSpec, Objective};
use crate::training_data::TrainingData;

/// How many screened restarts are polished.
pub(crate) const POLISHED: usize = 2;
/// Parts with more rows than this are screened on a subset of about this many.
pub(crate) const SCREEN_ROWS: usize = 400;

/// The optimization runs a fit of `restarts` starts does per part (for progress totals).
pub(crate) fn runs(restarts: usize) -> usize {
    if restarts > POLISHED {
        restarts + POLISHED
    } else {
        restarts
    }
}

/// The objective of one part, in the coordinates the fit optimizes.
pub(crate) struct Problem<'a> {
    pub spec: &'a ModelSpec,
    pub layout: &'a Layout,
    /// The part's rows (normalized).
    pub data: &'a TrainingData,
    /// The fold of every row, under cross-validation.
    pub folds: Option<&'a [usize]>,
    pub parallelism: Parallelism,
    pub coordinates: Coordinates<'a>,
    /// Chooses the screening subset (and its folds).
    pub seed: u64,
}

/// What became of one start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// Screened and not among the best: not polished.
    Screened,
    /// Screened, then polished on all rows.
    Polished,
    /// Optimized on all rows from the start (too few starts to screen).
    Optimized,
}

impl Phase {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Phase::Screened => "screened",
            Phase::Polished => "polished",
            Phase::Optimized => "optimized",
        }
    }
}

/// A screening run.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScreenRun {
    /// The rows it ran on.
    pub rows: usize,
    /// What it found (in the fit's coordinates), or why it failed.
    pub result: Result<Outcome, GpError>,
}

/// One start's runs.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Run {
    /// The start, in the fit's coordinates.
    pub start: Vec<f64>,
    pub phase: Phase,
    /// The screening run, for a screened or polished start.
    pub screening: Option<ScreenRun>,
    /// The run on all rows, for a polished or optimized start (in the fit's coordinates).
    pub result: Option<Result<Outcome, GpError>>,
}

/// Screens every start and polishes the best, or optimizes every start when there are no more
/// than [`POLISHED`], with the evaluations on each path. Errors only with [`GpError::Cancelled`].
pub(crate) fn screen_and_polish(
    problem: &Problem<'_>,
    starts: &[Vec<f64>],
    bounds: &[(f64, f64)],
    max_iterations: usize,
    tracker: &mut Tracker<'_>,
) -> Result<(Vec<Run>, PathCounts), GpError> {
    let full = |tolerance| Settings {
        max_iterations,
        scale: problem.data.len() as f64,
        tolerance,
    };
    let mut workspace = Workspace::new(problem.parallelism);
    if starts.len() <= POLISHED {
        tracker.phase = "optimizing";
        let mut evaluate = evaluator(
            problem,
            problem.layout,
            problem.data,
            problem.folds,
            &mut workspace,
        );
        let optimized = maximize_restarts(
            &mut evaluate,
            starts,
            bounds,
            full(Tolerance::TIGHT),
            true,
            tracker,
        )?;
        let runs = optimized
            .into_iter()
            .map(|r| Run {
                start: r.start,
                phase: Phase::Optimized,
                screening: None,
                result: Some(r.result),
            })
            .collect();
        drop(evaluate);
        return Ok((runs, workspace.paths()));
    }

    tracker.phase = "screening";
    let screened = screen(
        problem,
        starts,
        bounds,
        max_iterations,
        &mut workspace,
        tracker,
    )?;
    tracker.phase = "polishing";
    let ranked = best_first(&screened.restarts);
    let chosen: Vec<usize> = ranked.into_iter().take(POLISHED).collect();
    let polish_starts: Vec<Vec<f64>> = chosen
        .iter()
        .map(|&i| {
            screened.restarts[i]
                .result
                .as_ref()
                .expect("ranked runs succeeded")
                .theta
                .clone()
        })
        .collect();
    let mut evaluate = evaluator(
        problem,
        problem.layout,
        problem.data,
        problem.folds,
        &mut workspace,
    );
    let polished = maximize_restarts(
        &mut evaluate,
        &polish_starts,
        bounds,
        full(Tolerance::TIGHT),
        true,
        tracker,
    )?;
    // Every polishing run was counted in the progress total, also those with nothing to polish.
    tracker.done += POLISHED - polished.len();
    let mut polished = polished.into_iter().map(|r| r.result);
    let mut result_of: Vec<Option<Result<Outcome, GpError>>> = vec![None; starts.len()];
    for &i in &chosen {
        result_of[i] = polished.next();
    }
    drop(evaluate);
    let paths = workspace.paths() + screened.paths;
    let runs = screened
        .restarts
        .into_iter()
        .zip(result_of)
        .map(|(r, result)| Run {
            start: r.start,
            phase: if result.is_some() {
                Phase::Polished
            } else {
                Phase::Screened
            },
            screening: Some(ScreenRun {
                rows: screened.rows,
                result: r.result,
            }),
            result,
        })
        .collect();
    Ok((runs, paths))
}

/// The screening runs, with the number of rows they saw and (for a subset) the evaluations on
/// each path.
struct Screened {
    rows: usize,
    restarts: Vec<Restart>,
    paths: PathCounts,
}

fn screen(
    problem: &Problem<'_>,
    starts: &[Vec<f64>],
    bounds: &[(f64, f64)],
    max_iterations: usize,
    full_workspace: &mut Workspace,
    tracker: &mut Tracker<'_>,
) -> Result<Screened, GpError> {
    let loose = |rows: usize| Settings {
        max_iterations,
        scale: rows as f64,
        tolerance: Tolerance::LOOSE,
    };
    if let Some((data, layout)) = subset(problem)? {
        let folds = match problem.spec.objective {
            Objective::CrossValidation { folds: j } => Some(folds::assign(
                data.tasks(),
                data.task_count(),
                j,
                problem.seed,
            )),
            Objective::MarginalLikelihood => None,
        };
        let mut workspace = Workspace::new(problem.parallelism);
        let mut evaluate = evaluator(problem, &layout, &data, folds.as_deref(), &mut workspace);
        let restarts = maximize_restarts(
            &mut evaluate,
            starts,
            bounds,
            loose(data.len()),
            false,
            tracker,
        )?;
        drop(evaluate);
        return Ok(Screened {
            rows: data.len(),
            restarts,
            paths: workspace.paths(),
        });
    }
    let rows = problem.data.len();
    let mut evaluate = evaluator(
        problem,
        problem.layout,
        problem.data,
        problem.folds,
        full_workspace,
    );
    let restarts = maximize_restarts(&mut evaluate, starts, bounds, loose(rows), true, tracker)?;
    Ok(Screened {
        rows,
        restarts,
        paths: PathCounts::default(),
    })
}

/// The objective on `data` as a function of the fit's coordinates.
fn evaluator<'a>(
    problem: &'a Problem<'a>,
    layout: &'a Layout,
    data: &'a TrainingData,
    folds: Option<&'a [usize]>,
    workspace: &'a mut Workspace,
) -> impl FnMut(&[f64]) -> Result<Evaluation, GpError> + 'a {
    move |omega: &[f64]| {
        let theta = problem.coordinates.expand(omega);
        let mut e =
            objective::evaluate_in(workspace, problem.spec, layout, data, folds, &theta, true)?;
        e.gradient = problem
            .coordinates
            .gradient(omega, std::mem::take(&mut e.gradient));
        Ok(e)
    }
}

/// The screening subset and its layout: about [`SCREEN_ROWS`] rows, each task's share in
/// proportion to its rows (at least one), drawn by the seed and kept in their order. None when the
/// part is small enough to screen on all rows, or when the subset would change the layout (a task
/// with too few rows for its own noise, say), so that the same coordinates would mean something
/// else.
fn subset(problem: &Problem<'_>) -> Result<Option<(TrainingData, Layout)>, GpError> {
    let data = problem.data;
    let n = data.len();
    // A grid's structure evaluates all rows for less than a subset would cost densely.
    if n <= SCREEN_ROWS
        || (problem.spec.objective == Objective::MarginalLikelihood
            && grid::find(data).is_some_and(|g| g.pays(problem.layout.kernel)))
    {
        return Ok(None);
    }
    let mut by_task: Vec<Vec<usize>> = vec![Vec::new(); data.task_count()];
    for (i, &t) in data.tasks().iter().enumerate() {
        by_task[t].push(i);
    }
    let mut rng = StdRng::seed_from_u64(problem.seed ^ 0x5C2E_E11E_D000_0001);
    let mut keep = Vec::with_capacity(SCREEN_ROWS + by_task.len());
    for rows in &mut by_task {
        if rows.is_empty() {
            continue;
        }
        let share = (rows.len() * SCREEN_ROWS).div_ceil(n).clamp(1, rows.len());
        rows.shuffle(&mut rng);
        keep.extend_from_slice(&rows[..share]);
    }
    keep.sort_unstable();
    let dim = data.dim();
    let mut inputs = Vec::with_capacity(keep.len() * dim);
    for &i in &keep {
        inputs.extend_from_slice(data.input(i));
    }
    let sub = TrainingData::new(
        inputs,
        dim,
        keep.iter().map(|&i| data.tasks()[i]).collect(),
        keep.iter().map(|&i| data.outputs()[i]).collect(),
        data.task_names().to_vec(),
        data.task_attributes().to_vec(),
    )?;
    let layout = Layout::new(problem.spec, &sub)?;
    let same = layout.entries.len() == problem.layout.entries.len()
        && layout
            .entries
            .iter()
            .zip(&problem.layout.entries)
            .all(|(a, b)| a.role == b.role && a.free == b.free && a.bounds == b.bounds);
    Ok(same.then_some((sub, layout)))
}
