//! `results.csv` (one row per fit) and `results.md` (mean ± SD tables per method and metric).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use super::protocol::{Direction, Method, Problem};
use super::runner::{Outcome, Results};

/// Mean and sample standard deviation of the finite values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSd {
    /// Mean (NaN without values).
    pub mean: f64,
    /// Sample SD (0 for one value, NaN without values).
    pub sd: f64,
    /// How many finite values.
    pub count: usize,
}

impl MeanSd {
    /// Of `values`, ignoring NaN (failed fits).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                sd: f64::NAN,
                count: 0,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, sd, count: n }
    }
}

/// The outcomes of one (method, amount, previous) cell over its repeats.
pub fn outcomes_of(
    results: &Results,
    method: Method,
    amount_pct: u32,
    previous: usize,
) -> impl Iterator<Item = &Outcome> {
    results.outcomes.iter().filter(move |o| {
        o.cell.method == method && o.cell.amount_pct == amount_pct && o.cell.previous == previous
    })
}

/// Mean ± SD of validation nLL over the repeats of a cell.
pub fn nll_of(results: &Results, method: Method, amount_pct: u32, previous: usize) -> MeanSd {
    MeanSd::of(outcomes_of(results, method, amount_pct, previous).map(|o| o.nll))
}

/// Mean ± SD of validation RMSE over the repeats of a cell.
pub fn rmse_of(results: &Results, method: Method, amount_pct: u32, previous: usize) -> MeanSd {
    MeanSd::of(outcomes_of(results, method, amount_pct, previous).map(|o| o.rmse))
}

/// Writes `results.md` into `dir` (`results.csv` is the run's journal, see `journal`).
pub fn write_all(results: &Results, problem: &Problem, dir: &Path) -> anyhow::Result<()> {
    let md_path = dir.join("results.md");
    std::fs::write(&md_path, markdown(results, problem))
        .with_context(|| format!("writing {}", md_path.display()))?;
    Ok(())
}

/// The RMSE unit shown in the tables and its factor from SI.
fn rmse_unit(direction: Direction) -> (&'static str, f64) {
    match direction {
        Direction::Forward => ("mm", 1000.0),
        Direction::Inverse => ("mbar", 1000.0),
    }
}

/// `results.md`: the setting, one table per method and metric (rows = amount, columns = number
/// of previously seen tasks), fit seconds per method, and failures.
pub fn markdown(results: &Results, problem: &Problem) -> String {
    let plan = &results.plan;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Experiment: preset `{}`, direction `{}`\n",
        plan.preset.name(),
        plan.direction.name()
    );
    let made = results.outcomes.len() - results.resumed;
    let fits = if results.resumed == 0 {
        format!("{made} fits in {:.0} s wall time", results.wall_seconds)
    } else {
        format!(
            "{} fits, {made} of them in this run's {:.0} s wall time (the others recorded by an earlier run)",
            results.outcomes.len(),
            results.wall_seconds
        )
    };
    let _ = writeln!(
        md,
        "R = {} draws per cell, seed {}, {} restarts × at most {} L-BFGS iterations per fit, {} threads; {fits}.\n",
        plan.repeats, plan.seed, plan.restarts, plan.max_iterations, plan.threads,
    );
    let amounts: Vec<String> = plan
        .amounts_pct
        .iter()
        .map(|&a| format!("{a} % = {}", problem.training_rows(a, 0).len()))
        .collect();
    let _ = writeln!(
        md,
        "New task 430g: {} validation rows, {} others; training rows per amount: {}.\n",
        problem.validation.len(),
        problem.pool.len(),
        amounts.join(", ")
    );
    let (unit, factor) = rmse_unit(plan.direction);
    let _ = writeln!(
        md,
        "nLL: mean negative log predictive density per validation row, in the output's SI unit \
         ({}); RMSE in {unit}. Cells show mean ± SD over the draws; `independent` is fitted on the \
         new task alone and so appears under 0 previously seen tasks only.\n",
        match plan.direction {
            Direction::Forward => "m",
            Direction::Inverse => "bar",
        }
    );
    for &method in &plan.methods {
        for (metric, scale) in [("nLL", 1.0), ("RMSE", factor)] {
            let _ = writeln!(md, "## {} — validation {metric}\n", method.name());
            let header: Vec<String> = plan.previous.iter().map(|p| p.to_string()).collect();
            let _ = writeln!(md, "| amount \\ previously seen | {} |", header.join(" | "));
            let _ = writeln!(md, "|---|{}", "---|".repeat(plan.previous.len()));
            for &amount in &plan.amounts_pct {
                let cells: Vec<String> = plan
                    .previous
                    .iter()
                    .map(|&p| {
                        let stat = if metric == "nLL" {
                            nll_of(results, method, amount, p)
                        } else {
                            rmse_of(results, method, amount, p)
                        };
                        format_stat(stat, scale)
                    })
                    .collect();
                let _ = writeln!(md, "| {amount} % | {} |", cells.join(" | "));
            }
            md.push('\n');
        }
    }
    let _ = writeln!(md, "## Fit seconds per method\n");
    let _ = writeln!(md, "| method | fits | failed | mean s | SD s | max s |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for &method in &plan.methods {
        let of: Vec<&Outcome> = results
            .outcomes
            .iter()
            .filter(|o| o.cell.method == method)
            .collect();
        let seconds = MeanSd::of(of.iter().map(|o| o.fit_seconds));
        let max = of.iter().map(|o| o.fit_seconds).fold(0.0, f64::max);
        let failed = of.iter().filter(|o| o.error.is_some()).count();
        let _ = writeln!(
            md,
            "| {} | {} | {failed} | {:.2} | {:.2} | {max:.2} |",
            method.name(),
            of.len(),
            seconds.mean,
            seconds.sd
        );
    }
    let failures: Vec<&Outcome> = results
        .outcomes
        .iter()
        .filter(|o| o.error.is_some())
        .collect();
    if !failures.is_empty() {
        let _ = writeln!(md, "\n## Failed fits\n");
        for o in failures.iter().take(20) {
            let _ = writeln!(
                md,
                "- {} {} % prev {} repeat {}: {}",
                o.cell.method.name(),
                o.cell.amount_pct,
                o.cell.previous,
                o.cell.repeat,
                o.error.as_deref().unwrap_or("")
            );
        }
    }
    md
}

fn format_stat(stat: MeanSd, scale: f64) -> String {
    if stat.count == 0 {
        "–".into()
    } else {
        format!("{:.3} ± {:.3}", stat.mean * scale, stat.sd * scale)
    }
}
