//! The records an adaptation leaves: per output the training report, the stored fitted model and
//! its part of the child's training snapshot, built from the adapted outputs off the runtime.

use std::collections::BTreeMap;

use mtgp_gp::Adapted;
use serde_json::{Value, json};

use crate::jobs::OutputSnapshot;
use crate::jobs::TrainingSnapshot;
use crate::report::{finite_or_null, hyperparameters_view};
use crate::{CoreError, CoreResult};
use mtgp_store::models::ModelOutput;

/// What the store and the cache get of an adaptation, built off the runtime.
pub(super) struct AdaptedRecords {
    pub(super) outputs: Vec<ModelOutput>,
    /// The child's training snapshot, as JSON.
    pub(super) snapshot: String,
    pub(super) reports: BTreeMap<String, Value>,
    pub(super) posteriors: Vec<(String, mtgp_gp::Posterior)>,
}

/// Reports, stored fitted outputs and the snapshot of adapted outputs. Blocking: the JSON of
/// `n` rows per output.
pub(super) fn adapted_records(
    inputs: &[String],
    adapted: Vec<(String, Adapted)>,
    seconds: f64,
    optimized: bool,
    shared_features: bool,
) -> CoreResult<AdaptedRecords> {
    let internal = |e: serde_json::Error| CoreError::Internal(e.into());
    let mut outputs = Vec::new();
    let mut reports = BTreeMap::new();
    // A retrain of the child (`"optimize": "all"`) trains from this snapshot: its outputs share
    // their features as the parent's do.
    let mut snapshot = TrainingSnapshot {
        inputs: inputs.to_vec(),
        outputs: BTreeMap::new(),
        shared_features,
    };
    let mut posteriors = Vec::new();
    for (name, a) in adapted {
        let fm = &a.model;
        // The child's own factor gives the likelihood; `fm.log_marginal_likelihood()` would
        // factor the covariance again.
        let report = json!({
            "hyperparameters": hyperparameters_view(fm.hyperparameters(), fm.data().task_names()),
            "objective": finite_or_null(a.report.objective),
            "log_marginal_likelihood": finite_or_null(a.posterior.log_marginal_likelihood()),
            "n": fm.data().len(),
            "seconds": seconds,
            "restarts": [],
            "adaptation": {"optimized": optimized, "starts": a.report.starts},
        });
        outputs.push(ModelOutput {
            output: name.clone(),
            fitted: serde_json::to_string(fm).map_err(internal)?,
            report: report.to_string(),
        });
        snapshot.outputs.insert(
            name.clone(),
            OutputSnapshot {
                spec: fm.spec().clone(),
                data: fm.data().clone(),
            },
        );
        reports.insert(name.clone(), report);
        posteriors.push((name, a.posterior));
    }
    Ok(AdaptedRecords {
        outputs,
        snapshot: serde_json::to_string(&snapshot).map_err(internal)?,
        reports,
        posteriors,
    })
}
