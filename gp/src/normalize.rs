//! Output standardization and per-column input scaling; predictions and reported hyperparameters
//! are mapped back to original units.
//!
//! docs/design.md §1.7: the GP is fitted to `ỹ = (y − μ_y)/s_y` on inputs
//! `x̃_d = (x_d − o_d)/s_d`. A kernel on `x̃` with length scale `l̃_d` is the same kernel on `x` with
//! `l_d = l̃_d·s_d`; a covariance `C̃` of `ỹ` is `C = s_y²·C̃` of `y` (signal and noise variances);
//! task features, task covariances `B` (which multiply `σ_f² k_x`) and attribute length scales are
//! unitless or in attribute units and do not change. With `normalize: false` all constants are the
//! identity, so the GP is exactly the zero-mean GP on the raw numbers.

use serde::{Deserialize, Serialize};

use crate::error::GpError;
use crate::hyperparameters::Hyperparameters;
use crate::spec::DataKernel;
use crate::training_data::TrainingData;

/// The constants that map original units to the normalized units the GP is fitted in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Output mean subtracted (0 when not normalizing).
    pub output_mean: f64,
    /// Output scale divided by (1 when not normalizing).
    pub output_scale: f64,
    /// Per-input offset subtracted.
    pub input_offset: Vec<f64>,
    /// Per-input scale divided by.
    pub input_scale: Vec<f64>,
}

/// A spread below this, relative to the largest magnitude of the values, counts as zero: the
/// column or the outputs are constant, and dividing by it would only amplify rounding. Relative
/// to the values alone (not to `1 + |mean|`), so data in units of 1e-12 is standardized like data
/// in units of 1.
const MIN_RELATIVE_SPREAD: f64 = 1e-12;

/// Mean and population standard deviation. When the SD is (numerically) zero the scale is the
/// magnitude of the constant (1 for zeros): the normalized values are then 0, and a unit change
/// means the same thing at every magnitude.
/// Returns `(mean, scale, constant)`.
fn mean_and_scale(values: impl Iterator<Item = f64> + Clone) -> (f64, f64, bool) {
    let count = values.clone().count().max(1) as f64;
    let mean = values.clone().sum::<f64>() / count;
    let magnitude = values.clone().fold(0.0_f64, |m, v| m.max(v.abs()));
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / count;
    let sd = var.sqrt();
    if sd.is_finite() && sd > MIN_RELATIVE_SPREAD * magnitude && sd >= f64::MIN_POSITIVE {
        (mean, sd, false)
    } else if mean.is_finite() && mean.abs() >= f64::MIN_POSITIVE {
        (mean, mean.abs(), true)
    } else {
        (mean, 1.0, true)
    }
}

impl Normalization {
    /// No normalization: zero mean, unit scales.
    pub fn identity(dim: usize) -> Self {
        Self {
            output_mean: 0.0,
            output_scale: 1.0,
            input_offset: vec![0.0; dim],
            input_scale: vec![1.0; dim],
        }
    }

    /// The training mean/SD of the outputs and of every input column. For the `se` kernel (one
    /// shared length scale) every column gets the same scale, the mean of the column SDs, so one
    /// normalized length scale is still one length scale in original units.
    pub fn from_data(data: &TrainingData, kernel: DataKernel) -> Self {
        let dim = data.dim();
        let (output_mean, output_scale, _) = mean_and_scale(data.outputs().iter().copied());
        let mut input_offset = Vec::with_capacity(dim);
        let mut input_scale = Vec::with_capacity(dim);
        let mut varying = Vec::with_capacity(dim);
        for d in 0..dim {
            let column = data.inputs().iter().skip(d).step_by(dim).copied();
            let (offset, scale, constant) = mean_and_scale(column);
            input_offset.push(offset);
            input_scale.push(scale);
            if !constant {
                varying.push(scale);
            }
        }
        if kernel == DataKernel::Se {
            // A constant column says nothing about the spread the shared length scale measures.
            let spread = if varying.is_empty() {
                &input_scale
            } else {
                &varying
            };
            let shared = spread.iter().sum::<f64>() / spread.len().max(1) as f64;
            input_scale.iter_mut().for_each(|s| *s = shared);
        }
        Self {
            output_mean,
            output_scale,
            input_offset,
            input_scale,
        }
    }

    /// The constants for a spec: [`Normalization::from_data`] or the identity.
    pub fn for_spec(data: &TrainingData, kernel: DataKernel, normalize: bool) -> Self {
        if normalize {
            Self::from_data(data, kernel)
        } else {
            Self::identity(data.dim())
        }
    }

    /// Input dimension `D`.
    pub fn dim(&self) -> usize {
        self.input_scale.len()
    }

    /// Row-major inputs in normalized units. Errors on a length that is not a multiple of `D`.
    pub fn inputs(&self, inputs: &[f64]) -> Result<Vec<f64>, GpError> {
        let dim = self.dim();
        if dim == 0 || inputs.len() % dim != 0 {
            return Err(GpError::DimensionMismatch {
                what: "inputs (row length)".into(),
                expected: dim,
                got: inputs.len() % dim.max(1),
            });
        }
        Ok(inputs
            .iter()
            .enumerate()
            .map(|(i, x)| (x - self.input_offset[i % dim]) / self.input_scale[i % dim])
            .collect())
    }

    /// Outputs in normalized units.
    pub fn outputs(&self, outputs: &[f64]) -> Vec<f64> {
        outputs
            .iter()
            .map(|y| (y - self.output_mean) / self.output_scale)
            .collect()
    }

    /// A normalized mean back in original units.
    pub fn mean_to_original(&self, mean: f64) -> f64 {
        mean * self.output_scale + self.output_mean
    }

    /// A normalized (co)variance back in original units.
    pub fn variance_to_original(&self, variance: f64) -> f64 {
        variance * self.output_scale * self.output_scale
    }

    /// The data in normalized units (same tasks, names and attributes).
    pub fn apply(&self, data: &TrainingData) -> Result<TrainingData, GpError> {
        TrainingData::new(
            self.inputs(data.inputs())?,
            data.dim(),
            data.tasks().to_vec(),
            self.outputs(data.outputs()),
            data.task_names().to_vec(),
            data.task_attributes().to_vec(),
        )
    }

    /// `log p(y)` from `log p(ỹ)`: the Jacobian of `ỹ = (y − μ)/s` over `n` rows is `s^{-n}`.
    pub fn log_density_to_original(&self, log_density: f64, n: usize) -> f64 {
        log_density - n as f64 * self.output_scale.ln()
    }

    /// Hyperparameters in normalized units → original units.
    pub fn hyperparameters_to_original(&self, h: &Hyperparameters) -> Hyperparameters {
        self.rescale(h, self.output_scale * self.output_scale, |d, l| {
            l * self.input_scale[d]
        })
    }

    /// Hyperparameters in original units → normalized units.
    pub fn hyperparameters_to_normalized(&self, h: &Hyperparameters) -> Hyperparameters {
        let var = self.output_scale * self.output_scale;
        self.rescale(h, 1.0 / var, |d, l| l / self.input_scale[d])
    }

    fn rescale(
        &self,
        h: &Hyperparameters,
        variance_factor: f64,
        lengthscale: impl Fn(usize, f64) -> f64,
    ) -> Hyperparameters {
        let dim = self.dim();
        Hyperparameters {
            signal_variance: h.signal_variance * variance_factor,
            // One length scale (`se`): all columns share one scale, so column 0 speaks for all.
            lengthscales: h
                .lengthscales
                .iter()
                .enumerate()
                .map(|(d, &l)| lengthscale(d.min(dim.saturating_sub(1)), l))
                .collect(),
            noise_variance: h.noise_variance * variance_factor,
            task_noise_variances: h
                .task_noise_variances
                .as_ref()
                .map(|v| v.iter().map(|s| s * variance_factor).collect()),
            task_features: h.task_features.clone(),
            task_covariance: h.task_covariance.clone(),
            descriptor_lengthscales: h.descriptor_lengthscales.clone(),
        }
    }
}
