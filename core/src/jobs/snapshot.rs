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
    /// Whether the outputs share one set of task features: then one job fits them all together.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shared_features: bool,
}

impl TrainingSnapshot {
    /// The jobs that train it, by the outputs each fits: one per output, or one for all when
    /// they share their task features (named by the outputs, comma-separated).
    pub fn job_outputs(&self) -> Vec<String> {
        if self.shared_features {
            vec![self.outputs.keys().cloned().collect::<Vec<_>>().join(",")]
        } else {
            self.outputs.keys().cloned().collect()
        }
    }
}

/// One output's training problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSnapshot {
    /// The checked spec.
    pub spec: ModelSpec,
    /// The rows.
    pub data: TrainingData,
}
