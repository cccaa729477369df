//! What a training job reads: per output, the checked GP spec and the model's own copy of its rows.

use std::collections::BTreeMap;

use mtgp_gp::{ModelSpec, TrainingData};
use serde::{Deserialize, Serialize};

/// The frozen inputs of a model's training, stored with the model when it is created.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSnapshot {
    /// The input columns, in order.
    pub inputs: Vec<String>,
    /// Per output column: the spec and the rows.
    pub outputs: BTreeMap<String, OutputSnapshot>,
}

/// One output's training problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSnapshot {
    /// The checked spec.
    pub spec: ModelSpec,
    /// The rows.
    pub data: TrainingData,
}
