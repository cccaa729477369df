//! Observation upload (JSON or CSV), all or nothing, and paging through stored rows.

use std::collections::{BTreeMap, HashSet};

use serde_json::{Map, Value};

use super::types::{ObservationIn, ObservationPage, ObservationQuery, ObservationView};
use super::{FieldError, Service, ServiceError, ServiceResult};
use crate::store::observations::{NewObservation, NewTaskRow};

/// At most this many problems are listed in one response.
const MAX_ERRORS: usize = 20;
/// Largest page.
const MAX_PAGE: i64 = 1000;

/// Reads one value per name of `columns` from `values`: every column present, a finite number,
/// and no other key. Problems are pushed to `errors` under `field.<column>`.
pub fn read_values(
    field: &str,
    values: &Map<String, Value>,
    columns: &[String],
    errors: &mut Vec<FieldError>,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(columns.len());
    for c in columns {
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
        if !columns.contains(k) {
            errors.push(FieldError::new(format!("{field}.{k}"), "unknown column"));
        }
    }
    out
}

/// Parses `text/csv` with header `task,<columns>` (any order) into rows in `columns` order.
pub fn parse_csv(body: &[u8], columns: &[String]) -> ServiceResult<Vec<NewObservation>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(body);
    let malformed = |e: csv::Error| ServiceError::Malformed {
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
        return Err(ServiceError::invalid(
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
        return Err(ServiceError::Invalid(errors));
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
                values,
            });
        }
        if errors.len() >= MAX_ERRORS {
            break;
        }
    }
    if !errors.is_empty() {
        errors.truncate(MAX_ERRORS);
        return Err(ServiceError::Invalid(errors));
    }
    Ok(rows)
}

/// Checks JSON rows against `columns`, into rows in column order.
pub fn parse_json_rows(
    observations: &[ObservationIn],
    columns: &[String],
) -> ServiceResult<Vec<NewObservation>> {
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
            columns,
            &mut errors,
        );
        rows.push(NewObservation {
            task: o.task.clone(),
            values,
        });
        if errors.len() >= MAX_ERRORS {
            break;
        }
    }
    if !errors.is_empty() {
        errors.truncate(MAX_ERRORS);
        return Err(ServiceError::Invalid(errors));
    }
    Ok(rows)
}

impl Service {
    /// Stores `rows` in dataset `key`, all or nothing; unknown tasks are created when `create_tasks`.
    #[tracing::instrument(skip_all, fields(dataset = key, rows = rows.len()))]
    pub async fn insert_observations(
        &self,
        key: &str,
        rows: Vec<NewObservation>,
        create_tasks: bool,
    ) -> ServiceResult<usize> {
        if rows.is_empty() {
            return Err(ServiceError::invalid("observations", "must not be empty"));
        }
        let d = self.store.dataset(key).await?;
        let known: HashSet<String> = self
            .store
            .tasks(&d.id)
            .await?
            .into_iter()
            .map(|t| t.name)
            .collect();
        // New tasks are created in the order they first appear in the upload.
        let mut unknown: Vec<&str> = Vec::new();
        for r in &rows {
            if !known.contains(&r.task) && !unknown.contains(&r.task.as_str()) {
                unknown.push(&r.task);
            }
        }
        let mut new_tasks = Vec::new();
        if !unknown.is_empty() {
            if !create_tasks {
                return Err(ServiceError::Invalid(
                    unknown
                        .iter()
                        .take(MAX_ERRORS)
                        .map(|t| {
                            FieldError::new(
                                "task",
                                format!(
                                    "unknown task {t:?} (pass ?create_tasks=true to create it)"
                                ),
                            )
                        })
                        .collect(),
                ));
            }
            let mut errors = Vec::new();
            for t in &unknown {
                match super::datasets::name_problem(t) {
                    Some(p) => errors.push(FieldError::new("task", format!("{t:?}: {p}"))),
                    None => new_tasks.push(NewTaskRow {
                        name: (*t).to_owned(),
                        attributes: Map::new(),
                    }),
                }
            }
            if !errors.is_empty() {
                return Err(ServiceError::Invalid(errors));
            }
        }
        Ok(self
            .store
            .insert_observations(&d.id, &new_tasks, &rows)
            .await?)
    }

    /// A page of a dataset's rows.
    pub async fn observations(
        &self,
        key: &str,
        q: ObservationQuery,
    ) -> ServiceResult<ObservationPage> {
        let limit = q.limit.unwrap_or(100);
        if !(1..=MAX_PAGE).contains(&limit) {
            return Err(ServiceError::invalid("limit", "must be between 1 and 1000"));
        }
        let after = match &q.cursor {
            None => 0,
            Some(c) => c
                .parse::<i64>()
                .map_err(|_| ServiceError::invalid("cursor", "not a cursor this API returned"))?,
        };
        let d = self.store.dataset(key).await?;
        let rows = self
            .store
            .observations_page(&d.id, q.task.as_deref(), after, limit + 1)
            .await?;
        // An unknown task is a 422 as everywhere else (DESIGN §3), not an empty page; looked up
        // only when the page is empty, so paging a known task costs nothing more.
        if let Some(task) = q.task.as_deref().filter(|_| rows.is_empty())
            && !self
                .store
                .tasks(&d.id)
                .await?
                .iter()
                .any(|t| t.name == task)
        {
            return Err(ServiceError::invalid(
                "task",
                format!("the dataset has no task {task:?}"),
            ));
        }
        let more = rows.len() as i64 > limit;
        let observations: Vec<ObservationView> = rows
            .into_iter()
            .take(limit as usize)
            .map(|r| ObservationView {
                id: r.id,
                task: r.task,
                values: d
                    .columns
                    .iter()
                    .cloned()
                    .zip(r.values)
                    .collect::<BTreeMap<_, _>>(),
            })
            .collect();
        let next_cursor = if more {
            observations.last().map(|o| o.id.to_string())
        } else {
            None
        };
        Ok(ObservationPage {
            observations,
            next_cursor,
        })
    }
}

#[cfg(test)]
#[path = "ingest_gen.rs"]
mod generate;
#[cfg(test)]
#[path = "ingest_props.rs"]
mod props;
