//! Retries that store once. A storing request may carry an `Idempotency-Key` (`request_key`): its
//! key and the request's fingerprint are kept in the transaction of the write
//! (`mtgp_store::idempotency`), its answer right after; a retry of the same request within 24 hours
//! gets that answer without storing again, a different request under the same key a 422.

use std::sync::Arc;

use serde::Serialize;

use mtgp_store::Store;
use mtgp_store::idempotency::KeptAnswer;

pub use crate::request_key::{HEADER, RequestKey};

use crate::datasets::views::{Inserted, TaskView};
use crate::{CoreError, CoreResult, Datasets, Models};

/// The storing operations a key can answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operation {
    /// `POST /v1/datasets`.
    CreateDataset,
    /// `POST /v1/datasets/{dataset}/tasks`.
    CreateTask,
    /// `POST /v1/datasets/{dataset}/observations`.
    Upload,
    /// `POST /v1/models`.
    CreateModel,
    /// `POST /v1/models/{id}/adapt`.
    Adapt,
}

/// The first answer to a key: status and JSON body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Replay {
    /// HTTP status.
    pub status: u16,
    /// JSON.
    pub body: String,
}

/// Looks up keys and answers retries; one shared pointer, cheap to clone (every request's
/// middleware holds a copy).
#[derive(Clone)]
pub struct Idempotency(Arc<Inner>);

struct Inner {
    store: Store,
    datasets: Datasets,
    models: Models,
}

impl Idempotency {
    pub(crate) fn new(store: Store, datasets: Datasets, models: Models) -> Self {
        Self(Arc::new(Inner {
            store,
            datasets,
            models,
        }))
    }

    /// The first answer to `key` when it was used within 24 hours (by the same request; another
    /// request is a 422), or None: the request is new.
    pub async fn replay(&self, key: &RequestKey, op: Operation) -> CoreResult<Option<Replay>> {
        let Some(kept) = self.0.store.kept_answer(&key.key).await? else {
            return Ok(None);
        };
        if kept.fingerprint != key.fingerprint {
            return Err(CoreError::invalid(
                HEADER,
                "was used within the last 24 hours with a different request; use a new key",
            ));
        }
        let status = u16::try_from(kept.status).unwrap_or(500);
        let body = match kept.body {
            Some(body) => body,
            None => {
                // The process ended between the commit and the answer: answer from what the
                // write made, and keep that answer.
                let body = self.render(op, &kept).await?;
                self.0.store.keep_answer(&key.key, &body).await?;
                body
            }
        };
        Ok(Some(Replay { status, body }))
    }

    async fn render(&self, op: Operation, kept: &KeptAnswer) -> CoreResult<String> {
        let resource = kept.resource.as_str();
        match op {
            Operation::CreateDataset => json(&self.0.datasets.get(resource).await?),
            Operation::CreateTask => {
                let (dataset, task) = resource.split_once('/').unwrap_or((resource, ""));
                let task: TaskView = self
                    .0
                    .store
                    .tasks(dataset)
                    .await?
                    .into_iter()
                    .find(|t| t.id.to_string() == task)
                    .ok_or_else(|| CoreError::NotFound(format!("task {task:?}")))?
                    .into();
                json(&task)
            }
            Operation::Upload => json(&Inserted {
                inserted: resource.parse().unwrap_or(0),
            }),
            Operation::CreateModel | Operation::Adapt if kept.status == 202 => {
                json(&self.0.models.accepted(resource).await?)
            }
            Operation::CreateModel | Operation::Adapt => json(&self.0.models.get(resource).await?),
        }
    }
}

fn json(v: &impl Serialize) -> CoreResult<String> {
    serde_json::to_string(v).map_err(|e| CoreError::Internal(e.into()))
}
