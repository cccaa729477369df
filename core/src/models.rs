//! Models: a config validated into a training snapshot and one queued job per output; status
//! with progress, the list, cancel and delete; the learned tasks of a ready model; the stream of
//! a model's state changes.

mod events;
mod progress;
mod tasks;
mod validate;
pub mod views;

use std::sync::Arc;

use mtgp_store::models::NewModel;
use mtgp_store::observations::{NewObservation, NewTaskRow};
use mtgp_store::{Store, StoreError};
use serde_json::{Value, json};

pub use crate::model_config::{
    HyperparametersConfig, ModelConfig, ObjectiveConfig, TaskSimilarityConfig,
};
pub use events::{HOLD, ModelEvent, NextEvent, POLL};
pub use mtgp_store::ModelStatus;
pub use validate::{Selection, training_data};

use crate::jobs::{TrainingSnapshot, WorkerPool};
use crate::request_key::{RequestKey, answered};
use crate::{CoreError, CoreResult, Limits, LoadedModels, blocking};
use views::{ModelTasks, ModelView};

/// The model use cases.
#[derive(Clone)]
pub struct Models {
    store: Store,
    workers: Arc<WorkerPool>,
    loaded: LoadedModels,
    limits: Limits,
}

impl Models {
    pub(crate) fn new(
        store: Store,
        workers: Arc<WorkerPool>,
        loaded: LoadedModels,
        limits: &Limits,
    ) -> Self {
        Self {
            store,
            workers,
            loaded,
            limits: limits.clone(),
        }
    }

    /// Validates the config, stores the model with its rows and queues one job per output; a 409
    /// when the dataset already has its most models queued or training.
    #[tracing::instrument(skip_all)]
    pub async fn create(
        &self,
        cfg: ModelConfig,
        request: Option<&RequestKey>,
    ) -> CoreResult<ModelView> {
        let (dataset_id, snapshot) = validate::snapshot(&self.store, &cfg, &self.limits).await?;
        let id = self
            .queue(
                cfg.name.clone(),
                &dataset_id,
                None,
                &json!(cfg),
                &snapshot,
                &[],
                &[],
                request,
            )
            .await?;
        let view = self.accepted(&id).await?;
        answered(&self.store, request, &view).await;
        Ok(view)
    }

    /// Validates `cfg` against its dataset into the training snapshot a job would read.
    pub async fn validate(&self, cfg: &ModelConfig) -> CoreResult<TrainingSnapshot> {
        Ok(validate::snapshot(&self.store, cfg, &self.limits).await?.1)
    }

    /// The model as the request that queued it left it (a worker may already have claimed it).
    pub(crate) async fn accepted(&self, id: &str) -> CoreResult<ModelView> {
        let mut view = self.get(id).await?;
        if view.status == mtgp_store::ModelStatus::Training {
            view.status = mtgp_store::ModelStatus::Queued;
        }
        Ok(view)
    }

    /// Stores a queued model of dataset `dataset_id` (and, for a retrain, the rows it adds) and
    /// wakes the workers, once the dataset's training cap admits it. Returns its id.
    #[allow(clippy::too_many_arguments)]
    pub(crate) async fn queue(
        &self,
        name: Option<String>,
        dataset_id: &str,
        parent_id: Option<String>,
        config: &Value,
        snapshot: &TrainingSnapshot,
        new_tasks: &[NewTaskRow],
        rows: &[NewObservation],
        request: Option<&RequestKey>,
    ) -> CoreResult<String> {
        let m = NewModel {
            id: mtgp_store::new_id(),
            name,
            dataset_id: Some(dataset_id.to_owned()),
            parent_id,
            config: config.to_string(),
            snapshot: serde_json::to_string(snapshot).map_err(|e| CoreError::Internal(e.into()))?,
            outputs: snapshot.job_outputs(),
        };
        // The cap is checked in the transaction that stores the model, under the dataset's lock:
        // concurrent requests, through any replica, cannot both take the last slot.
        let kept = request.map(|k| k.kept(202));
        let cap = self.limits.max_training_per_dataset;
        self.store
            .create_model(&m, new_tasks, rows, kept.as_ref(), Some(cap))
            .await
            .map_err(|e| match e {
                StoreError::AtCapacity { busy } => CoreError::Conflict(format!(
                    "the dataset already has {busy} models queued or training, the most allowed \
                     (--max-training-per-dataset {cap}); wait for one to finish or cancel one"
                )),
                e => e.into(),
            })?;
        self.workers.notify();
        Ok(m.id)
    }

    /// A model with its progress (while queued or training) and training report (when ready).
    pub async fn get(&self, id: &str) -> CoreResult<ModelView> {
        let m = self.store.model(id).await?;
        let jobs = if m.status.is_active() {
            Some(self.store.jobs_of(id).await?)
        } else {
            None
        };
        progress::view(m, jobs.as_deref())
    }

    /// Every model.
    pub async fn list(&self) -> CoreResult<Vec<ModelView>> {
        self.store
            .models()
            .await?
            .into_iter()
            .map(|m| progress::view(m, None))
            .collect()
    }

    /// Cancels a queued or training model.
    pub async fn cancel(&self, id: &str) -> CoreResult<ModelView> {
        self.store.cancel_model(id).await?;
        self.get(id).await
    }

    /// Deletes a model that is not training.
    pub async fn delete(&self, id: &str) -> CoreResult<()> {
        self.store.delete_model(id).await?;
        self.loaded.remove(id);
        Ok(())
    }

    /// Per output: task names, features, similarity matrix, rows per task.
    pub async fn tasks(&self, id: &str) -> CoreResult<ModelTasks> {
        let m = self.loaded.get(id).await?;
        // The similarity matrices are kernel evaluations: off the runtime.
        blocking(move || tasks::of(&m)).await
    }
}
