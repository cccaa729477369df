//! Fig. 3.8: validation error against the number of previously seen tasks.

use mtgp_plot::{
    ErrorLinesFigure, ErrorLinesPlot, ErrorSeries, PlotError, PlotSize, error_lines_figure_svg,
};

use crate::experiment::Results;
use crate::experiment::protocol::{Direction, Method};
use crate::experiment::report::{nll_of, rmse_of};

/// nLL per row in nats: an axis at least 20 nats tall from the best mean shows every ordinary
/// difference while an overconfident draw's mean in the thousands is clipped; RMSE stays whole,
/// as in the thesis.
const NLL_AXIS_SPAN: f64 = 20.0;

/// Fig. 3.8: mean validation nLL and RMSE against the number of previously seen tasks, one line
/// per amount. `None` when no cell of the method has a score.
pub(super) fn errors_figure(
    results: &Results,
    method: Method,
) -> Option<Result<String, PlotError>> {
    let plan = &results.plan;
    let unit = match plan.direction {
        Direction::Forward => "m",
        Direction::Inverse => "bar",
    };
    let panel = |is_nll: bool| {
        let series: Vec<ErrorSeries> = plan
            .amounts_pct
            .iter()
            .map(|&amount| {
                let (x, y) = plan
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
                    .unzip();
                ErrorSeries {
                    name: format!("{amount} %"),
                    x,
                    y,
                }
            })
            .filter(|s| !s.x.is_empty())
            .collect();
        let metric = if is_nll {
            "validation nLL".to_string()
        } else {
            format!("validation RMSE ({unit})")
        };
        ErrorLinesPlot {
            title: metric.clone(),
            x_label: "previously seen tasks".to_string(),
            y_label: metric,
            series,
            clip_span: is_nll.then_some(NLL_AXIS_SPAN),
            size: PlotSize {
                width: 550,
                height: 440,
            },
        }
    };
    let panels = vec![panel(true), panel(false)];
    if panels.iter().any(|p| p.series.is_empty()) {
        return None;
    }
    Some(error_lines_figure_svg(&ErrorLinesFigure {
        title: format!("{}: validation error of the new task", method.name()),
        panels,
        columns: 2,
    }))
}
