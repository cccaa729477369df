//! Adaptation to a new task from a few rows against the cached factor (Schur complement), and
//! plain conditioning on appended rows. (Owner: model work.)

use crate::{FittedModel, GpError, Posterior};

/// The rows of a task to add, original units.
#[derive(Debug, Clone, PartialEq)]
pub struct NewTask {
    /// The task's name (new for [`Posterior::adapt`], known or new for [`Posterior::condition`]).
    pub name: String,
    /// Its attributes (for `descriptors`; empty otherwise).
    pub attributes: Vec<f64>,
    /// Row-major `k × D` inputs.
    pub inputs: Vec<f64>,
    /// `k` outputs.
    pub outputs: Vec<f64>,
}

/// How to adapt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdaptOptions {
    /// Optimize the new task's features (true) or only condition with a default placement (false).
    pub optimize: bool,
    /// Starts for the new task's features (near each known task's features, then random).
    pub restarts: usize,
    /// Seed for the random starts.
    pub seed: u64,
    /// L-BFGS iterations per start.
    pub max_iterations: usize,
}

impl Default for AdaptOptions {
    fn default() -> Self {
        Self {
            optimize: true,
            restarts: 8,
            seed: 0,
            max_iterations: 100,
        }
    }
}

/// What adaptation found.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptReport {
    /// `log p(y_new | y_old)` at the chosen features (normalized units).
    pub objective: f64,
    /// The starts tried.
    pub starts: usize,
}

/// The child model.
#[derive(Debug, Clone)]
pub struct Adapted {
    /// The child's description (parent's rows plus the new ones).
    pub model: FittedModel,
    /// The child's posterior, its factor the parent's extended by the new rows.
    pub posterior: Posterior,
    /// What the optimization found.
    pub report: AdaptReport,
}

impl Posterior {
    /// Adds a new task from its rows: optimizes only its features on `log p(y_new | y_old)`.
    pub fn adapt(&self, _task: NewTask, _options: AdaptOptions) -> Result<Adapted, GpError> {
        todo!()
    }
    /// Appends rows to a known task without re-optimizing anything.
    pub fn condition(
        &self,
        _task: usize,
        _inputs: &[f64],
        _outputs: &[f64],
    ) -> Result<Adapted, GpError> {
        todo!()
    }
}
