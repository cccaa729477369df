//! Multi-task Gaussian processes (Bonilla et al. 2007) for learning one model of a compliant robot
//! across the loads it lifts: every load is a task. The equations are in docs/design.md §1.
//!
//! The crate is pure: no I/O, no async, no global state, and no thread it was not handed. Its API
//! is concrete `f64`.
//!
//! * [`TrainingData`] holds the rows of one output: inputs, task index, output value.
//! * [`ModelSpec`] says what to fit: kind, data kernel, task similarity, noise, objective.
//! * [`fit`] optimizes the hyperparameters (L-BFGS, seeded restarts) and returns a [`FittedModel`],
//!   a serializable description from which [`FittedModel::posterior`] rebuilds the factor exactly.
//! * [`Posterior`] predicts (mean, latent and noisy variance, full covariance) for a [`TaskId`] it
//!   resolved from a name, adapts to a new task from a few rows against the cached factor, and
//!   conditions on appended rows.
//! * [`Parallelism`], [`InverseSplit`] and [`HelperThread`]: the threads the caller lends to the
//!   dense work of fitting and factoring, and to a prediction of a few points.
//! * [`suggest`] picks which inputs to measure next for a task, from each output's
//!   [`CandidatePosterior`].
//! * [`fit_shared`] fits several outputs with one set of task features for all
//!   ([`SharedProblem`] is their joint objective).
//! * [`nll`] and [`rmse`] score held-out rows.
//!
//! Units: a [`FittedModel`] stores rows and hyperparameters in original units and the
//! [`Normalization`] constants; the GP itself works in normalized units (docs/design.md §1.7), and
//! every prediction and reported hyperparameter is mapped back.
#![warn(missing_docs)]

mod adapt;
mod covariance;
mod error;
mod factor;
mod fit;
mod folds;
mod hyperparameters;
mod kernel;
mod kronecker;
mod layout;
mod metrics;
mod model;
mod normalize;
mod objective;
mod optimize;
mod packed;
mod parallelism;
mod predict;
mod shared_features;
pub mod spec;
mod suggest;
#[cfg(feature = "testkit")]
pub mod testkit;
mod training_data;

pub use adapt::{AdaptOptions, AdaptReport, Adapted, NewTask};
pub use error::GpError;
pub use fit::{
    Fit, FitReport, GridReport, InferenceReport, Progress, RestartReport, Screening, fit,
};
pub use hyperparameters::{Hyperparameters, ModelHyperparameters};
pub use metrics::{nll, rmse};
pub use model::FittedModel;
pub use normalize::Normalization;
pub use parallelism::{HelperThread, InverseSplit, Parallelism};
pub use predict::{Posterior, PredictOptions, Prediction, TaskId};
pub use shared_features::{SharedProblem, fit_shared};
pub use spec::{
    DataKernel, FitOptions, FreeFormParametrization, ModelKind, ModelSpec, NoiseModel, Objective,
    TaskSimilarity,
};
pub use suggest::{
    CandidatePosterior, Criterion, Pick, Standing, SuggestTask, Suggestion, suggest,
};
pub use training_data::TrainingData;
