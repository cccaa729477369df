//! Ready models in memory: each output's factored posterior, rebuilt from the stored fitted
//! models on a miss (after a restart or an eviction) and kept in a cache bounded by bytes;
//! models are prepared ahead of their first request where the budget allows (`warm`).

mod cache;
mod deleted;
mod warm;

pub use deleted::DELETED_CHECK;
pub(crate) use deleted::drop_deleted;
pub(crate) use warm::watch;

use std::sync::Arc;

use mtgp_gp::{FittedModel, Parallelism, Posterior, TaskId};
use mtgp_store::{ModelStatus, Store};

use crate::model_config::{ModelConfig, TaskSimilarityConfig};
use crate::{CoreError, CoreResult, blocking};
use cache::ModelCache;

/// A ready model's factored outputs. Every output knows the same tasks in the same order (they
/// are fitted on one selection of the dataset's rows, and an adaptation adds its task to each),
/// so a task resolved once is valid for all of them.
#[derive(Debug)]
pub struct LoadedModel {
    id: String,
    dataset_id: Option<String>,
    inputs: Vec<String>,
    descriptors: Option<Vec<String>>,
    outputs: Vec<(String, Posterior)>,
    /// Whether its outputs share one set of task features.
    shared_features: bool,
}

impl LoadedModel {
    /// A model of `outputs` (by output name) over the input columns `inputs`; `descriptors`
    /// names the task attributes a `descriptors` model predicts unseen tasks from. Errors when
    /// there is no output or the outputs do not know the same tasks.
    pub fn new(
        id: String,
        dataset_id: Option<String>,
        inputs: Vec<String>,
        descriptors: Option<Vec<String>>,
        outputs: Vec<(String, Posterior)>,
    ) -> CoreResult<Self> {
        let Some((_, first)) = outputs.first() else {
            return Err(CoreError::Internal(anyhow::anyhow!(
                "model {id} has no outputs"
            )));
        };
        let tasks = first.model().data().task_names();
        if let Some((name, _)) = outputs
            .iter()
            .find(|(_, p)| p.model().data().task_names() != tasks)
        {
            return Err(CoreError::Internal(anyhow::anyhow!(
                "output {name} of model {id} knows other tasks than its first output"
            )));
        }
        Ok(Self {
            id,
            dataset_id,
            inputs,
            descriptors,
            outputs,
            shared_features: false,
        })
    }

    /// The model with its outputs marked as sharing one set of task features (or not).
    pub fn with_shared_features(mut self, shared: bool) -> Self {
        self.shared_features = shared;
        self
    }

    /// Whether its outputs share one set of task features.
    pub fn shared_features(&self) -> bool {
        self.shared_features
    }

    /// Its id.
    pub fn id(&self) -> &str {
        &self.id
    }
    /// Its dataset (None once deleted).
    pub fn dataset_id(&self) -> Option<&str> {
        self.dataset_id.as_deref()
    }
    /// The input columns, in order.
    pub fn inputs(&self) -> &[String] {
        &self.inputs
    }
    /// The task attributes a `descriptors` model predicts unseen tasks from.
    pub fn descriptors(&self) -> Option<&[String]> {
        self.descriptors.as_deref()
    }
    /// Per output, by output name, in the model's output order.
    pub fn outputs(&self) -> &[(String, Posterior)] {
        &self.outputs
    }
    /// The output names, in order.
    pub fn output_names(&self) -> Vec<String> {
        self.outputs.iter().map(|(n, _)| n.clone()).collect()
    }
    /// The posterior of output `name`.
    pub fn output(&self, name: &str) -> Option<&Posterior> {
        self.outputs.iter().find(|(n, _)| n == name).map(|(_, p)| p)
    }
    /// The tasks every output knows, in task-index order.
    pub fn task_names(&self) -> &[String] {
        self.outputs[0].1.model().data().task_names()
    }
    /// Task `name`, resolved once for every output.
    pub fn task(&self, name: &str) -> Option<TaskId> {
        self.outputs[0].1.task(name)
    }

    /// Bytes held by the factors: per output `L` (`n²` numbers), the kept `L⁻¹` of the one-point
    /// prediction path (`n²/2`, counted from the start although it is made on the first
    /// prediction) and the training rows.
    pub fn memory_bytes(&self) -> usize {
        self.outputs.iter().map(|(_, p)| p.memory_bytes()).sum()
    }
}

/// The ready models in memory, loaded on demand; cheap to clone.
#[derive(Clone)]
pub struct LoadedModels {
    store: Store,
    cache: Arc<ModelCache>,
    parallelism: Parallelism,
}

impl LoadedModels {
    /// Models over `store` in a cache of `cache_bytes`, factored with `parallelism`.
    pub(crate) fn new(store: Store, cache_bytes: usize, parallelism: Parallelism) -> Self {
        Self {
            store,
            cache: Arc::new(ModelCache::new(cache_bytes)),
            parallelism,
        }
    }

    /// The ready model `id`, from the cache or rebuilt from its stored fitted outputs: 404 for
    /// an unknown model, 409 for one that is not ready.
    pub async fn get(&self, id: &str) -> CoreResult<Arc<LoadedModel>> {
        self.cache.get_or_load(id, || self.load(id)).await
    }

    async fn load(&self, id: &str) -> CoreResult<LoadedModel> {
        let m = self.store.model(id).await?;
        if m.status != ModelStatus::Ready {
            return Err(CoreError::NotReady { status: m.status });
        }
        let config: ModelConfig =
            serde_json::from_str(&m.config).map_err(|e| CoreError::Internal(e.into()))?;
        let outputs = self.store.model_outputs(id).await?;
        let id = id.to_owned();
        let parallelism = self.parallelism;
        blocking(move || -> CoreResult<LoadedModel> {
            let mut posteriors = Vec::with_capacity(outputs.len());
            for o in outputs {
                let fitted: FittedModel =
                    serde_json::from_str(&o.fitted).map_err(|e| CoreError::Internal(e.into()))?;
                let posterior = fitted
                    .posterior_with(parallelism)
                    .map_err(|e| CoreError::Internal(e.into()))?;
                posteriors.push((o.output, posterior));
            }
            let shared = matches!(
                config.task_similarity,
                TaskSimilarityConfig::Features { shared: true, .. }
            );
            let descriptors = match config.task_similarity {
                TaskSimilarityConfig::Descriptors { attributes, .. } => Some(attributes),
                _ => None,
            };
            LoadedModel::new(id, m.dataset_id, config.inputs, descriptors, posteriors)
                .map(|m| m.with_shared_features(shared))
        })
        .await?
    }

    /// Keeps a model made in this process (an adapted child) without a rebuild.
    pub(crate) fn insert(&self, model: Arc<LoadedModel>) {
        self.cache.insert(model);
    }

    /// Forgets a deleted model.
    pub(crate) fn remove(&self, id: &str) {
        self.cache.remove(id);
    }

    /// Whether model `id` is in memory and prepared: nothing left that its first request would
    /// make at more than that request's own cost (`Posterior::prepared`).
    pub fn prepared(&self, id: &str) -> bool {
        self.cache
            .get(id)
            .is_some_and(|m| m.outputs().iter().all(|(_, p)| p.prepared()))
    }

    /// How many models are in memory.
    pub fn cached(&self) -> usize {
        self.cache.len()
    }
}
