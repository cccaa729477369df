//! Resolving a band query against a model: the swept input, the held values, the grid and the
//! rows to predict, plus the title and axis labels that describe them.

use std::collections::HashSet;

use super::{BandQuery, QueryError, bad};

/// The output a plot shows: the one asked for, or the model's first.
pub fn resolve_output(asked: Option<&str>, outputs: &[String]) -> Result<String, QueryError> {
    match asked {
        None => outputs
            .first()
            .cloned()
            .ok_or_else(|| bad("output", "the model has no outputs")),
        Some(o) if outputs.iter().any(|x| x == o) => Ok(o.to_string()),
        Some(o) => Err(bad(
            "output",
            format!(
                "{o} is not an output of this model ({})",
                outputs.join(", ")
            ),
        )),
    }
}

/// The tasks a band plot draws: those asked for, in the order asked, or every task of the model.
pub fn resolve_tasks(asked: &[String], model_tasks: &[String]) -> Result<Vec<String>, QueryError> {
    if asked.is_empty() {
        return Ok(model_tasks.to_vec());
    }
    let mut seen = HashSet::new();
    for t in asked {
        if !model_tasks.contains(t) {
            return Err(bad("task", format!("{t} is not a task of this model")));
        }
        if !seen.insert(t) {
            return Err(bad("task", format!("{t} is given more than once")));
        }
    }
    Ok(asked.to_vec())
}

/// The slice of input space a band plot shows, resolved against the model.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSlice {
    /// The swept input.
    pub input: String,
    /// Its position among the model's inputs.
    pub input_index: usize,
    /// `grid` evenly spaced values from `from` to `to`, ends included.
    pub grid: Vec<f64>,
    /// The rows to predict: one per grid value, a value for every input in the model's order.
    pub rows: Vec<Vec<f64>>,
    /// Every other input with the value it is held at (given or defaulted), in the model's order.
    pub held: Vec<(String, f64)>,
}

/// Resolves `input`, `fixed`, `from`, `to` and `grid` against the model's inputs and its training
/// rows' input values (`training_inputs[i][d]`, all tasks): defaults are the mean of a column
/// (held values) and its minimum and maximum (the range; ±0.5 around a constant column).
pub fn resolve_band_slice(
    query: &BandQuery,
    inputs: &[String],
    training_inputs: &[Vec<f64>],
) -> Result<BandSlice, QueryError> {
    let input = match &query.input {
        None => inputs
            .first()
            .cloned()
            .ok_or_else(|| bad("input", "the model has no inputs"))?,
        Some(i) => i.clone(),
    };
    let input_index = inputs.iter().position(|c| *c == input).ok_or_else(|| {
        bad(
            "input",
            format!(
                "{input} is not an input of this model ({})",
                inputs.join(", ")
            ),
        )
    })?;
    for (column, _) in &query.fixed {
        if *column == input {
            return Err(bad("fixed", format!("{column} is the swept input")));
        }
        if !inputs.contains(column) {
            return Err(bad(
                "fixed",
                format!("{column} is not an input of this model"),
            ));
        }
    }
    if training_inputs.iter().any(|r| r.len() != inputs.len()) {
        return Err(bad(
            "input",
            "training rows do not match the model's inputs",
        ));
    }
    let column = |d: usize| training_inputs.iter().map(move |r| r[d]);
    let need_rows = || {
        if training_inputs.is_empty() {
            Err(bad(
                "input",
                "the model has no training rows to take defaults from",
            ))
        } else {
            Ok(())
        }
    };
    let (lo, hi) = column(input_index).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo == hi {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    };
    let from = match query.from {
        Some(v) => v,
        None => need_rows().map(|_| lo)?,
    };
    let to = match query.to {
        Some(v) => v,
        None => need_rows().map(|_| hi)?,
    };
    if from >= to {
        return Err(bad(
            "from",
            format!("from ({from}) must be less than to ({to})"),
        ));
    }
    let mut held = Vec::with_capacity(inputs.len().saturating_sub(1));
    for (d, name) in inputs.iter().enumerate().filter(|(d, _)| *d != input_index) {
        let value = match query.fixed.iter().find(|(c, _)| c == name) {
            Some((_, v)) => *v,
            None => {
                need_rows()?;
                column(d).sum::<f64>() / training_inputs.len() as f64
            }
        };
        held.push((name.clone(), value));
    }
    let n = query.grid.max(2);
    let grid: Vec<f64> = (0..n)
        .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
        .collect();
    let rows = grid
        .iter()
        .map(|&x| {
            let mut held_values = held.iter().map(|(_, v)| *v);
            (0..inputs.len())
                .map(|d| {
                    if d == input_index {
                        x
                    } else {
                        held_values.next().unwrap_or(0.0)
                    }
                })
                .collect()
        })
        .collect();
    Ok(BandSlice {
        input,
        input_index,
        grid,
        rows,
        held,
    })
}

/// The band plot's title: `"c4 over p1 for task 430g (p2 = 1.5, p3 = 0.75)"`.
pub fn band_title(output: &str, slice: &BandSlice, tasks: &[String]) -> String {
    let mut title = format!("{output} over {}", slice.input);
    if let [task] = tasks {
        title.push_str(&format!(" for task {task}"));
    }
    if !slice.held.is_empty() {
        let held: Vec<String> = slice
            .held
            .iter()
            .map(|(c, v)| format!("{c} = {}", short_number(*v)))
            .collect();
        title.push_str(&format!(" ({})", held.join(", ")));
    }
    title
}

/// A held value for the title: four decimals without trailing zeros, or scientific notation for
/// very small and very large magnitudes.
fn short_number(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        return format!("{v:.3e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// An axis label: the column name with its unit when known — the simulator's pressures
/// `p1..p6` in bar and cable lengths `c1..c6` in m.
pub fn axis_label(column: &str) -> String {
    let unit = match column.split_at_checked(1) {
        Some(("p", digits)) if is_channel(digits) => Some("bar"),
        Some(("c", digits)) if is_channel(digits) => Some("m"),
        _ => None,
    };
    match unit {
        Some(u) => format!("{column} [{u}]"),
        None => column.to_string(),
    }
}

fn is_channel(digits: &str) -> bool {
    matches!(digits.parse::<u8>(), Ok(1..=6)) && !digits.starts_with('0')
}
