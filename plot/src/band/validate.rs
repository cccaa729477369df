//! A band plot's checks and its axes.

use super::figure::TrueCurve;
use super::{BandPlot, Ranges, band_polygon};
use crate::common::{PlotError, check_finite, check_len, check_min_len, min_max, padded_range};

/// Checks every field and returns the axes: x is the grid's ends, y is `y_range` (a figure's
/// shared axis) or spans what is drawn.
pub(super) fn validate(
    plot: &BandPlot,
    truths: &[TrueCurve],
    y_range: Option<(f64, f64)>,
) -> Result<Ranges, PlotError> {
    let x = validate_series(plot)?;
    for (i, t) in truths.iter().enumerate() {
        let field = |name: &str| format!("truths[{i}].{name}");
        check_min_len(&field("x"), t.x.len(), 1)?;
        check_len(&field("y"), t.x.len(), t.y.len())?;
        check_finite(&field("x"), &t.x)?;
        check_finite(&field("y"), &t.y)?;
    }
    let y = y_range.unwrap_or_else(|| spanned_y(plot, truths, x));
    Ok(Ranges {
        x,
        y,
        fixed: y_range.is_some(),
    })
}

/// Checks the grid and the series and returns the grid's ends.
fn validate_series(plot: &BandPlot) -> Result<(f64, f64), PlotError> {
    let n = plot.grid.len();
    check_min_len("grid", n, 2)?;
    check_finite("grid", &plot.grid)?;
    if plot.grid.windows(2).any(|w| w[1] <= w[0]) {
        return Err(PlotError::Invalid(
            "grid must be strictly increasing".to_string(),
        ));
    }
    check_min_len("series", plot.series.len(), 1)?;
    for (i, s) in plot.series.iter().enumerate() {
        let field = |name: &str| format!("series[{i}].{name}");
        check_len(&field("mean"), n, s.mean.len())?;
        check_finite(&field("mean"), &s.mean)?;
        check_len(&field("variance"), n, s.variance.len())?;
        check_finite(&field("variance"), &s.variance)?;
        if s.variance.iter().any(|&v| v < 0.0) {
            return Err(PlotError::Invalid(format!(
                "{} must not be negative",
                field("variance")
            )));
        }
        if let Some(truth) = &s.truth {
            check_len(&field("truth"), n, truth.len())?;
            check_finite(&field("truth"), truth)?;
        }
        check_len(&field("train_y"), s.train_x.len(), s.train_y.len())?;
        check_finite(&field("train_x"), &s.train_x)?;
        check_finite(&field("train_y"), &s.train_y)?;
        check_finite(&field("suggested_x"), &s.suggested_x)?;
    }
    Ok((plot.grid[0], plot.grid[n - 1]))
}

/// The y range: everything drawn (band edges, truths, the training rows inside the x range),
/// padded.
fn spanned_y(plot: &BandPlot, truths: &[TrueCurve], (x_lo, x_hi): (f64, f64)) -> (f64, f64) {
    let in_x = move |x: &f64| (x_lo..=x_hi).contains(x);
    let curves = truths.iter().flat_map(move |t| {
        t.x.iter()
            .zip(&t.y)
            .filter(move |(x, _)| in_x(x))
            .map(|(_, &y)| y)
    });
    let values = plot.series.iter().flat_map(|s| {
        let band = band_polygon(&plot.grid, &s.mean, &s.variance)
            .into_iter()
            .map(|(_, y)| y);
        let truth = s.truth.iter().flatten().copied();
        let train = s
            .train_x
            .iter()
            .zip(&s.train_y)
            .filter(move |(x, _)| (x_lo..=x_hi).contains(*x))
            .map(|(_, &y)| y);
        band.chain(truth).chain(train)
    });
    let values = values.chain(curves);
    // validate() guarantees at least one series with at least two grid points.
    let (lo, hi) = min_max(values).unwrap_or((0.0, 1.0));
    padded_range(lo, hi)
}
