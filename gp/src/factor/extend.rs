//! The child of an adaptation or a conditioning: the parent's description with the new rows (and
//! task), and the parent's factor extended by the new rows without refactoring (block Cholesky:
//! `L21 = K_no L_ooᵀ⁻¹`, `L22 = chol(K_nn + σ² I − L21 L21ᵀ)`). (Owner: model work.)

use std::sync::{Arc, OnceLock};

use faer::Mat;

use crate::factored::{Factored, with_frozen_features};
use crate::kernel::data::scale_inputs;
use crate::lower::LowerFactor;
use crate::predict::inverse::PendingExtension;
use crate::{FittedModel, GpError, ModelHyperparameters, Posterior, TaskSimilarity, TrainingData};

/// A new task to add with its rows.
pub(crate) struct NewTaskParts {
    pub name: String,
    pub attributes: Vec<f64>,
    /// Its task features (None when the kernel has none).
    pub features: Option<Vec<f64>>,
}

/// The new rows and the extension of part `part`'s factor.
pub(crate) struct Extension<'a> {
    pub part: usize,
    /// The model's task index of the rows (for a new task: the parent's task count).
    pub task: usize,
    pub new_task: Option<NewTaskParts>,
    /// Original units, row-major `k × D`.
    pub inputs: &'a [f64],
    pub outputs: &'a [f64],
    /// The new task's task-kernel row and self-similarity (new task only).
    pub c: Vec<f64>,
    pub c_self: f64,
    /// `V = L⁻¹ K_on` (`n × k`) and `L22` (`k × k`).
    pub v: Mat<f64>,
    pub l22: Mat<f64>,
}

/// The child model's description.
pub(crate) fn child_model(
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
pub(crate) fn child(
    parent: &Posterior,
    ext: Extension<'_>,
) -> Result<(FittedModel, Posterior), GpError> {
    let model = child_model(parent.model(), &ext)?;
    let old = &parent.parts()[ext.part];
    let crate::model::Part { spec, data, .. } = model.parts()?.swap_remove(ext.part);
    let h = with_frozen_features(&spec, model.part_hyperparameters()?.swap_remove(ext.part));
    // The parent's factor bordered by the new rows, not copied (see `lower.rs`).
    let l = LowerFactor::bordered(old.l.clone(), ext.v.clone(), ext.l22.clone());
    let task_matrix = if ext.new_task.is_some() {
        let m = old.task_matrix.nrows();
        Mat::from_fn(m + 1, m + 1, |a, b| match (a == m, b == m) {
            (false, false) => old.task_matrix[(a, b)],
            (true, true) => ext.c_self,
            (true, false) => ext.c[b],
            (false, true) => ext.c[a],
        })
    } else {
        old.task_matrix.clone()
    };
    let alpha = l.solve_k(data.outputs());
    let counts = data.rows_per_task();
    let scaled = scale_inputs(spec.kernel, &h.lengthscales, data.inputs(), data.dim());
    let extended = Factored {
        spec,
        data,
        h,
        counts,
        task_matrix,
        l,
        alpha,
        scaled,
        jitter: old.jitter,
        // The parent's inverse, when it has one, extends at `O(n²k)` on the child's first
        // prediction; otherwise the child inverts its own factor then.
        inverse: OnceLock::new(),
        pending: old.inverse.get().map(|parent| {
            Arc::new(PendingExtension {
                parent: parent.clone(),
                v: ext.v.clone(),
                l22: ext.l22.clone(),
            })
        }),
    };
    // Clone the other parts only: the extended one replaces its parent's n × n factor.
    let mut extended = Some(extended);
    let parts = (0..parent.parts().len())
        .map(|i| match i == ext.part {
            true => extended.take().expect("one extended part"),
            false => parent.parts()[i].clone(),
        })
        .collect();
    let posterior = Posterior::from_parts(model.clone(), parts);
    Ok((model, posterior))
}
