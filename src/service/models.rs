//! Models: create (queue training), show with progress, list, cancel, delete, tasks; loading a
//! ready model's posteriors into the cache.

use std::collections::BTreeMap;
use std::sync::Arc;

use mtgp_gp::{FittedModel, Progress};
use serde_json::{Value, json};

use super::cache::LoadedModel;
use super::model_config::{ModelConfig, TaskSimilarityConfig};
use super::types::{ModelTask, ModelTasks, ModelView, OutputTasks};
use super::validate::Limits;
use super::{Service, ServiceError, ServiceResult, blocking};
use crate::jobs::TrainingSnapshot;
use crate::store::jobs::JobRecord;
use crate::store::models::{ModelRecord, NewModel};
use crate::store::new_id;

/// `progress` of a model from its jobs: the running output's restart, iteration and best
/// objective, and how many outputs are done.
fn progress_view(jobs: &[JobRecord]) -> Value {
    let done = jobs.iter().filter(|j| j.state == "succeeded").count();
    let current: Option<Progress> = jobs.iter().filter(|j| j.state == "running").find_map(|j| {
        j.progress
            .as_deref()
            .and_then(|p| serde_json::from_str(p).ok())
    });
    let mut v = json!({
        "outputs_done": done,
        "outputs_total": jobs.len(),
        "restart": null, "restarts": null, "iteration": null, "best_objective": null,
        "attempts": jobs.iter().map(|j| j.attempts).max().unwrap_or(0),
    });
    if let Some(p) = current {
        v["restart"] = json!(p.restart);
        v["restarts"] = json!(p.restarts);
        v["iteration"] = json!(p.iteration);
        v["best_objective"] = p
            .best_objective
            .map_or(Value::Null, crate::jobs::report::finite_or_null);
    }
    v
}

impl Service {
    fn view(&self, m: ModelRecord, jobs: Option<&[JobRecord]>) -> ServiceResult<ModelView> {
        let parse = |s: &str| {
            serde_json::from_str::<Value>(s).map_err(|e| ServiceError::Internal(e.into()))
        };
        Ok(ModelView {
            config: parse(&m.config)?,
            training: m.training.as_deref().map(parse).transpose()?,
            progress: jobs.map(progress_view),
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

    /// Validates the config, stores the model with its rows and queues one job per output.
    #[tracing::instrument(skip_all)]
    pub async fn create_model(&self, cfg: ModelConfig) -> ServiceResult<ModelView> {
        self.create_model_within(cfg, &Limits::default()).await
    }

    /// [`Service::create_model`] within `limits`: restarts and iterations, and a 409 when the
    /// dataset already has its most models queued or training.
    #[tracing::instrument(skip_all)]
    pub async fn create_model_within(
        &self,
        cfg: ModelConfig,
        limits: &Limits,
    ) -> ServiceResult<ModelView> {
        let (dataset_id, snapshot) = self.validate_config_within(&cfg, limits).await?;
        // Checked and stored under one guard: concurrent requests cannot both take the last slot.
        let _admitted = limits.admit_model().await;
        self.check_training_capacity(&dataset_id, limits).await?;
        let id = self
            .queue_model(
                cfg.name.clone(),
                Some(dataset_id),
                None,
                &json!(cfg),
                &snapshot,
                &[],
                &[],
            )
            .await?;
        self.accepted(&id).await
    }

    /// The model as the request that queued it left it (a worker may already have claimed it).
    pub(crate) async fn accepted(&self, id: &str) -> ServiceResult<ModelView> {
        let mut view = self.model(id).await?;
        if view.status == "training" {
            view.status = "queued".into();
        }
        Ok(view)
    }

    /// Stores a queued model (and, for a retrain, the rows it adds) and wakes the workers.
    #[allow(clippy::too_many_arguments)]
    pub(crate) async fn queue_model(
        &self,
        name: Option<String>,
        dataset_id: Option<String>,
        parent_id: Option<String>,
        config: &Value,
        snapshot: &TrainingSnapshot,
        new_tasks: &[crate::store::observations::NewTaskRow],
        rows: &[crate::store::observations::NewObservation],
    ) -> ServiceResult<String> {
        let m = NewModel {
            id: new_id(),
            name,
            dataset_id,
            parent_id,
            config: config.to_string(),
            snapshot: serde_json::to_string(snapshot)
                .map_err(|e| ServiceError::Internal(e.into()))?,
            outputs: snapshot.outputs.keys().cloned().collect(),
        };
        self.store.create_model(&m, new_tasks, rows).await?;
        self.workers.notify();
        Ok(m.id)
    }

    /// A model with its progress (while queued or training) and training report (when ready).
    pub async fn model(&self, id: &str) -> ServiceResult<ModelView> {
        let m = self.store.model(id).await?;
        let jobs = if matches!(m.status.as_str(), "queued" | "training") {
            Some(self.store.jobs_of(id).await?)
        } else {
            None
        };
        self.view(m, jobs.as_deref())
    }

    /// Every model.
    pub async fn models(&self) -> ServiceResult<Vec<ModelView>> {
        self.store
            .models()
            .await?
            .into_iter()
            .map(|m| self.view(m, None))
            .collect()
    }

    /// Cancels a queued or training model.
    pub async fn cancel_model(&self, id: &str) -> ServiceResult<ModelView> {
        self.store.cancel_model(id).await?;
        self.model(id).await
    }

    /// Deletes a model that is not training.
    pub async fn delete_model(&self, id: &str) -> ServiceResult<()> {
        self.store.delete_model(id).await?;
        self.cache.remove(id);
        Ok(())
    }

    /// The ready model `id`, from the cache or rebuilt from its stored fitted outputs.
    pub async fn loaded(&self, id: &str) -> ServiceResult<Arc<LoadedModel>> {
        self.cache
            .get_or_load(id, || async {
                let m = self.store.model(id).await?;
                if m.status != "ready" {
                    return Err(ServiceError::NotReady { status: m.status });
                }
                let config: ModelConfig = serde_json::from_str(&m.config)
                    .map_err(|e| ServiceError::Internal(e.into()))?;
                let outputs = self.store.model_outputs(id).await?;
                let id = id.to_owned();
                blocking(move || -> ServiceResult<LoadedModel> {
                    let mut posteriors = Vec::with_capacity(outputs.len());
                    for o in outputs {
                        let fitted: FittedModel = serde_json::from_str(&o.fitted)
                            .map_err(|e| ServiceError::Internal(e.into()))?;
                        let posterior = fitted
                            .posterior()
                            .map_err(|e| ServiceError::Internal(e.into()))?;
                        posteriors.push((o.output, posterior));
                    }
                    let descriptors = match config.task_similarity {
                        TaskSimilarityConfig::Descriptors { attributes, .. } => Some(attributes),
                        _ => None,
                    };
                    Ok(LoadedModel {
                        id,
                        dataset_id: m.dataset_id,
                        inputs: config.inputs,
                        descriptors,
                        outputs: posteriors,
                    })
                })
                .await?
            })
            .await
    }

    /// Per output: task names, features, similarity matrix, rows per task.
    pub async fn model_tasks(&self, id: &str) -> ServiceResult<ModelTasks> {
        let m = self.loaded(id).await?;
        // The similarity matrices are kernel evaluations: off the runtime.
        blocking(move || model_tasks_of(&m)).await
    }
}

/// Per output: task names, features, similarity matrix, rows per task.
fn model_tasks_of(m: &LoadedModel) -> ModelTasks {
    let mut outputs = BTreeMap::new();
    for (name, p) in &m.outputs {
        let fm = p.model();
        let features = fm.task_features();
        let rows = fm.data().rows_per_task();
        let tasks = fm
            .data()
            .task_names()
            .iter()
            .enumerate()
            .map(|(i, t)| ModelTask {
                name: t.clone(),
                features: features.as_ref().and_then(|f| f.get(i).cloned()),
                rows: rows[i],
            })
            .collect();
        outputs.insert(
            name.clone(),
            OutputTasks {
                tasks,
                similarity: fm.task_similarity(),
            },
        );
    }
    ModelTasks { outputs }
}
