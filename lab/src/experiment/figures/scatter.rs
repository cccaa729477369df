//! Fig. 3.1 (the data, coloured by load) and Fig. 3.4 (learned task features).

use mtgp_plot::{
    FeaturesPlot, PlotError, PlotSize, ScatterPlot, ScatterSeries, TaskFeatures, features_svg,
    scatter_svg,
};

use super::{curve, featured, features_amount, kept_model, palette_index};
use crate::experiment::protocol::Direction;
use crate::experiment::{Problem, Results};

/// Fig. 3.1 / 3.12: the measured rows of every task, coloured by load, in order of load.
pub(super) fn data_figure(problem: &Problem, direction: Direction) -> Result<String, PlotError> {
    let mut tasks: Vec<usize> = (0..problem.loads().len()).collect();
    tasks.sort_by_key(|&t| problem.loads()[t]);
    let series = tasks
        .into_iter()
        .map(|t| {
            let (x, y) = problem.task_rows(direction, t);
            let (x, y) = curve(&x, &y).into_iter().unzip();
            ScatterSeries {
                name: format!("{} g", problem.loads()[t]),
                x,
                y,
                joined: true,
                palette_index: Some(palette_index(problem, t)),
            }
        })
        .collect();
    let (x_label, y_label) = match direction {
        Direction::Forward => ("p1 (bar)", "c4 (m)"),
        Direction::Inverse => ("c4 (m)", "p1 (bar)"),
    };
    scatter_svg(&ScatterPlot {
        title: format!(
            "simulated data, {} preset ({})",
            problem.preset.name(),
            direction.name()
        ),
        x_label: x_label.to_string(),
        y_label: y_label.to_string(),
        series,
        size: PlotSize {
            width: 640,
            height: 480,
        },
    })
}

/// Fig. 3.4: the learned task features, labelled by load. `None` when no model was kept or it
/// learns no features.
pub(super) fn features_figure(results: &Results) -> Option<Result<String, PlotError>> {
    let plan = &results.plan;
    let method = featured(plan.direction);
    let amount = features_amount(plan)?;
    let previous = *plan.previous.iter().max()?;
    let model = kept_model(results, method, amount, previous)?;
    let features = model.task_features()?;
    let tasks = TaskFeatures::of_tasks(model.data().task_names(), features);
    Some(features_svg(&FeaturesPlot {
        title: format!(
            "{}: task features ({previous} previously seen, {amount} %)",
            method.name()
        ),
        tasks,
        size: PlotSize {
            width: 560,
            height: 500,
        },
    }))
}
