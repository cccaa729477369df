//! The database: datasets, tasks, observations, models, training jobs and API tokens (sqlx, on
//! SQLite or PostgreSQL, chosen by the URL).
//!
//! Queries are checked at run time (`query_as` with `FromRow`) and written once, in SQL both
//! backends run (`$n` parameters, `RETURNING`, `ON CONFLICT`); [`backend`] expands each per
//! backend and holds the few statements that differ. Every query is covered by the tests of
//! `tests.rs`, which run against both.

mod backend;
pub mod datasets;
pub mod idempotency;
pub mod jobs;
pub mod models;
pub mod observations;
mod open;
pub mod scratch;
pub mod status;
pub mod tasks;
#[cfg(test)]
mod tests;
pub mod tokens;
pub mod wakeups;

use std::time::{SystemTime, UNIX_EPOCH};

use backend::{Pool, with_pool};
pub use open::{OPEN_RETRY_FOR, mask_password};
pub use status::{JobState, ModelStatus};
pub use wakeups::JobWakeups;

/// What can go wrong in a query, as the callers need to tell it apart.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The row asked for does not exist.
    #[error("{0} not found")]
    NotFound(String),
    /// A uniqueness or state conflict (duplicate name, a model still training, ...).
    #[error("{0}")]
    Conflict(String),
    /// A dataset already has this many models queued or training, its cap.
    #[error("the dataset already has {busy} models queued or training")]
    AtCapacity {
        /// Models queued or training on the dataset.
        busy: i64,
    },
    /// The database cannot serve the request now (out of reach, dropped the connection, or a
    /// transient conflict): worth retrying later.
    #[error("the database is unavailable: {0}")]
    Unavailable(String),
    /// Anything else: a row does not decode, a statement fails, ...
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        if is_unavailable(&e) {
            StoreError::Unavailable(e.to_string())
        } else {
            StoreError::Other(e.into())
        }
    }
}

/// Whether `e` says the database cannot serve the statement now, rather than that the statement
/// is wrong: no connection (refused, reset, timed out waiting for one); PostgreSQL's connection
/// exceptions (class 08, but not `08P01`, a protocol violation, which is a bug), too many
/// connections (`53300`), shutdowns (`57P01` admin shutdown, as `pg_terminate_backend` causes;
/// `57P02` crash shutdown; `57P03` cannot connect now, while it starts; `57P05` idle session
/// timeout), and the transient conflicts a retry resolves (`40001` serialization failure,
/// `40P01` deadlock victim); SQLite still busy after its timeout.
fn is_unavailable(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Io(_)
        | sqlx::Error::Tls(_)
        | sqlx::Error::PoolTimedOut
        | sqlx::Error::PoolClosed
        | sqlx::Error::WorkerCrashed => true,
        sqlx::Error::Database(db) => db.code().is_some_and(|c| {
            (c.starts_with("08") && c != "08P01")
                || matches!(
                    &*c,
                    "53300" | "57P01" | "57P02" | "57P03" | "57P05" | "40001" | "40P01"
                )
                || open::is_sqlite_busy_code(&c)
        }),
        _ => false,
    }
}

impl From<serde_json::Error> for StoreError {
    fn from(e: serde_json::Error) -> Self {
        StoreError::Other(e.into())
    }
}

/// Maps a unique-constraint violation to [`StoreError::Conflict`] with `message`.
pub(crate) fn on_unique(e: sqlx::Error, message: impl FnOnce() -> String) -> StoreError {
    match &e {
        sqlx::Error::Database(db) if db.is_unique_violation() => StoreError::Conflict(message()),
        _ => e.into(),
    }
}

/// The connection pool of either backend, cheap to clone.
#[derive(Debug, Clone)]
pub struct Store {
    pool: Pool,
}

/// How long [`Store::ping`] waits: a readiness probe must fail fast when the database is gone
/// (a query would otherwise wait for a connection as long as the pool allows).
pub const PING_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Which database a [`Store`] is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// One file, embedded: the processes sharing it must be on one host.
    Sqlite,
    /// A PostgreSQL server: processes on any host may share it.
    Postgres,
}

impl Store {
    /// Opens and migrates the database at `url`: `sqlite://…` (the file is created if missing)
    /// or `postgres://…` / `postgresql://…`. Replicas may open one database at once: the
    /// migrations run under a lock (SQLite's write lock, PostgreSQL's advisory lock).
    ///
    /// A database that cannot be reached is [`StoreError::Unavailable`] with the URL in the
    /// message, its password masked.
    pub async fn connect(url: &str) -> Result<Self, StoreError> {
        let pool = if open::is_postgres(url) {
            Pool::Postgres(open::postgres(url).await?)
        } else {
            Pool::Sqlite(open::sqlite(url).await?)
        };
        Ok(Self { pool })
    }

    /// An empty in-memory SQLite database (for tests).
    pub async fn in_memory() -> Result<Self, StoreError> {
        Self::connect("sqlite::memory:").await
    }

    /// Which database this is.
    pub fn backend(&self) -> Backend {
        match self.pool {
            Pool::Sqlite(_) => Backend::Sqlite,
            Pool::Postgres(_) => Backend::Postgres,
        }
    }

    /// Whether the database answers within [`PING_TIMEOUT`].
    pub async fn ping(&self) -> bool {
        with_pool!(self, |pool, _d| matches!(
            tokio::time::timeout(PING_TIMEOUT, sqlx::query("SELECT 1").execute(pool)).await,
            Ok(Ok(_))
        ))
    }

    /// Closes every connection.
    pub async fn close(&self) {
        with_pool!(self, |pool, _d| pool.close().await)
    }
}

/// Now, as RFC 3339 text with milliseconds.
pub fn now_text() -> String {
    time_text(SystemTime::now())
}

/// `t` as RFC 3339 text with milliseconds, as every stored time is written (so they sort as text).
pub fn time_text(t: SystemTime) -> String {
    humantime::format_rfc3339_millis(t).to_string()
}

/// Now, in unix milliseconds.
pub fn now_millis() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// A fresh opaque id.
pub fn new_id() -> String {
    uuid::Uuid::new_v4().to_string()
}
