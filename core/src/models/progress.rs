//! A stored model as the API shows it, with the progress of its jobs while it trains.

use mtgp_gp::Progress;
use mtgp_store::JobState;
use mtgp_store::jobs::JobRecord;
use mtgp_store::models::ModelRecord;
use serde_json::{Value, json};

use super::views::ModelView;
use crate::report::finite_or_null;
use crate::{CoreError, CoreResult};

/// `progress` of a model from its jobs: the running output's restart, iteration and best
/// objective, and how many outputs are done.
fn progress_of(jobs: &[JobRecord]) -> Value {
    let done = jobs
        .iter()
        .filter(|j| j.state == JobState::Succeeded)
        .count();
    let current: Option<Progress> = jobs
        .iter()
        .filter(|j| j.state == JobState::Running)
        .find_map(|j| {
            j.progress
                .as_deref()
                .and_then(|p| serde_json::from_str(p).ok())
        });
    let mut v = json!({
        "outputs_done": done,
        "outputs_total": jobs.len(),
        "restart": null, "restarts": null, "phase": null, "iteration": null, "best_objective": null,
        "attempts": jobs.iter().map(|j| j.attempts).max().unwrap_or(0),
    });
    if let Some(p) = current {
        v["restart"] = json!(p.restart);
        v["restarts"] = json!(p.restarts);
        v["phase"] = json!(p.phase);
        v["iteration"] = json!(p.iteration);
        v["best_objective"] = p.best_objective.map_or(Value::Null, finite_or_null);
    }
    v
}

/// The view of a stored model; `jobs` (when given) fill in its progress.
pub(super) fn view(m: ModelRecord, jobs: Option<&[JobRecord]>) -> CoreResult<ModelView> {
    let parse =
        |s: &str| serde_json::from_str::<Value>(s).map_err(|e| CoreError::Internal(e.into()));
    Ok(ModelView {
        config: parse(&m.config)?,
        training: m.training.as_deref().map(parse).transpose()?,
        progress: jobs.map(progress_of),
        id: m.id,
        name: m.name,
        status: m.status,
        dataset: m.dataset_id,
        parent: m.parent_id,
        error: m.error,
        created_at: m.created_at,
        updated_at: m.updated_at,
    })
}
