//! The candidate inputs of a suggestion: given, or a regular grid over bounds.

use std::collections::BTreeMap;

use super::views::SuggestRequest;
use crate::predict::flatten_points;
use crate::{CoreError, CoreResult, FieldError, Limits};

/// Most candidates of a suggestion: its posterior holds `N²` numbers per output.
pub const MAX_CANDIDATES: usize = 2_000;

/// Values per input of a grid over bounds when the request does not say.
pub const DEFAULT_GRID: i64 = 11;

/// The candidates of `req`, row-major in the model's `inputs` order, checked.
pub(super) fn read(
    req: &SuggestRequest,
    inputs: &[String],
    limits: &Limits,
) -> CoreResult<Vec<f64>> {
    let dim = inputs.len();
    match (&req.candidates, &req.bounds) {
        (Some(_), Some(_)) => Err(CoreError::invalid(
            "bounds",
            "give candidates or bounds, not both",
        )),
        (None, None) => Err(CoreError::invalid(
            "candidates",
            "give the candidates, or bounds (with grid) to make them",
        )),
        (Some(candidates), None) => {
            if req.grid.is_some() {
                return Err(CoreError::invalid("grid", "only with bounds"));
            }
            limits.check_points("candidates", candidates.len())?;
            within_cap("candidates", candidates.len())?;
            flatten_points("candidates", candidates, dim)
        }
        (None, Some(bounds)) => {
            let ranges = ranges(bounds, inputs)?;
            let per_input = req.grid.unwrap_or(DEFAULT_GRID);
            if per_input < 1 {
                return Err(CoreError::invalid("grid", "must be at least 1"));
            }
            let count = u32::try_from(dim)
                .ok()
                .and_then(|d| (per_input as usize).checked_pow(d))
                .filter(|&c| c <= MAX_CANDIDATES);
            let Some(count) = count else {
                return Err(CoreError::invalid(
                    "grid",
                    format!(
                        "{per_input} values in each of {dim} inputs are more than the \
                         {MAX_CANDIDATES} candidates a suggestion takes"
                    ),
                ));
            };
            limits.check_points("grid", count)?;
            Ok(grid(&ranges, per_input as usize, count))
        }
    }
}

fn within_cap(field: &str, n: usize) -> CoreResult<()> {
    if n > MAX_CANDIDATES {
        return Err(CoreError::invalid(
            field,
            format!("{n} candidates, more than the {MAX_CANDIDATES} a suggestion takes"),
        ));
    }
    Ok(())
}

/// `[low, high]` per input, in the model's order; every problem at once.
fn ranges(bounds: &BTreeMap<String, Vec<f64>>, inputs: &[String]) -> CoreResult<Vec<(f64, f64)>> {
    let mut errors = Vec::new();
    for name in bounds.keys().filter(|k| !inputs.contains(k)) {
        errors.push(FieldError::new(
            format!("bounds.{name}"),
            format!(
                "not an input of the model (its inputs: {})",
                inputs.join(", ")
            ),
        ));
    }
    let mut ranges = Vec::with_capacity(inputs.len());
    for name in inputs {
        let field = format!("bounds.{name}");
        match bounds.get(name).map(Vec::as_slice) {
            None => errors.push(FieldError::new(field, "required: [low, high]")),
            Some(&[low, high]) if !(low.is_finite() && high.is_finite()) => {
                errors.push(FieldError::new(field, "must be finite numbers"))
            }
            Some(&[low, high]) if low > high => errors.push(FieldError::new(
                field,
                format!("low {low} is above high {high}"),
            )),
            Some(&[low, high]) => ranges.push((low, high)),
            Some(_) => errors.push(FieldError::new(field, "must be [low, high]")),
        }
    }
    if errors.is_empty() {
        Ok(ranges)
    } else {
        errors.truncate(20);
        Err(CoreError::Invalid(errors))
    }
}

/// `per_input` evenly spaced values from low to high in every input (the low alone for 1), every
/// combination, the first input fastest.
fn grid(ranges: &[(f64, f64)], per_input: usize, count: usize) -> Vec<f64> {
    let value = |(low, high): (f64, f64), k: usize| {
        if per_input == 1 {
            low
        } else {
            low + (high - low) * k as f64 / (per_input - 1) as f64
        }
    };
    let mut points = Vec::with_capacity(count * ranges.len());
    for mut c in 0..count {
        for &range in ranges {
            points.push(value(range, c % per_input));
            c /= per_input;
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_spans_its_bounds_with_the_first_input_fastest() {
        let points = grid(&[(0.0, 1.0), (10.0, 20.0)], 3, 9);
        let rows: Vec<&[f64]> = points.chunks(2).collect();
        assert_eq!(rows[0], [0.0, 10.0]);
        assert_eq!(rows[1], [0.5, 10.0]);
        assert_eq!(rows[2], [1.0, 10.0]);
        assert_eq!(rows[3], [0.0, 15.0]);
        assert_eq!(rows[8], [1.0, 20.0]);
    }
}
