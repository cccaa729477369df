//! The two databases behind one [`Store`](crate::Store): SQLite (embedded, the default) and
//! PostgreSQL (several processes on several hosts sharing one database).
//!
//! Every query is written once. [`with_pool!`] and [`with_conn!`] expand a body once per backend,
//! so each expansion is typed against that backend's own driver (`SqlitePool`, `PgPool`): the
//! queries keep sqlx's typed binds and decodes on both, which `sqlx::Any` would lose. The few
//! statements whose SQL must differ are in a [`Dialect`], which the macros hand to the body
//! beside the pool.

use sqlx::{PgConnection, PgPool, SqliteConnection, SqlitePool};

/// The pool of one backend.
#[derive(Debug, Clone)]
pub(crate) enum Pool {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// A connection (or a transaction's) of one backend, for the helpers that run inside a caller's
/// transaction.
pub(crate) enum Conn<'a> {
    Sqlite(&'a mut SqliteConnection),
    Postgres(&'a mut PgConnection),
}

impl<'a> From<&'a mut SqliteConnection> for Conn<'a> {
    fn from(c: &'a mut SqliteConnection) -> Self {
        Conn::Sqlite(c)
    }
}

impl<'a> From<&'a mut PgConnection> for Conn<'a> {
    fn from(c: &'a mut PgConnection) -> Self {
        Conn::Postgres(c)
    }
}

/// The statements that differ between the backends.
#[derive(Debug)]
pub(crate) struct Dialect {
    /// A model's status, its row locked until the transaction ends. SQLite's write transaction
    /// holds the whole database already; PostgreSQL locks the row, so that a completion, a cancel
    /// and a delete of one model run one after the other.
    pub model_status_locked: &'static str,
    /// Locks a dataset's row before it is deleted, so a model being created on it (whose insert
    /// holds a key-share lock on that row) commits first and is counted.
    pub lock_dataset: Option<&'static str>,
    /// Claims the oldest queued job of a live model ($1 owner, $2 lease end, $3 now).
    /// PostgreSQL takes the job with `FOR UPDATE SKIP LOCKED`, so concurrent claims from many
    /// workers each get another job at once instead of queueing on one row.
    pub claim: &'static str,
    /// Wakes the idle workers of every process once the transaction commits.
    pub notify_jobs: Option<&'static str>,
    /// Locks the models of the jobs a sweep takes back ($1 lease ended before, $2 held by), before
    /// their jobs, in the order a completion or a cancel takes them.
    pub lock_stale_models: Option<&'static str>,
    /// Locks a dataset's row against other uploads, but not against the foreign-key checks of
    /// rows that refer to it (new tasks and models); serializes the uploads into one dataset.
    pub lock_dataset_for_rows: Option<&'static str>,
    /// Drops the expired idempotency keys, skipping those another transaction holds (so no
    /// keyed write ever waits on another over a key neither of them uses).
    pub delete_expired_keys: &'static str,
}

/// The channel [`Dialect::notify_jobs`] notifies.
pub(crate) const JOBS_CHANNEL: &str = "mtgp_jobs";

macro_rules! claim_sql {
    ($lock:literal) => {
        concat!(
            "UPDATE jobs SET state = 'running', attempts = attempts + 1, lease_owner = $1, \
             lease_expires_at = $2, updated_at = $3 \
             WHERE id = (SELECT j.id FROM jobs j JOIN models m ON m.id = j.model_id \
                         WHERE j.state = 'queued' AND m.status IN ('queued', 'training') \
                         ORDER BY j.id LIMIT 1",
            $lock,
            ") RETURNING id, model_id, output, attempts, lease_owner AS owner"
        )
    };
}

pub(crate) const SQLITE: Dialect = Dialect {
    model_status_locked: "SELECT status FROM models WHERE id = $1",
    lock_dataset: None,
    claim: claim_sql!(""),
    notify_jobs: None,
    lock_stale_models: None,
    lock_dataset_for_rows: None,
    delete_expired_keys: "DELETE FROM idempotency_keys WHERE created_at < $1",
};

pub(crate) const POSTGRES: Dialect = Dialect {
    // `NO KEY UPDATE`: conflicts with itself and with a delete, not with the key-share locks of
    // the foreign-key checks of a child model or an output being inserted.
    model_status_locked: "SELECT status FROM models WHERE id = $1 FOR NO KEY UPDATE",
    lock_dataset: Some("SELECT id FROM datasets WHERE id = $1 FOR UPDATE"),
    claim: claim_sql!(" FOR UPDATE OF j SKIP LOCKED"),
    notify_jobs: Some("SELECT pg_notify('mtgp_jobs', '')"),
    lock_stale_models: Some(
        "SELECT id FROM models WHERE id IN (SELECT model_id FROM jobs WHERE state = 'running' \
         AND (lease_expires_at < $1 OR lease_owner = $2)) ORDER BY id FOR NO KEY UPDATE",
    ),
    lock_dataset_for_rows: Some("SELECT id FROM datasets WHERE id = $1 FOR NO KEY UPDATE"),
    delete_expired_keys: "DELETE FROM idempotency_keys WHERE key IN (SELECT key FROM \
         idempotency_keys WHERE created_at < $1 FOR UPDATE SKIP LOCKED)",
};

/// Runs `$body` with `$pool` bound to the store's pool and `$dialect` to its [`Dialect`], once
/// expanded per backend.
macro_rules! with_pool {
    ($store:expr, |$pool:ident, $dialect:ident| $body:expr) => {
        match &$store.pool {
            $crate::backend::Pool::Sqlite($pool) => {
                #[allow(unused_variables)]
                let $dialect = &$crate::backend::SQLITE;
                $body
            }
            $crate::backend::Pool::Postgres($pool) => {
                #[allow(unused_variables)]
                let $dialect = &$crate::backend::POSTGRES;
                $body
            }
        }
    };
}

/// Runs `$body` with `$conn` bound to the connection and `$dialect` to its [`Dialect`], once
/// expanded per backend.
macro_rules! with_conn {
    ($from:expr, |$conn:ident, $dialect:ident| $body:expr) => {{
        let conn: $crate::backend::Conn<'_> = ($from).into();
        match conn {
            $crate::backend::Conn::Sqlite($conn) => {
                #[allow(unused_variables)]
                let $dialect = &$crate::backend::SQLITE;
                $body
            }
            $crate::backend::Conn::Postgres($conn) => {
                #[allow(unused_variables)]
                let $dialect = &$crate::backend::POSTGRES;
                $body
            }
        }
    }};
}

pub(crate) use {with_conn, with_pool};

/// A transaction that writes. SQLite takes the write lock up front (`BEGIN IMMEDIATE`), so it
/// never has to upgrade a reader mid-transaction (which fails at once instead of waiting);
/// PostgreSQL locks rows as it goes, the few that need it explicitly ([`Dialect`]).
pub(crate) trait BeginWrite {
    type Db: sqlx::Database;
    async fn begin_write(&self) -> Result<sqlx::Transaction<'static, Self::Db>, sqlx::Error>;
}

impl BeginWrite for SqlitePool {
    type Db = sqlx::Sqlite;
    async fn begin_write(&self) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, sqlx::Error> {
        self.begin_with("BEGIN IMMEDIATE").await
    }
}

impl BeginWrite for PgPool {
    type Db = sqlx::Postgres;
    async fn begin_write(&self) -> Result<sqlx::Transaction<'static, sqlx::Postgres>, sqlx::Error> {
        self.begin().await
    }
}
