//! The predictions of every output of a loaded model, on the calling thread: off the runtime,
//! except a prediction too cheap for a hand-off (`batch::tiny`).

use mtgp_gp::{PredictOptions, TaskId};

use super::Predictions;
use crate::CoreResult;
use crate::loaded::LoadedModel;

/// Task `task` (every output shares its id) at row-major `points`.
pub(super) fn known(
    model: &LoadedModel,
    task: TaskId,
    points: &[f64],
    options: PredictOptions<'_>,
) -> CoreResult<Predictions> {
    model
        .outputs()
        .iter()
        .map(|(name, post)| Ok((name.clone(), post.predict(task, points, options)?)))
        .collect()
}

/// A task of none of the outputs, from its attributes (`descriptors` models).
pub(super) fn unseen(
    model: &LoadedModel,
    attributes: &[f64],
    points: &[f64],
    options: PredictOptions<'_>,
) -> CoreResult<Predictions> {
    model
        .outputs()
        .iter()
        .map(|(name, post)| {
            Ok((
                name.clone(),
                post.predict_attributes(attributes, points, options)?,
            ))
        })
        .collect()
}
