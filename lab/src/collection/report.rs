//! The study's files: every score (`results.csv`), mean ± SD per strategy and number of rows
//! (`results.md`), and the means as lines (`collection.svg`).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use mtgp_plot::{ErrorLinesFigure, ErrorLinesPlot, ErrorSeries, PlotSize, error_lines_figure_svg};

use super::{FIRST_ROWS, Score, Settings, Strategy};

/// `strategy,repeat,rows,rmse_m,nll`, one line per score.
pub(super) fn write_csv(path: &Path, scores: &[Score]) -> anyhow::Result<()> {
    let mut out = String::from("strategy,repeat,rows,rmse_m,nll\n");
    for s in scores {
        let _ = writeln!(
            out,
            "{},{},{},{:e},{:e}",
            s.strategy.name(),
            s.repeat,
            s.rows,
            s.rmse,
            s.nll
        );
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// One number of a score.
type Metric = fn(&Score) -> f64;

/// Mean and SD (`n − 1`; 0 for one value) of `values`.
fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// The scores of `strategy` with `rows` rows, by `metric`.
fn values(scores: &[Score], strategy: Strategy, rows: usize, metric: Metric) -> Vec<f64> {
    scores
        .iter()
        .filter(|s| s.strategy == strategy && s.rows == rows)
        .map(metric)
        .collect()
}

fn max_rows(scores: &[Score]) -> usize {
    scores.iter().map(|s| s.rows).max().unwrap_or(FIRST_ROWS)
}

/// Two tables (RMSE in mm, nLL), a row per number of rows, a column per strategy.
pub fn write_table(
    path: &Path,
    settings: &Settings,
    scores: &[Score],
    seconds: f64,
) -> anyhow::Result<()> {
    let mut out = format!(
        "# Which rows of the new load to measure: `{}`, {} previously seen tasks\n\n{} draws, seed \
         {}, the fit on the previously seen tasks {} restarts × {} iterations; {:.0} s.\n",
        settings.preset.name(),
        settings.previous,
        settings.repeats,
        settings.seed,
        settings.restarts,
        settings.max_iterations,
        seconds
    );
    let metrics: [(&str, Metric); 2] = [
        ("validation RMSE (mm), mean ± SD", |s| 1000.0 * s.rmse),
        ("validation nLL, mean ± SD", |s| s.nll),
    ];
    for (title, metric) in metrics {
        let _ = write!(out, "\n## {title}\n\n| rows |");
        for s in Strategy::ALL {
            let _ = write!(out, " {} |", s.name());
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(Strategy::ALL.len()));
        out.push('\n');
        for rows in FIRST_ROWS..=max_rows(scores) {
            let _ = write!(out, "| {rows} |");
            for s in Strategy::ALL {
                let (mean, sd) = mean_sd(&values(scores, s, rows, metric));
                let _ = write!(out, " {mean:.3} ± {sd:.3} |");
            }
            out.push('\n');
        }
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// The mean RMSE (mm) and nLL against the number of rows, one line per strategy.
pub fn write_figure(path: &Path, settings: &Settings, scores: &[Score]) -> anyhow::Result<()> {
    let rows: Vec<usize> = (FIRST_ROWS..=max_rows(scores)).collect();
    let panel = |y_label: &str, metric: Metric, clip: Option<f64>| ErrorLinesPlot {
        title: y_label.to_string(),
        x_label: "rows of the new load".to_string(),
        y_label: y_label.to_string(),
        series: Strategy::ALL
            .iter()
            .map(|&s| ErrorSeries {
                name: s.name().to_string(),
                x: rows.iter().map(|&r| r as f64).collect(),
                y: rows
                    .iter()
                    .map(|&r| mean_sd(&values(scores, s, r, metric)).0)
                    .collect(),
            })
            .collect(),
        clip_span: clip,
        size: PlotSize::default(),
    };
    let figure = ErrorLinesFigure {
        title: format!(
            "{}, {} previously seen tasks: the new load's validation error against its rows",
            settings.preset.name(),
            settings.previous
        ),
        panels: vec![
            panel("RMSE (mm)", |s| 1000.0 * s.rmse, None),
            panel("nLL", |s| s.nll, Some(10.0)),
        ],
        columns: 2,
    };
    let svg = error_lines_figure_svg(&figure)?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}
