//! Retries that store once. A storing request may carry an `Idempotency-Key`: its key and the
//! request's fingerprint are kept in the transaction of the write (`mtgp_store::idempotency`),
//! its answer right after; a retry of the same request within 24 hours gets that answer without
//! storing again, a different request under the same key a 422.

use std::sync::OnceLock;

use serde::Serialize;
use sha2::{Digest, Sha256};

use mtgp_store::Store;
use mtgp_store::idempotency::{KeptAnswer, KeptWrite};

use crate::datasets::views::{Inserted, TaskView};
use crate::{CoreError, CoreResult, Datasets, Models};

/// The header, as problems name it.
pub const HEADER: &str = "Idempotency-Key";

/// A storing request's key and fingerprint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestKey {
    key: String,
    fingerprint: String,
}

impl RequestKey {
    /// The key of header value `key` for the request `method path`, of media type
    /// `content_type`, with body `body`: 1 to 255 visible ASCII characters, else a 422.
    pub fn new(
        key: &str,
        method: &str,
        path: &str,
        content_type: &str,
        body: &[u8],
    ) -> CoreResult<Self> {
        if key.is_empty() || key.len() > 255 || !key.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(CoreError::invalid(
                HEADER,
                "must be 1 to 255 visible ASCII characters (a random UUID, say)",
            ));
        }
        let mut hash = Sha256::new();
        for part in [method.as_bytes(), path.as_bytes(), content_type.as_bytes()] {
            hash.update((part.len() as u64).to_le_bytes());
            hash.update(part);
        }
        hash.update(body);
        Ok(Self {
            key: key.to_owned(),
            fingerprint: hex(&hash.finalize()),
        })
    }

    /// What the write keeps: this key with the answer's status.
    pub(crate) fn kept(&self, status: u16) -> KeptWrite {
        KeptWrite {
            key: self.key.clone(),
            fingerprint: self.fingerprint.clone(),
            status,
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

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

/// Looks up keys and answers retries; cheap to clone.
#[derive(Clone)]
pub struct Idempotency {
    store: Store,
    datasets: Datasets,
    models: Models,
}

impl Idempotency {
    pub(crate) fn new(store: Store, datasets: Datasets, models: Models) -> Self {
        Self {
            store,
            datasets,
            models,
        }
    }

    /// The first answer to `key` when it was used within 24 hours (by the same request; another
    /// request is a 422), or None: the request is new.
    pub async fn replay(&self, key: &RequestKey, op: Operation) -> CoreResult<Option<Replay>> {
        let Some(kept) = self.store.kept_answer(&key.key).await? else {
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
                self.store.keep_answer(&key.key, &body).await?;
                body
            }
        };
        Ok(Some(Replay { status, body }))
    }

    async fn render(&self, op: Operation, kept: &KeptAnswer) -> CoreResult<String> {
        let resource = kept.resource.as_str();
        match op {
            Operation::CreateDataset => json(&self.datasets.get(resource).await?),
            Operation::CreateTask => {
                let (dataset, task) = resource.split_once('/').unwrap_or((resource, ""));
                let task: TaskView = self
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
                json(&self.models.accepted(resource).await?)
            }
            Operation::CreateModel | Operation::Adapt => json(&self.models.get(resource).await?),
        }
    }
}

fn json(v: &impl Serialize) -> CoreResult<String> {
    serde_json::to_string(v).map_err(|e| CoreError::Internal(e.into()))
}

/// After a write under `key` committed: keeps its answer `view`. A failure to keep it is only
/// logged, since the write is stored: a retry then answers from what the write made.
pub(crate) async fn answered(store: &Store, key: Option<&RequestKey>, view: &impl Serialize) {
    let Some(key) = key else {
        return;
    };
    if hang_after_commit() {
        // The fault the recovery test injects: the write is committed, the answer never sent.
        std::future::pending::<()>().await;
    }
    let body = match serde_json::to_string(view) {
        Ok(body) => body,
        Err(e) => return tracing::warn!(error = %e, "rendering a kept answer failed"),
    };
    if let Err(e) = store.keep_answer(&key.key, &body).await {
        tracing::warn!(error = %e, "keeping the answer of an idempotency key failed");
    }
}

/// `MTGP_FAULT_HANG_AFTER_COMMIT=1`: a write under an idempotency key commits and its request
/// never answers, as if the process died in between (tests/api/idempotency.rs).
fn hang_after_commit() -> bool {
    static HANG: OnceLock<bool> = OnceLock::new();
    *HANG.get_or_init(|| std::env::var_os("MTGP_FAULT_HANG_AFTER_COMMIT").is_some_and(|v| v == "1"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_tells_requests_apart_and_the_key_is_checked() {
        let key = |k: &str, path: &str, body: &[u8]| {
            RequestKey::new(k, "POST", path, "application/json", body)
        };
        let a = key("k", "/v1/datasets", b"{}").unwrap();
        assert_eq!(a, key("k", "/v1/datasets", b"{}").unwrap());
        assert_ne!(
            a.fingerprint,
            key("k", "/v1/datasets", b"{ }").unwrap().fingerprint
        );
        assert_ne!(
            a.fingerprint,
            key("k", "/v1/models", b"{}").unwrap().fingerprint
        );
        // The parts are length-prefixed: moving bytes between them changes the fingerprint.
        let shifted = RequestKey::new("k", "POST", "/v1/datasets{", "application/json", b"}");
        assert_ne!(a.fingerprint, shifted.unwrap().fingerprint);
        for bad in ["", "has space", "ünïcode", &"x".repeat(256)] {
            let e = key(bad, "/v1/datasets", b"{}").unwrap_err();
            assert!(
                matches!(&e, CoreError::Invalid(errors) if errors[0].field == HEADER),
                "{bad:?}"
            );
        }
        assert!(key(&"x".repeat(255), "/v1/datasets", b"{}").is_ok());
    }
}
