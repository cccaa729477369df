//! The rows an adaptation (or a suggestion from inline rows) brings for a task, read against the
//! model's dataset. A row needs the model's inputs and at least one of its outputs; any other
//! column of the dataset, an output among them, may be left out or `null`: a load's new rows need
//! not carry every cable. Each output then adapts from the rows that carry it, and the stored row
//! has no value there.

use std::collections::BTreeMap;

use serde_json::{Map, Value};

use mtgp_store::Store;

use super::descriptor_vector;
use crate::datasets::ingest::MAX_ERRORS;
use crate::datasets::views::ValuesIn;
use crate::loaded::LoadedModel;
use crate::model_config::ModelConfig;
use crate::names::{attribute_problems, name_problem};
use crate::{CoreError, CoreResult, FieldError};

/// One output's rows of the request.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OutputRows {
    /// The inputs, row-major in the model's input order.
    pub points: Vec<f64>,
    /// The output's values.
    pub values: Vec<f64>,
}

/// The rows of a request for a task (`task`, with `attributes` when it is new), read against the
/// dataset of model `id`: what adaptation stores and fits, and what a suggestion adapts to.
pub(crate) struct RequestRows {
    /// The model's config.
    pub cfg: ModelConfig,
    /// The model's dataset.
    pub dataset: mtgp_store::datasets::Dataset,
    /// Every row, in the dataset's column order (`None` where the row leaves a column out).
    pub rows: Vec<Vec<Option<f64>>>,
    /// Whether the dataset has the task already.
    pub existing: bool,
    /// The task's attribute vector for a `descriptors` model (empty otherwise).
    pub descriptor: Vec<f64>,
    /// Every output's rows, by output name.
    pub targets: BTreeMap<String, OutputRows>,
}

/// Reads and checks `observations` (every problem at once, a 422) for [`RequestRows`].
pub(crate) async fn read_request_rows(
    store: &Store,
    parent: &LoadedModel,
    id: &str,
    (task, new_attributes): (&str, &Map<String, Value>),
    observations: &[ValuesIn],
) -> CoreResult<RequestRows> {
    let record = store.model(id).await?;
    let cfg: ModelConfig =
        serde_json::from_str(&record.config).map_err(|e| CoreError::Internal(e.into()))?;
    let dataset_id = parent
        .dataset_id()
        .map(str::to_owned)
        .ok_or_else(|| CoreError::Conflict("the model's dataset was deleted".into()))?;
    let dataset = store.dataset(&dataset_id).await?;

    let mut errors = attribute_problems("attributes", new_attributes);
    if let Some(p) = name_problem(task) {
        errors.push(FieldError::new("task", p));
    }
    if observations.is_empty() {
        errors.push(FieldError::new("observations", "must not be empty"));
    }
    let outputs: Vec<String> = parent.outputs().iter().map(|(n, _)| n.clone()).collect();
    let layout = RowLayout {
        columns: &dataset.columns,
        inputs: parent.inputs(),
        outputs: &outputs,
        dataset: &dataset.name,
    };
    let rows = layout.read(observations, errors)?;
    let existing = store
        .tasks(&dataset.id)
        .await?
        .into_iter()
        .find(|t| t.name == task);
    let attributes = existing
        .as_ref()
        .map_or(new_attributes.clone(), |t| t.attributes.clone());
    let descriptor = descriptor_vector(&cfg, &attributes)?;
    let targets = layout.targets(&rows);
    Ok(RequestRows {
        cfg,
        dataset,
        targets,
        rows,
        existing: existing.is_some(),
        descriptor,
    })
}

/// The dataset's columns and which of them the model reads.
struct RowLayout<'a> {
    columns: &'a [String],
    inputs: &'a [String],
    outputs: &'a [String],
    dataset: &'a str,
}

impl RowLayout<'_> {
    fn position(&self, name: &str) -> usize {
        self.columns.iter().position(|c| c == name).unwrap_or(0)
    }

    /// Every row in column order, or a 422 with the problems of all of them (and of `errors`).
    fn read(
        &self,
        observations: &[ValuesIn],
        mut errors: Vec<FieldError>,
    ) -> CoreResult<Vec<Vec<Option<f64>>>> {
        let rows: Vec<Vec<Option<f64>>> = observations
            .iter()
            .enumerate()
            .map(|(i, o)| {
                self.read_row(&format!("observations[{i}].values"), &o.values, &mut errors)
            })
            .collect();
        if errors.is_empty() {
            for output in self.outputs {
                let c = self.position(output);
                if !rows.is_empty() && rows.iter().all(|r| r[c].is_none()) {
                    errors.push(FieldError::new(
                        "observations",
                        format!("no row has a value of output {output:?}: every output needs one"),
                    ));
                }
            }
        }
        if errors.is_empty() {
            Ok(rows)
        } else {
            errors.truncate(MAX_ERRORS);
            Err(CoreError::Invalid(errors))
        }
    }

    /// One row: a finite number or nothing (absent or `null`) per column, the inputs required,
    /// at least one output.
    fn read_row(
        &self,
        field: &str,
        values: &Map<String, Value>,
        errors: &mut Vec<FieldError>,
    ) -> Vec<Option<f64>> {
        let row: Vec<Option<f64>> = self
            .columns
            .iter()
            .map(|c| match values.get(c) {
                None | Some(Value::Null) => {
                    if self.inputs.contains(c) {
                        errors.push(FieldError::new(
                            format!("{field}.{c}"),
                            "missing column: every row needs the model's inputs",
                        ));
                    }
                    None
                }
                Some(v) => match v.as_f64() {
                    Some(x) if x.is_finite() => Some(x),
                    _ => {
                        errors.push(FieldError::new(
                            format!("{field}.{c}"),
                            "must be a finite number or null",
                        ));
                        None
                    }
                },
            })
            .collect();
        for k in values.keys() {
            if !self.columns.contains(k) {
                errors.push(FieldError::new(
                    format!("{field}.{k}"),
                    format!("not a column of dataset {:?}", self.dataset),
                ));
            }
        }
        let carried = |name: &String| values.get(name).is_some_and(|v| !v.is_null());
        if !self.outputs.iter().any(carried) {
            errors.push(FieldError::new(
                field,
                format!(
                    "needs a value of at least one of the model's outputs ({})",
                    self.outputs.join(", ")
                ),
            ));
        }
        row
    }

    /// Each output's rows: those that carry it.
    fn targets(&self, rows: &[Vec<Option<f64>>]) -> BTreeMap<String, OutputRows> {
        let input_cols: Vec<usize> = self.inputs.iter().map(|c| self.position(c)).collect();
        self.outputs
            .iter()
            .map(|name| {
                let c = self.position(name);
                let mut out = OutputRows {
                    points: Vec::new(),
                    values: Vec::new(),
                };
                for r in rows {
                    if let Some(y) = r[c] {
                        out.points.extend(
                            input_cols
                                .iter()
                                .map(|&i| r[i].expect("read() requires the inputs")),
                        );
                        out.values.push(y);
                    }
                }
                (name.clone(), out)
            })
            .collect()
    }
}

/// The rows an adaptation adds: per output, those that carry it.
pub(crate) struct NewRows<'a> {
    pub task: &'a str,
    pub descriptor: &'a [f64],
    pub targets: &'a BTreeMap<String, OutputRows>,
    pub optimize: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout<'a>(
        columns: &'a [String],
        inputs: &'a [String],
        outputs: &'a [String],
    ) -> RowLayout<'a> {
        RowLayout {
            columns,
            inputs,
            outputs,
            dataset: "d",
        }
    }

    fn row(v: Value) -> ValuesIn {
        serde_json::from_value(json_row(v)).unwrap()
    }

    fn json_row(v: Value) -> Value {
        serde_json::json!({ "values": v })
    }

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn each_output_gets_the_rows_that_carry_it() {
        let (columns, inputs, outputs) = (
            names(&["p1", "c4", "c5", "c6"]),
            names(&["p1"]),
            names(&["c4", "c5"]),
        );
        let l = layout(&columns, &inputs, &outputs);
        let obs = [
            row(serde_json::json!({"p1": 0.1, "c4": 1.0, "c5": 2.0})),
            row(serde_json::json!({"p1": 0.2, "c4": 3.0, "c5": null})),
            row(serde_json::json!({"p1": 0.3, "c5": 4.0, "c6": 9.0})),
        ];
        let rows = l.read(&obs, vec![]).unwrap();
        assert_eq!(rows[1], [Some(0.2), Some(3.0), None, None]);
        let t = l.targets(&rows);
        assert_eq!(
            t["c4"],
            OutputRows {
                points: vec![0.1, 0.2],
                values: vec![1.0, 3.0]
            }
        );
        assert_eq!(
            t["c5"],
            OutputRows {
                points: vec![0.1, 0.3],
                values: vec![2.0, 4.0]
            }
        );
    }

    #[test]
    fn a_row_without_inputs_or_any_output_and_an_output_no_row_carries_are_refused() {
        let (columns, inputs, outputs) = (
            names(&["p1", "c4", "c5"]),
            names(&["p1"]),
            names(&["c4", "c5"]),
        );
        let l = layout(&columns, &inputs, &outputs);
        let fields = |obs: &[ValuesIn]| -> Vec<String> {
            match l.read(obs, vec![]) {
                Err(CoreError::Invalid(e)) => e.into_iter().map(|e| e.field).collect(),
                other => panic!("expected a 422, got {:?}", other.map(|_| ())),
            }
        };
        let no_input = [row(serde_json::json!({"c4": 1.0}))];
        assert_eq!(fields(&no_input), ["observations[0].values.p1"]);
        let no_output = [row(serde_json::json!({"p1": 1.0, "c4": null}))];
        assert_eq!(fields(&no_output), ["observations[0].values"]);
        let bad = [row(serde_json::json!({"p1": 1.0, "c4": "x", "zz": 1.0}))];
        // A bad value counts as carried: its own problem says what is wrong.
        assert_eq!(
            fields(&bad),
            ["observations[0].values.c4", "observations[0].values.zz"]
        );
        let c5_nowhere = [
            row(serde_json::json!({"p1": 1.0, "c4": 1.0})),
            row(serde_json::json!({"p1": 2.0, "c4": 2.0, "c5": null})),
        ];
        assert_eq!(fields(&c5_nowhere), ["observations"]);
    }
}
