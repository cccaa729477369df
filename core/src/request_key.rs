//! A storing request's `Idempotency-Key` with its fingerprint, and keeping the answer once the
//! write committed (`mtgp_store::idempotency` keeps the key in the write's transaction). The
//! retry side, answering a key seen before, is `idempotency`.

use std::sync::OnceLock;

use serde::Serialize;
use sha2::{Digest, Sha256};

use mtgp_store::Store;
use mtgp_store::idempotency::KeptWrite;

use crate::{CoreError, CoreResult};

/// The header, as problems name it.
pub const HEADER: &str = "Idempotency-Key";

/// A storing request's key and fingerprint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestKey {
    pub(crate) key: String,
    pub(crate) fingerprint: String,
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
