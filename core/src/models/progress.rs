//! A stored model as the API shows it, with the progress of its jobs while it trains.

use mtgp_gp::Progress;
use mtgp_store::JobState;
use mtgp_store::jobs::JobRecord;
use mtgp_store::models::ModelRecord;
use serde_json::{Value, json};

use super::views::ModelView;
use crate::report::finite_or_null;
use crate::{CoreError, CoreResult};

/// `progress` of a model from its jobs. At the top, the first running output's restart, phase,
/// iteration and best objective (what a one-output model shows), and how many outputs are done
/// and which; under `outputs`, each output's own state and progress, since several outputs train
/// at once on several workers. The one job of outputs that share their task features (named by
/// them, comma-separated) shows as each of its outputs.
fn progress_of(jobs: &[JobRecord]) -> Value {
    let jobs: Vec<JobRecord> = jobs
        .iter()
        .flat_map(|j| {
            j.output.split(',').map(|output| JobRecord {
                output: output.to_owned(),
                ..j.clone()
            })
        })
        .collect();
    let jobs = jobs.as_slice();
    let parsed: Vec<Option<Progress>> = jobs
        .iter()
        .map(|j| {
            j.progress
                .as_deref()
                .and_then(|p| serde_json::from_str(p).ok())
        })
        .collect();
    let done: Vec<&str> = jobs
        .iter()
        .filter(|j| j.state == JobState::Succeeded)
        .map(|j| j.output.as_str())
        .collect();
    let fields = |p: Option<&Progress>| match p {
        Some(p) => json!({
            "restart": p.restart, "restarts": p.restarts, "phase": p.phase,
            "iteration": p.iteration,
            "best_objective": p.best_objective.map_or(Value::Null, finite_or_null),
        }),
        None => json!({
            "restart": null, "restarts": null, "phase": null, "iteration": null,
            "best_objective": null,
        }),
    };
    let current = jobs
        .iter()
        .zip(&parsed)
        .find(|(j, p)| j.state == JobState::Running && p.is_some())
        .and_then(|(_, p)| p.as_ref());
    let outputs: Vec<Value> = jobs
        .iter()
        .zip(&parsed)
        .map(|(j, p)| {
            let mut v = fields(if j.state == JobState::Running {
                p.as_ref()
            } else {
                None
            });
            v["output"] = json!(j.output);
            v["state"] = json!(j.state);
            v
        })
        .collect();
    let mut v = fields(current);
    v["outputs_done"] = json!(done.len());
    v["outputs_total"] = json!(jobs.len());
    v["done"] = json!(done);
    v["outputs"] = json!(outputs);
    v["attempts"] = json!(jobs.iter().map(|j| j.attempts).max().unwrap_or(0));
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

#[cfg(test)]
mod tests {
    use super::*;

    fn job(output: &str, state: JobState, progress: Option<Progress>) -> JobRecord {
        JobRecord {
            output: output.into(),
            state,
            attempts: 1,
            progress: progress.map(|p| serde_json::to_string(&p).unwrap()),
        }
    }

    fn at(restart: usize, iteration: usize) -> Progress {
        Progress {
            restart,
            restarts: 4,
            iteration,
            phase: "polishing".into(),
            best_objective: Some(-1.5),
        }
    }

    #[test]
    fn outputs_count_as_they_finish_and_each_shows_its_own_progress() {
        let jobs = [
            job("c1", JobState::Succeeded, Some(at(4, 30))),
            job("c2", JobState::Running, Some(at(2, 17))),
            job("c3", JobState::Running, Some(at(3, 5))),
            job("c4", JobState::Queued, None),
        ];
        let p = progress_of(&jobs);
        assert_eq!(p["outputs_done"], 1);
        assert_eq!(p["outputs_total"], 4);
        assert_eq!(p["done"], json!(["c1"]));
        // The top-level fields are the first running output's.
        assert_eq!(
            (p["restart"].clone(), p["iteration"].clone()),
            (json!(2), json!(17))
        );
        let outputs = p["outputs"].as_array().unwrap();
        let summary: Vec<(String, String, Value)> = outputs
            .iter()
            .map(|o| {
                (
                    o["output"].as_str().unwrap().to_owned(),
                    o["state"].as_str().unwrap().to_owned(),
                    o["iteration"].clone(),
                )
            })
            .collect();
        assert_eq!(
            summary,
            [
                ("c1".into(), "succeeded".into(), Value::Null),
                ("c2".into(), "running".into(), json!(17)),
                ("c3".into(), "running".into(), json!(5)),
                ("c4".into(), "queued".into(), Value::Null),
            ]
        );
        assert_eq!(outputs[2]["restart"], 3);

        let all_done = progress_of(&[
            job("c1", JobState::Succeeded, None),
            job("c2", JobState::Succeeded, None),
        ]);
        assert_eq!(all_done["done"], json!(["c1", "c2"]));
        assert_eq!(all_done["restart"], Value::Null);
    }
}
