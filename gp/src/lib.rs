//! Multi-task Gaussian processes (Bonilla et al. 2007) for learning one model of a compliant robot
//! across the loads it lifts: every load is a task.
//!
//! The crate is pure: no I/O, no async, no global state. Its API is concrete `f64`.
//!
//! * [`TrainingData`] holds the rows of one output: inputs, task index, output value.
//! * [`ModelSpec`] says what to fit: kind, data kernel, task similarity, noise, objective.
//! * [`fit`] optimizes the hyperparameters (L-BFGS, seeded restarts) and returns a [`FittedModel`],
//!   a serializable description from which [`FittedModel::posterior`] rebuilds the factor exactly.
//! * [`Posterior`] predicts (mean, latent and noisy variance, full covariance), adapts to a new task
//!   from a few rows against the cached factor, and conditions on appended rows.
//! * [`nll`] and [`rmse`] score held-out rows.
//!
//! Units: a [`FittedModel`] stores rows and hyperparameters in original units and the
//! [`Normalization`] constants; the GP itself works in normalized units (see `normalize.rs`), and
//! every prediction and reported hyperparameter is mapped back.
#![warn(missing_docs)]

pub mod adapt;
pub mod covariance;
pub mod data;
pub mod error;
mod extend;
mod factored;
mod fit;
pub mod folds;
pub mod hyper;
pub mod kernel;
mod lower;
pub mod metrics;
pub mod model;
pub mod normalize;
pub mod objective;
pub mod optimize;
pub mod params;
pub mod predict;
mod schur;
pub mod spec;

pub use adapt::{AdaptOptions, AdaptReport, Adapted, NewTask};
pub use data::TrainingData;
pub use error::GpError;
pub use hyper::{Hyperparameters, ModelHyperparameters};
pub use metrics::{nll, rmse};
pub use model::{Fit, FitReport, FittedModel, Progress, RestartReport, fit};
pub use normalize::Normalization;
pub use predict::{Posterior, PredictOptions, Prediction};
pub use spec::{
    DataKernel, FitOptions, FreeFormParametrization, ModelKind, ModelSpec, NoiseModel, Objective,
    TaskSimilarity,
};
