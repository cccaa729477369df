//! Parsing an upload's rows, JSON or CSV, against the dataset's columns: every problem named by
//! its field or line, at most [`MAX_ERRORS`] of them.

use std::collections::HashSet;

use serde_json::{Map, Value};

use mtgp_store::observations::NewObservation;

use super::views::ObservationIn;
use crate::{CoreError, CoreResult, FieldError};

/// At most this many problems are listed in one response.
pub const MAX_ERRORS: usize = 20;

/// The columns a row of values is read against.
pub struct RowColumns<'a> {
    /// Read in this order: each must be present and a finite number.
    pub required: &'a [String],
    /// Allowed and not read (a dataset's columns that a model does not use).
    pub ignored: &'a [String],
    /// The dataset whose columns these are, named when a key is none of them.
    pub dataset: Option<&'a str>,
}

impl<'a> RowColumns<'a> {
    /// Exactly `columns`, no other key.
    pub fn exactly(columns: &'a [String]) -> Self {
        RowColumns {
            required: columns,
            ignored: &[],
            dataset: None,
        }
    }
}

/// Reads every row of `observations` with [`read_values`] (fields `observations[i].values`): the
/// rows, or a 422 with the first 20 problems of all of them.
pub fn read_rows(
    observations: &[crate::datasets::views::ValuesIn],
    columns: &RowColumns<'_>,
    mut errors: Vec<FieldError>,
) -> CoreResult<Vec<Vec<f64>>> {
    let rows: Vec<Vec<f64>> = observations
        .iter()
        .enumerate()
        .map(|(i, o)| {
            read_values(
                &format!("observations[{i}].values"),
                &o.values,
                columns,
                &mut errors,
            )
        })
        .collect();
    if errors.is_empty() {
        Ok(rows)
    } else {
        errors.truncate(20);
        Err(CoreError::Invalid(errors))
    }
}

/// Reads one value per name of `columns.required` from `values`: every one present, a finite
/// number; keys of `columns.ignored` are skipped, any other key is a problem. Problems are pushed
/// to `errors` under `field.<column>`.
pub fn read_values(
    field: &str,
    values: &Map<String, Value>,
    columns: &RowColumns<'_>,
    errors: &mut Vec<FieldError>,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(columns.required.len());
    for c in columns.required {
        match values.get(c) {
            None => errors.push(FieldError::new(format!("{field}.{c}"), "missing column")),
            Some(v) => match v.as_f64() {
                Some(x) if x.is_finite() => out.push(x),
                _ => errors.push(FieldError::new(
                    format!("{field}.{c}"),
                    "must be a finite number",
                )),
            },
        }
    }
    for k in values.keys() {
        if !columns.required.contains(k) && !columns.ignored.contains(k) {
            let message = match columns.dataset {
                Some(dataset) => format!("not a column of dataset {dataset:?}"),
                None => "unknown column".to_owned(),
            };
            errors.push(FieldError::new(format!("{field}.{k}"), message));
        }
    }
    out
}

/// Parses `text/csv` with header `task,<columns>` (any order) into rows in `columns` order.
pub fn parse_csv(body: &[u8], columns: &[String]) -> CoreResult<Vec<NewObservation>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(body);
    let malformed = |e: csv::Error| CoreError::Malformed {
        detail: format!("malformed CSV: {e}"),
        field: None,
    };
    let header: Vec<String> = reader
        .headers()
        .map_err(malformed)?
        .iter()
        .map(str::to_owned)
        .collect();
    // An empty body is well-formed CSV without rows: an empty set (422), not bad syntax.
    if header.iter().all(String::is_empty) {
        return Err(CoreError::invalid(
            "header",
            "the CSV has no header row (task,<columns>)",
        ));
    }
    let mut errors = Vec::new();
    let task_col = header.iter().position(|h| h == "task");
    if task_col.is_none() {
        errors.push(FieldError::new("header", "missing column \"task\""));
    }
    let mut positions = Vec::with_capacity(columns.len());
    for c in columns {
        match header.iter().position(|h| h == c) {
            Some(p) => positions.push(p),
            None => errors.push(FieldError::new(format!("header.{c}"), "missing column")),
        }
    }
    let mut seen = HashSet::new();
    for h in &header {
        if !seen.insert(h) {
            errors.push(FieldError::new(format!("header.{h}"), "duplicate column"));
        } else if h != "task" && !columns.contains(h) {
            errors.push(FieldError::new(format!("header.{h}"), "unknown column"));
        }
    }
    if !errors.is_empty() {
        errors.truncate(MAX_ERRORS);
        return Err(CoreError::Invalid(errors));
    }
    let task_col = task_col.unwrap_or(0);
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(malformed)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() {
            errors.push(FieldError::new(
                format!("line {line}"),
                format!("expected {} fields, got {}", header.len(), record.len()),
            ));
        } else {
            let mut values = Vec::with_capacity(columns.len());
            for (c, &p) in columns.iter().zip(&positions) {
                match record[p].parse::<f64>() {
                    Ok(x) if x.is_finite() => values.push(x),
                    _ => errors.push(FieldError::new(
                        format!("line {line}.{c}"),
                        format!("{:?} is not a finite number", &record[p]),
                    )),
                }
            }
            if record[task_col].is_empty() {
                errors.push(FieldError::new(
                    format!("line {line}.task"),
                    "must not be empty",
                ));
            }
            rows.push(NewObservation {
                task: record[task_col].to_owned(),
                values: values.into_iter().map(Some).collect(),
            });
        }
        if errors.len() >= MAX_ERRORS {
            break;
        }
    }
    if !errors.is_empty() {
        errors.truncate(MAX_ERRORS);
        return Err(CoreError::Invalid(errors));
    }
    Ok(rows)
}

/// Checks JSON rows against `columns`, into rows in column order.
pub fn parse_json_rows(
    observations: &[ObservationIn],
    columns: &[String],
) -> CoreResult<Vec<NewObservation>> {
    let mut errors = Vec::new();
    let mut rows = Vec::with_capacity(observations.len());
    for (i, o) in observations.iter().enumerate() {
        if o.task.is_empty() {
            errors.push(FieldError::new(
                format!("observations[{i}].task"),
                "must not be empty",
            ));
        }
        let values = read_values(
            &format!("observations[{i}].values"),
            &o.values,
            &RowColumns::exactly(columns),
            &mut errors,
        );
        rows.push(NewObservation {
            task: o.task.clone(),
            values: values.into_iter().map(Some).collect(),
        });
        if errors.len() >= MAX_ERRORS {
            break;
        }
    }
    if !errors.is_empty() {
        errors.truncate(MAX_ERRORS);
        return Err(CoreError::Invalid(errors));
    }
    Ok(rows)
}

#[cfg(test)]
mod generate;
#[cfg(test)]
mod props;
