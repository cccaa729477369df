//! SVG figures in the spirit of the thesis's Fig. 3.8 (error vs previously seen tasks, one line
//! per amount), Fig. 3.9 (the new task's posterior with the smallest amount, one panel per number
//! of previously seen tasks) and Fig. 3.4 (learned task features, labelled by load).

use std::path::Path;

use anyhow::{Context, anyhow};
use mtgp_gp::{FittedModel, PredictOptions};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::protocol::{Direction, Method};
use super::report::{nll_of, rmse_of};
use super::{Cell, Plan, Problem, Results};

/// The MTGP method whose posterior and features are drawn.
fn featured(direction: Direction) -> Method {
    match direction {
        Direction::Forward => Method::FeaturesCv,
        Direction::Inverse => Method::InvInv,
    }
}

/// The amount of the task-features figure: 20 % as in the thesis's Fig. 3.4, if it ran.
fn features_amount(plan: &Plan) -> Option<u32> {
    plan.amounts_pct
        .iter()
        .copied()
        .find(|&a| a == 20)
        .or_else(|| plan.amounts_pct.first().copied())
}

/// Which cells keep their fitted model: repeat 0 of the featured method at the smallest amount
/// (Fig. 3.9) and at the features amount with the most previously seen tasks (Fig. 3.4).
pub fn keep_for(plan: &Plan) -> impl Fn(&Cell) -> bool + Sync + use<> {
    let method = featured(plan.direction);
    let smallest = plan.amounts_pct.iter().copied().min();
    let features = features_amount(plan);
    let most = plan.previous.iter().copied().max();
    move |cell: &Cell| {
        cell.method == method
            && cell.repeat == 0
            && (Some(cell.amount_pct) == smallest
                || (Some(cell.amount_pct) == features && Some(cell.previous) == most))
    }
}

/// Writes every figure the results allow into `dir`; returns the file names.
pub fn write_all(results: &Results, problem: &Problem, dir: &Path) -> anyhow::Result<Vec<String>> {
    let plan = &results.plan;
    let mut written = Vec::new();
    for &method in &plan.methods {
        if !method.uses_previous_tasks() {
            continue;
        }
        let name = format!("fig-3.8-{}.svg", method.name());
        errors_figure(results, method, &dir.join(&name))
            .with_context(|| format!("drawing {name}"))?;
        written.push(name);
    }
    if problem.dim(plan.direction) == 1 {
        let name = format!("fig-3.1-data-{}.svg", plan.direction.name());
        data_figure(problem, plan.direction, &dir.join(&name))
            .with_context(|| format!("drawing {name}"))?;
        written.push(name);
        let name = format!("fig-3.9-{}.svg", featured(plan.direction).name());
        if posterior_figure(results, problem, &dir.join(&name))
            .with_context(|| format!("drawing {name}"))?
        {
            written.push(name);
        }
    }
    let name = format!("fig-3.4-{}.svg", featured(plan.direction).name());
    if features_figure(results, &dir.join(&name)).with_context(|| format!("drawing {name}"))? {
        written.push(name);
    }
    Ok(written)
}

fn plot_error<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e:?}")
}

/// `lo..hi` widened by 5 % (or by 1 when flat) so lines do not sit on the frame.
fn padded(values: impl IntoIterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    (lo - pad)..(hi + pad)
}

/// Fig. 3.1 / 3.12: the measured rows of every task, coloured by load.
fn data_figure(problem: &Problem, direction: Direction, path: &Path) -> anyhow::Result<()> {
    let mut tasks: Vec<(u32, Vec<(f64, f64)>)> = (0..problem.loads().len())
        .map(|t| {
            let (x, y) = problem.task_rows(direction, t);
            (problem.loads()[t], curve(&x, &y))
        })
        .collect();
    tasks.sort_by_key(|(load, _)| *load);
    let x_range = padded(tasks.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)));
    let y_range = padded(tasks.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
    let (x_desc, y_desc) = match direction {
        Direction::Forward => ("p1 (bar)", "c4 (m)"),
        Direction::Inverse => ("c4 (m)", "p1 (bar)"),
    };
    let root = SVGBackend::new(path, (640, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "simulated data, {} preset ({})",
                problem.preset.name(),
                direction.name()
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(plot_error)?;
    for (k, (load, points)) in tasks.into_iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(1)))
            .map_err(plot_error)?
            .label(format!("{load} g"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 2, color.filled())))
            .map_err(plot_error)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)?;
    root.present().map_err(plot_error)?;
    Ok(())
}

/// Fig. 3.8: mean validation nLL and RMSE against the number of previously seen tasks.
fn errors_figure(results: &Results, method: Method, path: &Path) -> anyhow::Result<()> {
    let plan = &results.plan;
    let root = SVGBackend::new(path, (1100, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let panels = root.split_evenly((1, 2));
    let unit = match plan.direction {
        Direction::Forward => "m",
        Direction::Inverse => "bar",
    };
    for (area, is_nll) in panels.iter().zip([true, false]) {
        let series: Vec<(u32, Vec<(f64, f64)>)> = plan
            .amounts_pct
            .iter()
            .map(|&amount| {
                let points = plan
                    .previous
                    .iter()
                    .map(|&p| {
                        let stat = if is_nll {
                            nll_of(results, method, amount, p)
                        } else {
                            rmse_of(results, method, amount, p)
                        };
                        (p as f64, stat.mean)
                    })
                    .filter(|(_, y)| y.is_finite())
                    .collect();
                (amount, points)
            })
            .collect();
        let y_range = padded(series.iter().flat_map(|(_, s)| s.iter().map(|p| p.1)));
        let metric = if is_nll {
            "validation nLL".to_string()
        } else {
            format!("validation RMSE ({unit})")
        };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{}: {metric}", method.name()), ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(75)
            .build_cartesian_2d(-0.2f64..5.2f64, y_range)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("previously seen tasks")
            .y_desc(metric)
            .x_labels(6)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw()
            .map_err(plot_error)?;
        for (k, (amount, points)) in series.into_iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                .map_err(plot_error)?
                .label(format!("{amount} %"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(plot_error)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)?;
    Ok(())
}

/// The kept model of `method` at `amount`, `previous`, repeat 0.
fn kept_model(
    results: &Results,
    method: Method,
    amount: u32,
    previous: usize,
) -> Option<&FittedModel> {
    results
        .outcomes
        .iter()
        .find(|o| {
            o.cell.method == method
                && o.cell.amount_pct == amount
                && o.cell.previous == previous
                && o.cell.repeat == 0
        })
        .and_then(|o| o.model.as_ref())
}

/// Sorted `(x, y)` pairs of a 1-D encoded table.
fn curve(inputs: &[f64], outputs: &[f64]) -> Vec<(f64, f64)> {
    let mut points: Vec<(f64, f64)> = inputs
        .iter()
        .copied()
        .zip(outputs.iter().copied())
        .collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points
}

/// Fig. 3.9: mean ± 2σ (noisy predictive) for the new task with the smallest amount, one panel
/// per number of previously seen tasks; true curve dashed, previously seen tasks' true curves
/// dotted, training points marked. False when no model was kept.
fn posterior_figure(results: &Results, problem: &Problem, path: &Path) -> anyhow::Result<bool> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let Some(amount) = plan.amounts_pct.iter().copied().min() else {
        return Ok(false);
    };
    let panels: Vec<(usize, &FittedModel)> = plan
        .previous
        .iter()
        .filter_map(|&p| kept_model(results, method, amount, p).map(|m| (p, m)))
        .collect();
    if panels.is_empty() {
        return Ok(false);
    }
    let direction = plan.direction;
    let new_index = problem.new_index();
    let (truth_x, truth_y) = problem.true_rows(direction, new_index);
    let truth = curve(&truth_x, &truth_y);
    let all_truths: Vec<Vec<(f64, f64)>> = (0..=new_index)
        .map(|t| {
            let (x, y) = problem.true_rows(direction, t);
            curve(&x, &y)
        })
        .collect();
    let x_range = padded(all_truths.iter().flatten().map(|p| p.0));
    let y_range = padded(all_truths.iter().flatten().map(|p| p.1));
    let grid: Vec<f64> = (0..=120)
        .map(|i| x_range.start + (x_range.end - x_range.start) * f64::from(i) / 120.0)
        .collect();
    let (x_desc, y_desc) = match direction {
        Direction::Forward => ("p1 (bar)", "c4 (m)"),
        Direction::Inverse => ("c4 (m)", "p1 (bar)"),
    };
    let columns = panels.len().min(3);
    let rows = panels.len().div_ceil(columns);
    let root = SVGBackend::new(path, (420 * columns as u32, 360 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let areas = root.split_evenly((rows, columns));
    for ((previous, model), area) in panels.into_iter().zip(areas.iter()) {
        let task = model.data().task_count() - 1;
        let prediction = model
            .posterior()
            .and_then(|p| p.predict(task, &grid, PredictOptions::default()))
            .map_err(|e| anyhow!("predicting the new task: {e}"))?;
        let sd2: Vec<f64> = prediction
            .noisy_variance
            .iter()
            .map(|v| 2.0 * v.sqrt())
            .collect();
        let mut band: Vec<(f64, f64)> = grid
            .iter()
            .zip(&prediction.mean)
            .zip(&sd2)
            .map(|((&x, &m), &s)| (x, m + s))
            .collect();
        band.extend(
            grid.iter()
                .zip(&prediction.mean)
                .zip(&sd2)
                .rev()
                .map(|((&x, &m), &s)| (x, m - s)),
        );
        let training: Vec<(f64, f64)> = (0..model.data().len())
            .filter(|&i| model.data().tasks()[i] == task)
            .map(|i| (model.data().input(i)[0], model.data().outputs()[i]))
            .collect();
        panel(
            area,
            &format!("{previous} previously seen, {amount} % of 430g"),
            (x_range.clone(), y_range.clone(), x_desc, y_desc),
            &band,
            grid.iter()
                .copied()
                .zip(prediction.mean.iter().copied())
                .collect(),
            &truth,
            &all_truths[..previous],
            &training,
        )?;
    }
    root.present().map_err(plot_error)?;
    Ok(true)
}

type Axes<'a> = (std::ops::Range<f64>, std::ops::Range<f64>, &'a str, &'a str);

#[allow(clippy::too_many_arguments)]
fn panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    title: &str,
    (x_range, y_range, x_desc, y_desc): Axes<'_>,
    band: &[(f64, f64)],
    mean: Vec<(f64, f64)>,
    truth: &[(f64, f64)],
    others: &[Vec<(f64, f64)>],
    training: &[(f64, f64)],
) -> anyhow::Result<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range.clone())
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(plot_error)?;
    // The band may leave the frame where the posterior is wide; clip it to the axes.
    let clip = |(x, y): (f64, f64)| (x, y.clamp(y_range.start, y_range.end));
    chart
        .draw_series(std::iter::once(Polygon::new(
            band.iter().copied().map(clip).collect::<Vec<_>>(),
            BLUE.mix(0.2).filled(),
        )))
        .map_err(plot_error)?;
    for other in others {
        chart
            .draw_series(DottedLineSeries::new(other.clone(), 2, 4, |c| {
                Circle::new(c, 1, BLACK.mix(0.5).filled())
            }))
            .map_err(plot_error)?;
    }
    chart
        .draw_series(DashedLineSeries::new(
            truth.to_vec(),
            6,
            4,
            BLACK.stroke_width(2),
        ))
        .map_err(plot_error)?;
    chart
        .draw_series(LineSeries::new(mean, BLUE.stroke_width(2)))
        .map_err(plot_error)?;
    chart
        .draw_series(
            training
                .iter()
                .map(|&p| Cross::new(p, 5, RED.stroke_width(2))),
        )
        .map_err(plot_error)?;
    Ok(())
}

/// Fig. 3.4: the learned 2-D task features, labelled by load. False when no model was kept.
fn features_figure(results: &Results, path: &Path) -> anyhow::Result<bool> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let (Some(amount), Some(previous)) = (features_amount(plan), plan.previous.iter().max()) else {
        return Ok(false);
    };
    let Some(model) = kept_model(results, method, amount, *previous) else {
        return Ok(false);
    };
    let Some(features) = model.task_features() else {
        return Ok(false);
    };
    let names = model.data().task_names();
    let coordinate = |f: &Vec<f64>, k: usize| f.get(k).copied().unwrap_or(0.0);
    let x_range = padded(features.iter().map(|f| coordinate(f, 0)));
    let y_range = padded(features.iter().map(|f| coordinate(f, 1)));
    let root = SVGBackend::new(path, (560, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: task features ({previous} previously seen, {amount} %)",
                method.name()
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x_range, y_range)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("feature 1")
        .y_desc("feature 2")
        .draw()
        .map_err(plot_error)?;
    for (f, name) in features.iter().zip(names) {
        let at = (coordinate(f, 0), coordinate(f, 1));
        chart
            .draw_series([EmptyElement::at(at)
                + Circle::new((0, 0), 4, BLUE.filled())
                + Text::new(name.clone(), (6, -14), ("sans-serif", 14))])
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)?;
    Ok(true)
}
