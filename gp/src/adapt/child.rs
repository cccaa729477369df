//! The child of an adaptation or a conditioning: the parent's description with the new rows (and
//! task), and its posterior, whose factor is the parent's extended by the new rows
//! (docs/design.md §1.8, "The child").

use crate::error::GpError;
use crate::factor::Border;
use crate::hyperparameters::ModelHyperparameters;
use crate::model::{FittedModel, Part};
use crate::predict::Posterior;
use crate::spec::TaskSimilarity;
use crate::training_data::TrainingData;

/// A new task to add with its rows.
pub(super) struct NewTaskParts {
    pub name: String,
    pub attributes: Vec<f64>,
    /// Its task features (None when the kernel has none).
    pub features: Option<Vec<f64>>,
}

/// The new rows and the extension of part `part`'s factor.
pub(super) struct Extension<'a> {
    pub part: usize,
    /// The model's task index of the rows (for a new task: the parent's task count).
    pub task: usize,
    pub new_task: Option<NewTaskParts>,
    /// Original units, row-major `k × D`.
    pub inputs: &'a [f64],
    pub outputs: &'a [f64],
    /// The new rows' blocks of the part's factor.
    pub border: Border,
}

/// The child model's description.
pub(super) fn child_model(
    parent: &FittedModel,
    ext: &Extension<'_>,
) -> Result<FittedModel, GpError> {
    let data = parent.data();
    let k = ext.outputs.len();
    let mut inputs = data.inputs().to_vec();
    inputs.extend_from_slice(ext.inputs);
    let mut tasks = data.tasks().to_vec();
    tasks.extend(std::iter::repeat_n(ext.task, k));
    let mut outputs = data.outputs().to_vec();
    outputs.extend_from_slice(ext.outputs);
    let mut names = data.task_names().to_vec();
    let mut attributes = data.task_attributes().to_vec();
    let mut spec = parent.spec().clone();
    let mut hyperparameters = parent.hyperparameters().clone();
    if let Some(new) = &ext.new_task {
        names.push(new.name.clone());
        if !attributes.is_empty() {
            attributes.push(new.attributes.clone());
        }
        if let ModelHyperparameters::Shared(h) = &mut hyperparameters {
            if let (Some(all), Some(f)) = (&mut h.task_features, &new.features) {
                all.push(f.clone());
            }
            // The new task borrows the shared noise (its few rows cannot estimate their own).
            let shared = h.noise_variance;
            if let Some(v) = &mut h.task_noise_variances {
                v.push(shared);
            }
        }
        if let (TaskSimilarity::FixedFeatures { features }, Some(f)) =
            (&mut spec.task_similarity, &new.features)
        {
            features.push(f.clone());
        }
    }
    let data = TrainingData::new(inputs, data.dim(), tasks, outputs, names, attributes)?;
    Ok(FittedModel::from_parts(
        spec,
        data,
        parent.normalization().clone(),
        hyperparameters,
    ))
}

/// The child model and its posterior, whose factor is the parent's extended by the new rows.
pub(super) fn child(
    parent: &Posterior,
    ext: Extension<'_>,
) -> Result<(FittedModel, Posterior), GpError> {
    let model = child_model(parent.model(), &ext)?;
    let Part { spec, data, .. } = model.parts()?.swap_remove(ext.part);
    let h = model.part_hyperparameters()?.swap_remove(ext.part);
    let extended = parent.parts()[ext.part].extended(spec, data, h, &ext.border);
    // Clone the other parts only: the extended one replaces its parent's n × n factor.
    let mut extended = Some(extended);
    let parts = (0..parent.parts().len())
        .map(|i| match i == ext.part {
            true => extended.take().expect("one extended part"),
            false => parent.parts()[i].clone(),
        })
        .collect();
    let posterior = Posterior::from_parts(model.clone(), parts, parent.parallelism());
    Ok((model, posterior))
}
