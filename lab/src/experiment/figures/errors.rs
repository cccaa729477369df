//! Fig. 3.8: validation error against the number of previously seen tasks.

use std::path::Path;

use plotters::prelude::*;

use super::plot_error;
use super::{clipped, padded};
use crate::experiment::Results;
use crate::experiment::protocol::{Direction, Method};
use crate::experiment::report::{nll_of, rmse_of};

/// (previously seen tasks, mean) pairs of one amount.
type Points = Vec<(f64, f64)>;

/// Fig. 3.8: mean validation nLL and RMSE against the number of previously seen tasks.
pub(super) fn errors_figure(results: &Results, method: Method, path: &Path) -> anyhow::Result<()> {
    let plan = &results.plan;
    let root = SVGBackend::new(path, (1100, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let panels = root.split_evenly((1, 2));
    let unit = match plan.direction {
        Direction::Forward => "m",
        Direction::Inverse => "bar",
    };
    for (area, is_nll) in panels.iter().zip([true, false]) {
        let series: Vec<(u32, Points)> = plan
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
        // nLL per row in nats: an axis 20 nats tall from the best mean shows every ordinary
        // difference; RMSE stays whole, as in the thesis.
        let means = series.iter().flat_map(|(_, s)| s.iter().map(|p| p.1));
        let (y_range, clipped) = if is_nll {
            clipped(means, 20.0)
        } else {
            (padded(means), false)
        };
        let top = y_range.end;
        // Off-scale means sit on the top edge as triangles labelled with their value.
        let series: Vec<(u32, Points, Points)> = series
            .into_iter()
            .map(|(amount, points)| {
                let off: Vec<(f64, f64)> = points.iter().copied().filter(|p| p.1 > top).collect();
                let shown = points.into_iter().map(|(x, y)| (x, y.min(top))).collect();
                (amount, shown, off)
            })
            .collect();
        let mut metric = if is_nll {
            "validation nLL".to_string()
        } else {
            format!("validation RMSE ({unit})")
        };
        if clipped {
            metric.push_str(" (axis clipped)");
        }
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
        for (k, (amount, points, off)) in series.into_iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                .map_err(plot_error)?
                .label(format!("{amount} %"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|p| p.1 < top)
                        .map(|&p| Circle::new(p, 3, color.filled())),
                )
                .map_err(plot_error)?;
            chart
                .draw_series(off.iter().map(|&(x, y)| {
                    EmptyElement::at((x, top))
                        + TriangleMarker::new((0, 0), 6, color.filled())
                        + Text::new(
                            format!("{y:.3e}"),
                            (8, 2 + 12 * k as i32),
                            ("sans-serif", 11),
                        )
                }))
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
