//! Named hyperparameters <-> the optimizer's flat vector `θ` (log space for positive values),
//! with bounds, and fixed-or-free per parameter (docs/design.md §1.6).
//!
//! Every parameter of a layout is an *entry* with a name, bounds and a base value. `θ` holds the
//! free entries in layout order; fixed entries take their base value (`fixed_features` fixes all
//! task features at the given ones; [`Layout::fix`] fixes any others).
//!
//! | name | meaning | θ-space bounds (normalized units) |
//! | --- | --- | --- |
//! | `log_signal_variance` | `log σ_f²` | `σ_f² ∈ [1e-6, 1e6]` |
//! | `log_lengthscale[d]` | `log l_d` (`se`: one) | `l ∈ [1e-4, 1e4]` |
//! | `log_noise_variance` | `log σ_n²` (per-task noise: only if some task borrows it) | `[1e-10, 1e2]` |
//! | `log_task_noise_variance[t]` | `log σ²_t`, tasks with ≥ `PER_TASK_NOISE_MIN_ROWS` rows | `[1e-10, 1e2]` |
//! | `task_feature[p][k]` | `φ_p[k]` (`features`, `fixed_features`, `descriptors` extras) | `[-10, 10]` |
//! | `task_factor[p][k]` | `W[p,k]` of `B = WWᵀ + diag κ` | `[-10, 10]` |
//! | `log_task_diagonal[p]` | `log κ_p` | `κ ∈ [1e-8, 1e2]` |
//! | `task_covariance_raw[p][q]` | raw `S[p,q]`, `p ≤ q`, of `nearest_spd` | `[-100, 100]` |
//! | `log_descriptor_lengthscale[a]` | `log ρ_a` | `ρ_a/range_a ∈ [1e-3, 1e3]` |
//!
//! The bounds are generous but finite so an optimizer cannot run off to ±∞; `range_a` is the
//! spread of attribute `a` over the tasks (1 when all tasks share one value).

mod build;
mod convert;

use crate::error::GpError;
use crate::hyperparameters::Hyperparameters;
use crate::spec::{DataKernel, ModelSpec};
use crate::training_data::TrainingData;

pub(crate) use convert::Values;

/// `σ_f²` bounds.
pub const SIGNAL_VARIANCE_BOUNDS: (f64, f64) = (1e-6, 1e6);
/// Length-scale bounds (inputs in normalized units).
pub const LENGTHSCALE_BOUNDS: (f64, f64) = (1e-4, 1e4);
/// Noise-variance bounds (shared and per task).
pub const NOISE_VARIANCE_BOUNDS: (f64, f64) = (1e-10, 1e2);
/// `|φ_p[k]| ≤` this.
pub const TASK_FEATURE_BOUND: f64 = 10.0;
/// `|W[p,k]| ≤` this.
pub const TASK_FACTOR_BOUND: f64 = 10.0;
/// `κ_p` bounds.
pub const TASK_DIAGONAL_BOUNDS: (f64, f64) = (1e-8, 1e2);
/// `|S[p,q]| ≤` this for the raw `nearest_spd` entries.
pub const TASK_RAW_BOUND: f64 = 100.0;
/// `ρ_a` lies within this factor of the attribute's range either way.
pub const DESCRIPTOR_LENGTHSCALE_RATIO: f64 = 1e3;

/// What a single entry of the layout stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Role {
    Signal,
    Lengthscale(usize),
    Noise,
    TaskNoise(usize),
    Feature(usize, usize),
    Factor(usize, usize),
    Diagonal(usize),
    Raw(usize, usize),
    Descriptor(usize),
}

/// The task kernel as the layout parametrizes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TaskForm {
    /// `pooled` (and each GP of `independent`): `K_t` all ones.
    Ones,
    /// `features` / `fixed_features`: `exp(-½‖φ_p − φ_q‖²)`.
    Features { dim: usize },
    /// `free_form` Cholesky: `B = WWᵀ + diag κ`, `W ∈ R^{M×rank}`.
    Cholesky { rank: usize },
    /// `free_form` nearest SPD of raw symmetric entries.
    NearestSpd,
    /// SE over attributes times optional extra features.
    Descriptors { attributes: usize, extra: usize },
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Entry {
    pub(crate) role: Role,
    pub(crate) bounds: (f64, f64),
    pub(crate) free: bool,
    /// The value used when fixed (θ space).
    pub(crate) base: f64,
    /// The default start (θ space).
    pub(crate) default: f64,
}

/// The layout of `θ` for one GP of a given spec on given (normalized) data.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub(crate) entries: Vec<Entry>,
    pub(crate) kernel: DataKernel,
    pub(crate) task: TaskForm,
    pub(crate) dim: usize,
    pub(crate) task_count: usize,
    pub(crate) per_task_noise: bool,
    /// Per task: its rows use the shared `σ_n²` (always true under shared noise).
    pub(crate) borrows_shared_noise: Vec<bool>,
}

impl Layout {
    /// The layout for `spec` on `data` (one GP: for `independent`, call it per task's data; it is
    /// laid out as `pooled`). Errors on a spec the data cannot support (e.g. `descriptors`
    /// without task attributes, `fixed_features` of the wrong shape, a rank above `M`).
    pub fn new(spec: &ModelSpec, data: &TrainingData) -> Result<Self, GpError> {
        build::layout(spec, data)
    }
    /// Number of free entries of `θ`.
    pub fn len(&self) -> usize {
        self.entries.iter().filter(|e| e.free).count()
    }
    /// Whether `θ` is empty (everything fixed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// `(lower, upper)` per entry of `θ`.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        self.free_entries().map(|e| e.bounds).collect()
    }
    /// `θ` of the given hyperparameters (clamped into the bounds). Missing optional parts
    /// (task features, task covariance, ...) take their defaults.
    pub fn to_theta(&self, h: &Hyperparameters) -> Result<Vec<f64>, GpError> {
        let full = convert::full_from_hyperparameters(self, h)?;
        Ok(self
            .entries
            .iter()
            .zip(full)
            .filter(|(e, _)| e.free)
            .map(|(e, v)| v.clamp(e.bounds.0, e.bounds.1))
            .collect())
    }
    /// The hyperparameters at `θ` (fixed parameters filled in): the inverse of
    /// [`Layout::to_theta`], after which it is named.
    #[track_caller]
    #[allow(clippy::wrong_self_convention)]
    pub fn from_theta(&self, theta: &[f64]) -> Hyperparameters {
        self.values(&self.full(theta)).hyperparameters(self)
    }
    /// Sensible defaults for normalized data (the first restart's start when none is given):
    /// `σ_f² = 1`, `l = 1`, `σ_n² = 0.01`, distinct small task features, `B = ½(11ᵀ + I)`,
    /// descriptor length scales equal to the attribute ranges.
    pub fn default_hyperparameters(&self) -> Hyperparameters {
        let full: Vec<f64> = self
            .entries
            .iter()
            .map(|e| if e.free { e.default } else { e.base })
            .collect();
        self.values(&full).hyperparameters(self)
    }
    /// Every entry's θ-space value (free ones from `theta`, fixed ones from their base).
    #[track_caller]
    pub(crate) fn full(&self, theta: &[f64]) -> Vec<f64> {
        assert_eq!(theta.len(), self.len(), "θ has the wrong length");
        let mut it = theta.iter();
        self.entries
            .iter()
            .map(|e| match e.free {
                true => *it.next().expect("length checked"),
                false => e.base,
            })
            .collect()
    }
    /// Decodes a full θ-space vector.
    pub(crate) fn values(&self, full: &[f64]) -> Values {
        convert::values(self, full)
    }
    fn free_entries(&self) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(|e| e.free)
    }
}

/// Entries by name (the names of the module docs' table), for fixing and freeing them.
#[cfg(feature = "testkit")]
impl Layout {
    /// A name per entry of `θ`, e.g. `log_lengthscale[0]`, `task_feature[2][1]`.
    pub fn names(&self) -> Vec<String> {
        self.free_entries().map(|e| e.role.name()).collect()
    }
    /// The names of all entries, free and fixed.
    pub fn all_names(&self) -> Vec<String> {
        self.entries.iter().map(|e| e.role.name()).collect()
    }
    /// Fixes every entry called `name` or inside the group `name` (e.g. `task_feature` or
    /// `task_feature[3]` fixes those features) at its base value; returns how many it fixed.
    pub fn fix(&mut self, name: &str) -> Result<usize, GpError> {
        self.set_free(name, false)
    }
    /// Frees entries as [`Layout::fix`] fixes them.
    pub fn free(&mut self, name: &str) -> Result<usize, GpError> {
        self.set_free(name, true)
    }
    /// Sets the base values (used by fixed entries) from `h`.
    pub fn set_values(&mut self, h: &Hyperparameters) -> Result<(), GpError> {
        let full = convert::full_from_hyperparameters(self, h)?;
        for (e, v) in self.entries.iter_mut().zip(full) {
            e.base = v.clamp(e.bounds.0, e.bounds.1);
        }
        Ok(())
    }
    fn set_free(&mut self, name: &str, free: bool) -> Result<usize, GpError> {
        let group = format!("{name}[");
        let mut count = 0;
        for e in &mut self.entries {
            let own = e.role.name();
            if own == name || own.starts_with(&group) {
                e.free = free;
                count += 1;
            }
        }
        if count == 0 {
            return Err(GpError::InvalidSpec {
                field: "hyperparameters".into(),
                message: format!("no hyperparameter called {name:?}"),
            });
        }
        Ok(count)
    }
}

#[cfg(feature = "testkit")]
impl Role {
    fn name(self) -> String {
        match self {
            Role::Signal => "log_signal_variance".into(),
            Role::Lengthscale(d) => format!("log_lengthscale[{d}]"),
            Role::Noise => "log_noise_variance".into(),
            Role::TaskNoise(t) => format!("log_task_noise_variance[{t}]"),
            Role::Feature(p, k) => format!("task_feature[{p}][{k}]"),
            Role::Factor(p, k) => format!("task_factor[{p}][{k}]"),
            Role::Diagonal(p) => format!("log_task_diagonal[{p}]"),
            Role::Raw(p, q) => format!("task_covariance_raw[{p}][{q}]"),
            Role::Descriptor(a) => format!("log_descriptor_lengthscale[{a}]"),
        }
    }
}
