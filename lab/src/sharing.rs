//! Task features shared by the six cables (`mtgp sharing`): the new load's error on its
//! validation rows, per cable, when every cable learns its own task features and when all six
//! share one set (docs/design.md §1.12), at 2, 4 and 8 of its rows and at 70 % of its pool.
//!
//! The data, the new task (430 g), its validation rows and its pool are those of the thesis's
//! protocol ([`crate::experiment::Problem`]); every cable is modelled from the chambers'
//! pressures. Both models are fitted once on all rows of the five previously seen loads
//! (marginal likelihood, 2-D features): `per-output` fits each cable alone, `shared` fits the six
//! together on the sum of their objectives (`mtgp_gp::fit_shared`). Each number of rows of each
//! draw adapts them to those rows of the new load: `per-output` each cable's model on its own,
//! `shared` the six at once, the new load's features fitted once
//! (`Posterior::adapt_shared`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::Context;
use mtgp_gp::{
    AdaptOptions, NewTask, Parallelism, Posterior, PredictOptions, TrainingData, fit, fit_shared,
    nll, rmse,
};

use crate::experiment::{Method, Problem};
use crate::sim::Preset;

/// The cables.
pub const CABLES: usize = 6;

/// Rows of the new load the models are adapted to (and, last, 70 % of its pool).
pub const ROWS: [usize; 3] = [2, 4, 8];

/// The share of the pool of the last column, percent.
pub const POOL_PCT: u32 = 70;

/// What `mtgp sharing` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Which data set.
    pub preset: Preset,
    /// Draws of the new load's rows.
    pub repeats: usize,
    /// Seed of the simulator, the split, the draws and the fits.
    pub seed: u64,
    /// Restarts of each fit on the previously seen loads.
    pub restarts: usize,
    /// L-BFGS iterations per restart.
    pub max_iterations: usize,
    /// Directory for `results.csv` and `results.md`.
    pub out: PathBuf,
}

/// How the cables' task features are learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sharing {
    /// Each cable its own.
    PerOutput,
    /// One set for all six.
    Shared,
}

impl Sharing {
    /// Both, in table order.
    pub const ALL: [Sharing; 2] = [Sharing::PerOutput, Sharing::Shared];

    /// Its name in the files.
    pub fn name(self) -> &'static str {
        match self {
            Sharing::PerOutput => "per-output",
            Sharing::Shared => "shared",
        }
    }
}

/// One cable's score of one adaptation.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// How the features were learned.
    pub sharing: Sharing,
    /// The draw.
    pub repeat: usize,
    /// Rows of the new load.
    pub rows: usize,
    /// The cable, 0-based.
    pub cable: usize,
    /// RMSE on the validation rows (m).
    pub rmse: f64,
    /// Mean negative log predictive density on the validation rows.
    pub nll: f64,
}

/// Runs the study and writes its files; returns every score.
pub fn run(settings: &Settings) -> anyhow::Result<Vec<Score>> {
    let started = Instant::now();
    let problem = Problem::new(settings.preset, settings.seed)?;
    let parallelism = Parallelism::rayon(2, 700);
    let never = AtomicBool::new(false);
    let mut spec = Method::FeaturesMll.spec(settings.restarts, settings.seed, None);
    spec.options.max_iterations = settings.max_iterations;
    let data: Vec<TrainingData> = (0..CABLES)
        .map(|c| previous_rows(&problem, c))
        .collect::<Result<_, _>>()?;
    let mut fit_seconds = [0.0; 2];
    let clock = Instant::now();
    let separate: Vec<Posterior> = data
        .iter()
        .map(|d| {
            let model = fit(d.clone(), &spec, parallelism, &mut |_| {}, &never)?.model;
            model.posterior_with(parallelism)
        })
        .collect::<Result<_, _>>()?;
    fit_seconds[0] = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let shared: Vec<Posterior> = fit_shared(
        data.iter().map(|d| (spec.clone(), d.clone())).collect(),
        parallelism,
        &mut |_| {},
        &never,
    )?
    .into_iter()
    .map(|f| f.model.posterior_with(parallelism))
    .collect::<Result<_, _>>()?;
    fit_seconds[1] = clock.elapsed().as_secs_f64();

    let validation: Vec<(Vec<f64>, Vec<f64>)> = (0..CABLES)
        .map(|c| problem.new_task_cable_rows(c, &problem.validation))
        .collect();
    let options = AdaptOptions::default();
    let mut scores = Vec::new();
    for repeat in 0..settings.repeats {
        let order = problem.training_rows(100, repeat);
        let amounts: Vec<Vec<usize>> = ROWS
            .iter()
            .map(|&k| order[..k.min(order.len())].to_vec())
            .chain([problem.training_rows(POOL_PCT, repeat)])
            .collect();
        for rows in &amounts {
            let tasks: Vec<NewTask> = (0..CABLES)
                .map(|c| {
                    let (inputs, outputs) = problem.new_task_cable_rows(c, rows);
                    NewTask {
                        name: new_task_name(),
                        attributes: Vec::new(),
                        inputs,
                        outputs,
                    }
                })
                .collect();
            let per_output: Vec<Posterior> = separate
                .iter()
                .zip(&tasks)
                .map(|(p, t)| Ok(p.adapt(t.clone(), options)?.posterior))
                .collect::<anyhow::Result<_>>()?;
            let together: Vec<Posterior> =
                Posterior::adapt_shared(shared.iter().zip(tasks).collect(), options)?
                    .into_iter()
                    .map(|a| a.posterior)
                    .collect();
            for (sharing, children) in [
                (Sharing::PerOutput, &per_output),
                (Sharing::Shared, &together),
            ] {
                for (cable, child) in children.iter().enumerate() {
                    let task = child.task(&new_task_name()).expect("the adapted task");
                    let (x, y) = &validation[cable];
                    let p = child.predict(task, x, PredictOptions::default())?;
                    scores.push(Score {
                        sharing,
                        repeat,
                        rows: rows.len(),
                        cable,
                        rmse: rmse(&p, y),
                        nll: nll(&p, y),
                    });
                }
            }
        }
    }
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    write_csv(&settings.out.join("results.csv"), &scores)?;
    write_table(
        &settings.out.join("results.md"),
        settings,
        &scores,
        fit_seconds,
        started.elapsed().as_secs_f64(),
    )?;
    Ok(scores)
}

/// All rows of the five previously seen loads, pressures to cable `cable`.
fn previous_rows(problem: &Problem, cable: usize) -> Result<TrainingData, mtgp_gp::GpError> {
    let previous = problem.new_index();
    let (mut inputs, mut tasks, mut outputs) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..previous {
        let (x, y) = problem.task_cable_rows(cable, t);
        inputs.extend(x);
        tasks.extend(std::iter::repeat_n(t, y.len()));
        outputs.extend(y);
    }
    TrainingData::new(
        inputs,
        problem.preset.chambers(),
        tasks,
        outputs,
        problem.task_names(previous)[..previous].to_vec(),
        Vec::new(),
    )
}

fn new_task_name() -> String {
    crate::collection::new_task_name()
}

fn write_csv(path: &std::path::Path, scores: &[Score]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(["sharing", "repeat", "rows", "cable", "rmse_m", "nll"])?;
    for s in scores {
        w.write_record([
            s.sharing.name().to_owned(),
            s.repeat.to_string(),
            s.rows.to_string(),
            format!("c{}", s.cable + 1),
            format!("{:.6e}", s.rmse),
            format!("{:.6}", s.nll),
        ])?;
    }
    w.flush()?;
    Ok(())
}

/// Mean and sample standard deviation.
fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

fn write_table(
    path: &std::path::Path,
    settings: &Settings,
    scores: &[Score],
    fit_seconds: [f64; 2],
    seconds: f64,
) -> anyhow::Result<()> {
    let mut amounts: Vec<usize> = scores.iter().map(|s| s.rows).collect();
    amounts.sort_unstable();
    amounts.dedup();
    let mut md = String::new();
    writeln!(
        md,
        "# The six cables with their own task features and with shared ones: `{}`\n",
        settings.preset.name()
    )?;
    writeln!(
        md,
        "R = {} draws of the new load's rows; fits of {} restarts × {} iterations on the five \
         previously seen loads ({:.1} s for the six per-output fits, {:.1} s for the shared fit); \
         {:.0} s in all. RMSE in mm and nLL on the new load's validation rows, mean ± sd over the \
         draws; the better mean of each pair in bold.\n",
        settings.repeats,
        settings.restarts,
        settings.max_iterations,
        fit_seconds[0],
        fit_seconds[1],
        seconds
    )?;
    for (metric, unit) in [("RMSE (mm)", 1e3), ("nLL", 1.0)] {
        writeln!(md, "## {metric}\n")?;
        let mut header = "| rows |".to_owned();
        let mut rule = "| --- |".to_owned();
        for c in 0..CABLES {
            write!(header, " c{} per-output | c{} shared |", c + 1, c + 1)?;
            rule.push_str(" --- | --- |");
        }
        writeln!(md, "{header}\n{rule}")?;
        for &rows in &amounts {
            let mut line = format!("| {rows} |");
            for cable in 0..CABLES {
                let stats: Vec<(f64, f64)> = Sharing::ALL
                    .iter()
                    .map(|&sharing| {
                        let values: Vec<f64> = scores
                            .iter()
                            .filter(|s| s.sharing == sharing && s.rows == rows && s.cable == cable)
                            .map(|s| if unit == 1.0 { s.nll } else { s.rmse * unit })
                            .collect();
                        mean_sd(&values)
                    })
                    .collect();
                let better = if stats[1].0 < stats[0].0 { 1 } else { 0 };
                for (i, (mean, sd)) in stats.iter().enumerate() {
                    if i == better {
                        write!(line, " **{mean:.3}** ± {sd:.3} |")?;
                    } else {
                        write!(line, " {mean:.3} ± {sd:.3} |")?;
                    }
                }
            }
            writeln!(md, "{line}")?;
        }
        writeln!(md)?;
    }
    std::fs::write(path, md).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cable_is_scored_both_ways_at_every_amount_and_the_files_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let settings = Settings {
            preset: Preset::Small,
            repeats: 2,
            seed: 1,
            restarts: 1,
            max_iterations: 10,
            out: dir.path().to_owned(),
        };
        let scores = run(&settings).unwrap();
        assert_eq!(scores.len(), 2 * 2 * (ROWS.len() + 1) * CABLES);
        assert!(
            scores
                .iter()
                .all(|s| s.rmse.is_finite() && s.nll.is_finite())
        );
        for sharing in Sharing::ALL {
            for cable in 0..CABLES {
                let rows: Vec<usize> = scores
                    .iter()
                    .filter(|s| s.sharing == sharing && s.cable == cable && s.repeat == 0)
                    .map(|s| s.rows)
                    .collect();
                assert_eq!(rows[..3], ROWS);
                assert!(rows[3] > 8);
            }
        }
        let table = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
        assert!(table.contains("c6 shared") && table.contains("## nLL"));
        let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
        assert_eq!(csv.lines().count(), scores.len() + 1);
    }
}
