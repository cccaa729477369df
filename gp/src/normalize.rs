//! Output standardization and per-column input scaling; predictions and reported hyperparameters
//! are mapped back to original units. (Owner: model work.)

use serde::{Deserialize, Serialize};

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
