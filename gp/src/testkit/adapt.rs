//! The adaptation tests' fixtures: a parent fitted on three tasks of a four-task set with (some
//! of) the fourth task's rows as the new task, and the parent's rows with a new task's appended,
//! for models built from scratch to compare a child against.

use super::synthetic::{data, hyper, model_spec};
use crate::adapt::NewTask;
use crate::hyperparameters::{Hyperparameters, ModelHyperparameters};
use crate::model::FittedModel;
use crate::spec::ModelKind;
use crate::training_data::TrainingData;

/// A parent on tasks 0..3 of a 4-task set, and the rows of task 3 as the new task.
pub fn parent_and_new(normalize: bool, k: usize) -> (FittedModel, NewTask, TrainingData) {
    parent_and_new_with(data(4, 14, 2, 21), normalize, k, hyper(3, 2))
}

/// [`parent_and_new`] on the rows `all` (of four tasks) with the parent's hyperparameters `h`.
pub fn parent_and_new_with(
    all: TrainingData,
    normalize: bool,
    k: usize,
    h: Hyperparameters,
) -> (FittedModel, NewTask, TrainingData) {
    let old: Vec<usize> = (0..all.len()).filter(|&i| all.tasks()[i] < 3).collect();
    let new: Vec<usize> = (0..all.len())
        .filter(|&i| all.tasks()[i] == 3)
        .take(k)
        .collect();
    let pick = |idx: &[usize]| -> (Vec<f64>, Vec<f64>) {
        (
            idx.iter().flat_map(|&i| all.input(i).to_vec()).collect(),
            idx.iter().map(|&i| all.outputs()[i]).collect(),
        )
    };
    let (xo, yo) = pick(&old);
    let old_data = TrainingData::new(
        xo,
        2,
        old.iter().map(|&i| all.tasks()[i]).collect(),
        yo,
        all.task_names()[..3].to_vec(),
        vec![],
    )
    .unwrap();
    let model = FittedModel::new(
        model_spec(ModelKind::Multitask, normalize),
        old_data.clone(),
        ModelHyperparameters::Shared(h),
    )
    .unwrap();
    let (xn, yn) = pick(&new);
    let task = NewTask {
        name: "new".into(),
        attributes: vec![],
        inputs: xn,
        outputs: yn,
    };
    (model, task, old_data)
}

/// The parent's rows followed by `task`'s as a new task.
pub fn all_rows(model: &FittedModel, task: &NewTask) -> TrainingData {
    let old = model.data();
    let dim = old.dim();
    let mut inputs: Vec<f64> = (0..old.len()).flat_map(|i| old.input(i).to_vec()).collect();
    inputs.extend(&task.inputs);
    let mut tasks = old.tasks().to_vec();
    tasks.extend(std::iter::repeat_n(old.task_count(), task.outputs.len()));
    let mut outputs = old.outputs().to_vec();
    outputs.extend(&task.outputs);
    let mut names = old.task_names().to_vec();
    names.push(task.name.clone());
    TrainingData::new(inputs, dim, tasks, outputs, names, vec![]).unwrap()
}
