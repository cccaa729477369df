//! The crate's internals and the synthetic problems its tests and benchmarks share, compiled with
//! the `testkit` feature only (the crate's own tests and benchmarks enable it).
//!
//! * [`synthetic`]: seeded multi-task data sets, the task similarities and specs of the kernel
//!   battery, and hyperparameters to build models at;
//! * [`dense`]: a naive dense GP from the formulas of docs/design.md §1.3 with an explicit (LU)
//!   inverse, independent of the crate's factored path;
//! * [`gradients`]: central finite differences of an objective and their comparison;
//! * [`adapt`]: a parent model and a new task to adapt it to;
//! * the internals the tests reach: [`covariance`], [`objective`], [`optimize`], [`folds`],
//!   [`Layout`], the nearest SPD matrix, the adaptation objective;
//! * the thread settings tuned for two cores, with which the benchmarks run and the tests of the
//!   threaded paths check them.

pub mod adapt;
pub mod dense;
pub mod gradients;
pub mod synthetic;

pub use crate::kernel::nearest_spd::{NEAREST_SPD_FLOOR, nearest_spd};
pub use crate::layout::Layout;

use std::sync::atomic::AtomicBool;

use crate::adapt::{NewTask, NewTaskObjective};
use crate::error::GpError;
use crate::fit::{Fit, fit};
use crate::model::FittedModel;
use crate::parallelism::{HelperThread, InverseSplit, Parallelism};
use crate::predict::{Posterior, TaskId};
use crate::spec::ModelSpec;
use crate::training_data::TrainingData;

/// The training covariance, its pieces and its factorization.
pub mod covariance {
    pub use crate::covariance::{
        Cholesky, JITTER_START, cholesky, data_cross, diagonal, task_matrix, task_noise,
        train_covariance,
    };
}

/// The objectives and their gradients.
pub mod objective {
    pub use crate::objective::{
        Evaluation, PathCounts, Structure, Workspace, evaluate, evaluate_in,
    };
}

/// L-BFGS in a box and the seeded restarts of a fit.
pub mod optimize {
    pub use crate::fit::restarts::{
        Restart, START_SPREAD, Tracker, best_first, maximize_restarts, starts,
    };
    pub use crate::optimize::{Outcome, Settings, Stop, Tolerance, maximize};
}

/// `model`'s posterior with the rule for when a grid is used.
pub fn posterior_with_structure(
    model: &FittedModel,
    structure: crate::kronecker::Structure,
) -> Result<Posterior, GpError> {
    model.posterior_structured(Parallelism::SEQUENTIAL, structure)
}

/// Cross-validation folds.
pub mod folds {
    pub use crate::folds::assign;
}

/// Two threads for dense matrices from 700 rows: faster on a two-core machine with a core to
/// spare, slower below.
pub fn two_cores() -> Parallelism {
    Parallelism::rayon(2, 700)
}

/// A few-point prediction read in two halves with `helper` for factors from 640 rows.
pub fn helper_split(helper: &HelperThread) -> InverseSplit<'_> {
    InverseSplit::Helper {
        helper,
        min_rows: 640,
    }
}

/// A few-point prediction read in two halves on rayon's pool for factors from 640 rows.
pub const RAYON_SPLIT: InverseSplit<'static> = InverseSplit::Rayon { min_rows: 640 };

/// [`fit`] on the calling thread, without progress reports or a way to cancel.
pub fn quiet_fit(data: TrainingData, spec: &ModelSpec) -> Result<Fit, GpError> {
    fit(
        data,
        spec,
        Parallelism::SEQUENTIAL,
        &mut |_| {},
        &AtomicBool::new(false),
    )
}

/// The task of `posterior` with index `index` in its model's task names.
#[track_caller]
pub fn task_id(posterior: &Posterior, index: usize) -> TaskId {
    let name = &posterior.model().data().task_names()[index];
    posterior.task(name).expect("a task of the model")
}

/// `log p(y_new | y_old)` (normalized units) of `task`'s rows were it a new task with features
/// `features`, and its gradient with respect to them: the objective [`Posterior::adapt`]
/// maximizes.
pub fn adapt_objective(
    posterior: &Posterior,
    task: &NewTask,
    features: &[f64],
) -> Result<(f64, Vec<f64>), GpError> {
    NewTaskObjective::new(posterior, task)?.evaluate(features)
}
