//! Idempotency keys: a storing request's key, kept in the transaction of the write it answers
//! (so a retry finds both or neither), and its answer once sent. Kept [`KEEP`].

use std::time::{Duration, SystemTime};

use sqlx::FromRow;

use super::backend::{Conn, with_conn, with_pool};

use super::{Store, StoreError, now_text, time_text};

/// How long a key is kept.
pub const KEEP: Duration = Duration::from_secs(24 * 60 * 60);

/// A key a write keeps with what it made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeptWrite {
    /// The `Idempotency-Key` header.
    pub key: String,
    /// SHA-256 (hex) of the request: a retry must be the same request.
    pub fingerprint: String,
    /// The answer's HTTP status.
    pub status: u16,
}

/// A key found within [`KEEP`].
#[derive(Debug, Clone, PartialEq, Eq, FromRow)]
pub struct KeptAnswer {
    /// The first request's fingerprint.
    pub fingerprint: String,
    /// The answer's HTTP status.
    pub status: i64,
    /// What the write made: a dataset, task or model id, or a row count.
    pub resource: String,
    /// The answer sent, unless the process ended between the commit and the answer.
    pub body: Option<String>,
}

impl Store {
    /// The answer kept for `key`, if it was used within [`KEEP`].
    #[tracing::instrument(skip_all)]
    pub async fn kept_answer(&self, key: &str) -> Result<Option<KeptAnswer>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(
                "SELECT fingerprint, status, resource, body FROM idempotency_keys \
             WHERE key = $1 AND created_at >= $2",
            )
            .bind(key)
            .bind(cutoff())
            .fetch_optional(pool)
            .await?)
        })
    }

    /// Records the answer sent for `key`.
    #[tracing::instrument(skip_all)]
    pub async fn keep_answer(&self, key: &str, body: &str) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            sqlx::query("UPDATE idempotency_keys SET body = $2 WHERE key = $1")
                .bind(key)
                .bind(body)
                .execute(pool)
                .await?;
            Ok(())
        })
    }
}

/// Keeps `write`'s key with `resource` inside the write's transaction, dropping expired keys.
/// A key taken meanwhile (a concurrent request with the same key committed first) is a conflict,
/// which rolls the write back.
pub(crate) async fn keep(
    conn: impl Into<Conn<'_>>,
    write: Option<&KeptWrite>,
    resource: &str,
) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        let Some(write) = write else {
            return Ok(());
        };
        let cutoff = cutoff();
        sqlx::query(d.delete_expired_keys)
            .bind(&cutoff)
            .execute(&mut *conn)
            .await?;
        sqlx::query(
            "INSERT INTO idempotency_keys (key, fingerprint, status, resource, created_at) \
         VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(&write.key)
        .bind(&write.fingerprint)
        .bind(i64::from(write.status))
        .bind(resource)
        .bind(now_text())
        .execute(&mut *conn)
        .await
        .map_err(|e| {
            super::on_unique(e, || {
                "another request with this Idempotency-Key is being stored; retry it".into()
            })
        })?;
        Ok(())
    })
}

/// Forgets the keys of writes that made `resource` (a dataset's id also covers its tasks), when
/// it is deleted: a key names a write while what it made exists, so a retry after the delete
/// stores again instead of answering with what is gone.
pub(crate) async fn forget(conn: impl Into<Conn<'_>>, resource: &str) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        sqlx::query("DELETE FROM idempotency_keys WHERE resource = $1 OR resource LIKE $2")
            .bind(resource)
            .bind(format!("{resource}/%"))
            .execute(&mut *conn)
            .await?;
        Ok(())
    })
}

fn cutoff() -> String {
    time_text(SystemTime::now() - KEEP)
}
