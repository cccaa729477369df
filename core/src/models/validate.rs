//! Validation of a [`ModelConfig`] against its dataset: checked GP specs per output and the model's
//! own copy of its training rows (the [`TrainingSnapshot`] its jobs read).

mod hyperparameters;
mod spec;

use std::collections::{BTreeMap, HashMap, HashSet};

use mtgp_gp::{ModelKind, TrainingData};

use mtgp_store::Store;
use mtgp_store::observations::Observation;
use mtgp_store::tasks::Task;

use crate::jobs::{OutputSnapshot, TrainingSnapshot};
use crate::model_config::{ModelConfig, TaskSimilarityConfig};
use crate::{CoreError, CoreResult, FieldError, Limits};

/// Checks that `names` are distinct columns of `columns`.
fn check_columns(field: &str, names: &[String], columns: &[String], errors: &mut Vec<FieldError>) {
    if names.is_empty() {
        errors.push(FieldError::new(field, "must name at least one column"));
    }
    let mut seen = HashSet::new();
    for (i, n) in names.iter().enumerate() {
        if !columns.contains(n) {
            errors.push(FieldError::new(
                format!("{field}[{i}]"),
                format!("unknown column {n:?}"),
            ));
        } else if !seen.insert(n) {
            errors.push(FieldError::new(format!("{field}[{i}]"), "duplicate column"));
        }
    }
}

/// The rows of a model: its tasks in order and its rows by task index.
pub struct Selection<'a> {
    /// The tasks.
    pub tasks: Vec<&'a Task>,
    /// `(task index, values)` per row; `None` where a row has no value.
    pub rows: Vec<(usize, &'a [Option<f64>])>,
}

/// Builds one output's [`TrainingData`] from the selected rows.
pub fn training_data(
    sel: &Selection<'_>,
    input_cols: &[usize],
    output_col: usize,
    attributes: Vec<Vec<f64>>,
) -> Result<TrainingData, mtgp_gp::GpError> {
    let mut inputs = Vec::with_capacity(sel.rows.len() * input_cols.len());
    let mut tasks = Vec::with_capacity(sel.rows.len());
    let mut outputs = Vec::with_capacity(sel.rows.len());
    // A row without the output's value, or without one of the inputs, is not this output's row.
    for (t, values) in &sel.rows {
        let (Some(y), Some(x)) = (
            values[output_col],
            input_cols
                .iter()
                .map(|&c| values[c])
                .collect::<Option<Vec<f64>>>(),
        ) else {
            continue;
        };
        inputs.extend(x);
        tasks.push(*t);
        outputs.push(y);
    }
    let names = sel.tasks.iter().map(|t| t.name.clone()).collect();
    TrainingData::new(inputs, input_cols.len(), tasks, outputs, names, attributes)
}

/// Validates `cfg` against its dataset into the training snapshot: `(dataset id, snapshot)`, with
/// restarts and iterations checked against `limits`.
#[tracing::instrument(skip_all)]
pub(crate) async fn snapshot(
    store: &Store,
    cfg: &ModelConfig,
    limits: &Limits,
) -> CoreResult<(String, TrainingSnapshot)> {
    let dataset = store.dataset(&cfg.dataset).await?;
    let mut errors = limits.config_errors(cfg);
    check_columns("inputs", &cfg.inputs, &dataset.columns, &mut errors);
    check_columns("outputs", &cfg.outputs, &dataset.columns, &mut errors);
    for (i, o) in cfg.outputs.iter().enumerate() {
        if cfg.inputs.contains(o) {
            errors.push(FieldError::new(
                format!("outputs[{i}]"),
                format!("{o:?} is also an input"),
            ));
        }
    }
    let base = spec::base(cfg, &mut errors);
    if let Some(name) = &cfg.name
        && let Some(p) = crate::names::name_problem(name)
    {
        errors.push(FieldError::new("name", p));
    }
    if !errors.is_empty() {
        return Err(CoreError::Invalid(errors));
    }

    let all_tasks = store.tasks(&dataset.id).await?;
    let tasks: Vec<&Task> = match &cfg.tasks {
        None => all_tasks
            .iter()
            .filter(|t| t.observation_count > 0)
            .collect(),
        Some(names) => {
            let mut chosen = Vec::new();
            if names.is_empty() {
                errors.push(FieldError::new("tasks", "must name at least one task"));
            }
            for (i, n) in names.iter().enumerate() {
                match all_tasks.iter().find(|t| &t.name == n) {
                    None => errors.push(FieldError::new(
                        format!("tasks[{i}]"),
                        format!("unknown task {n:?}"),
                    )),
                    Some(t) if t.observation_count == 0 => errors.push(FieldError::new(
                        format!("tasks[{i}]"),
                        format!("task {n:?} has no rows"),
                    )),
                    Some(t) if chosen.iter().any(|c: &&Task| c.id == t.id) => {
                        errors.push(FieldError::new(format!("tasks[{i}]"), "duplicate task"))
                    }
                    Some(t) => chosen.push(t),
                }
            }
            chosen
        }
    };
    if let TaskSimilarityConfig::FreeForm {
        rank: Some(rank), ..
    } = &cfg.task_similarity
        && cfg.kind == ModelKind::Multitask
        && *rank > tasks.len().max(1)
    {
        // The engine's bound (`mtgp_gp` params): `W` has at most one column per task.
        errors.push(FieldError::new(
            "task_similarity.rank",
            format!("must be at most the number of tasks ({})", tasks.len()),
        ));
    }
    if errors.is_empty() && tasks.is_empty() {
        errors.push(FieldError::new(
            "dataset",
            "the dataset has no observations",
        ));
    }
    if !errors.is_empty() {
        return Err(CoreError::Invalid(errors));
    }

    let index: HashMap<&str, usize> = tasks
        .iter()
        .enumerate()
        .map(|(i, t)| (t.name.as_str(), i))
        .collect();
    let observations: Vec<Observation> = store.all_observations(&dataset.id).await?;
    let sel = Selection {
        rows: observations
            .iter()
            .filter_map(|o| {
                index
                    .get(o.task.as_str())
                    .map(|&t| (t, o.values.as_slice()))
            })
            .collect(),
        tasks,
    };
    let col = |name: &String| dataset.columns.iter().position(|c| c == name).unwrap_or(0);
    let input_cols: Vec<usize> = cfg.inputs.iter().map(col).collect();
    let spec = spec::finish(store, cfg, base, &sel).await?;
    let attributes = spec::descriptor_attributes(cfg, &sel)?;

    let mut outputs = BTreeMap::new();
    for output in &cfg.outputs {
        let data = training_data(&sel, &input_cols, col(output), attributes.clone())?;
        // Rows added by adaptation may leave an output out, so a task can have none of its
        // values; only `descriptors` predicts a task without rows.
        let zero_shot = cfg.kind == ModelKind::Multitask
            && matches!(
                cfg.task_similarity,
                TaskSimilarityConfig::Descriptors { .. }
            );
        if let Some(t) = data.rows_per_task().iter().position(|&c| c == 0)
            && !zero_shot
        {
            return Err(CoreError::invalid(
                "tasks",
                format!(
                    "task {:?} has no row with a value of output {output:?}; leave it out of \"tasks\"",
                    data.task_names()[t]
                ),
            ));
        }
        let mut spec = spec.clone();
        spec.options.initial = hyperparameters::initial_hyperparameters(cfg, output, &data)?;
        if !spec.options.optimize && spec.options.initial.is_none() {
            return Err(CoreError::invalid(
                format!("hyperparameters.{output}"),
                "required when optimize is false",
            ));
        }
        outputs.insert(output.clone(), OutputSnapshot { spec, data });
    }
    Ok((
        dataset.id,
        TrainingSnapshot {
            inputs: cfg.inputs.clone(),
            outputs,
            shared_features: matches!(
                cfg.task_similarity,
                TaskSimilarityConfig::Features { shared: true, .. }
            ),
        },
    ))
}
