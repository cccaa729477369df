//! Training rows of one output: inputs `x_i ∈ R^D`, task index `t_i`, output `y_i`.

use serde::{Deserialize, Serialize};

use crate::error::GpError;

/// The rows a model is fitted on, for one output. Checked on construction, so a value of this type
/// always has consistent lengths, finite numbers and task indices in range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingData {
    inputs: Vec<f64>,
    dim: usize,
    tasks: Vec<usize>,
    outputs: Vec<f64>,
    task_names: Vec<String>,
    task_attributes: Vec<Vec<f64>>,
}

impl TrainingData {
    /// Builds the data set. `inputs` is row-major `n × dim`; `tasks[i]` indexes `task_names`;
    /// `task_attributes` is either empty or one equally long vector per task (for `descriptors`).
    ///
    /// Errors: [`GpError::EmptyData`] without rows, [`GpError::DimensionMismatch`] on inconsistent
    /// lengths, [`GpError::NonFinite`] on NaN/±inf, [`GpError::UnknownTask`] on an index out of range.
    /// A task without rows is allowed here (a `descriptors` model can predict it); [`crate::fit`]
    /// rejects it where the model cannot.
    pub fn new(
        inputs: Vec<f64>,
        dim: usize,
        tasks: Vec<usize>,
        outputs: Vec<f64>,
        task_names: Vec<String>,
        task_attributes: Vec<Vec<f64>>,
    ) -> Result<Self, GpError> {
        let n = outputs.len();
        if n == 0 {
            return Err(GpError::EmptyData);
        }
        if dim == 0 {
            return Err(GpError::DimensionMismatch {
                what: "input dimension".into(),
                expected: 1,
                got: 0,
            });
        }
        if inputs.len() != n * dim {
            return Err(GpError::DimensionMismatch {
                what: "inputs".into(),
                expected: n * dim,
                got: inputs.len(),
            });
        }
        if tasks.len() != n {
            return Err(GpError::DimensionMismatch {
                what: "tasks".into(),
                expected: n,
                got: tasks.len(),
            });
        }
        check_finite("inputs", &inputs)?;
        check_finite("outputs", &outputs)?;
        if let Some(&bad) = tasks.iter().find(|&&t| t >= task_names.len()) {
            return Err(GpError::UnknownTask {
                task: bad.to_string(),
            });
        }
        if !task_attributes.is_empty() {
            if task_attributes.len() != task_names.len() {
                return Err(GpError::DimensionMismatch {
                    what: "task_attributes".into(),
                    expected: task_names.len(),
                    got: task_attributes.len(),
                });
            }
            let a = task_attributes[0].len();
            for (t, attrs) in task_attributes.iter().enumerate() {
                if attrs.len() != a {
                    return Err(GpError::DimensionMismatch {
                        what: format!("task_attributes[{t}]"),
                        expected: a,
                        got: attrs.len(),
                    });
                }
                check_finite("task_attributes", attrs)?;
            }
        }
        Ok(Self {
            inputs,
            dim,
            tasks,
            outputs,
            task_names,
            task_attributes,
        })
    }

    /// Number of rows `n`.
    pub fn len(&self) -> usize {
        self.outputs.len()
    }
    /// Always false: a `TrainingData` has at least one row.
    pub fn is_empty(&self) -> bool {
        self.outputs.is_empty()
    }
    /// Input dimension `D`.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Number of tasks `M` (including tasks without rows).
    pub fn task_count(&self) -> usize {
        self.task_names.len()
    }
    /// Row-major `n × D` inputs.
    pub fn inputs(&self) -> &[f64] {
        &self.inputs
    }
    /// Input row `i`.
    pub fn input(&self, i: usize) -> &[f64] {
        &self.inputs[i * self.dim..(i + 1) * self.dim]
    }
    /// Task index per row.
    pub fn tasks(&self) -> &[usize] {
        &self.tasks
    }
    /// Output per row.
    pub fn outputs(&self) -> &[f64] {
        &self.outputs
    }
    /// Task names, in task-index order.
    pub fn task_names(&self) -> &[String] {
        &self.task_names
    }
    /// Per-task attribute vectors (empty when none were given).
    pub fn task_attributes(&self) -> &[Vec<f64>] {
        &self.task_attributes
    }
    /// The index of the task called `name`.
    pub fn task_index(&self, name: &str) -> Option<usize> {
        self.task_names.iter().position(|t| t == name)
    }
    /// Bytes held by the rows (for a bounded cache).
    pub(crate) fn memory_bytes(&self) -> usize {
        let f = std::mem::size_of::<f64>();
        self.len() * (self.dim() + 1) * f + self.len() * 8
    }
    /// The rows `rows` (indices, in that order), with the same tasks and attributes.
    pub(crate) fn select(&self, rows: &[usize]) -> Result<Self, GpError> {
        let mut inputs = Vec::with_capacity(rows.len() * self.dim);
        for &i in rows {
            inputs.extend_from_slice(self.input(i));
        }
        Self::new(
            inputs,
            self.dim,
            rows.iter().map(|&i| self.tasks[i]).collect(),
            rows.iter().map(|&i| self.outputs[i]).collect(),
            self.task_names.clone(),
            self.task_attributes.clone(),
        )
    }

    /// Rows per task, in task-index order.
    pub fn rows_per_task(&self) -> Vec<usize> {
        let mut counts = vec![0; self.task_count()];
        for &t in &self.tasks {
            counts[t] += 1;
        }
        counts
    }
}

/// [`GpError::NonFinite`] naming `what` and the first bad index, if any value is NaN or infinite.
pub fn check_finite(what: &str, values: &[f64]) -> Result<(), GpError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(GpError::NonFinite {
            what: what.into(),
            index,
        }),
        None => Ok(()),
    }
}
