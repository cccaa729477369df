//! The database: datasets, tasks, observations, models, training jobs and API tokens (sqlx +
//! SQLite).
//!
//! Queries are checked at run time (`query_as` with `FromRow`), written in SQL that PostgreSQL also
//! runs wherever a portable form exists (`$n` parameters, `RETURNING`, `ON CONFLICT`), and every one
//! is covered by a test against an in-memory database.

pub mod datasets;
pub mod idempotency;
pub mod jobs;
pub mod models;
pub mod observations;
pub mod status;
pub mod tasks;
#[cfg(test)]
mod tests;
pub mod tokens;

use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use sqlx::SqlitePool;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
pub use status::{JobState, ModelStatus};

/// What can go wrong in a query, as the callers need to tell it apart.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The row asked for does not exist.
    #[error("{0} not found")]
    NotFound(String),
    /// A uniqueness or state conflict (duplicate name, a model still training, ...).
    #[error("{0}")]
    Conflict(String),
    /// Anything else: the database is unreachable, a row does not decode, ...
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        StoreError::Other(e.into())
    }
}

impl From<serde_json::Error> for StoreError {
    fn from(e: serde_json::Error) -> Self {
        StoreError::Other(e.into())
    }
}

/// How long [`Store::connect`] keeps retrying an open that finds the database locked.
pub const OPEN_RETRY_FOR: Duration = Duration::from_secs(30);

/// Why one attempt to open the database failed: locked by another opener (worth retrying), or
/// anything else.
enum OpenError {
    Busy(sqlx::Error),
    Failed(StoreError),
}

impl OpenError {
    fn from_sqlx(e: sqlx::Error) -> Self {
        if is_busy(&e) {
            OpenError::Busy(e)
        } else {
            OpenError::Failed(e.into())
        }
    }

    fn from_migrate(e: sqlx::migrate::MigrateError) -> Self {
        match e {
            sqlx::migrate::MigrateError::Execute(e)
            | sqlx::migrate::MigrateError::ExecuteMigration(e, _)
                if is_busy(&e) =>
            {
                OpenError::Busy(e)
            }
            e => OpenError::Failed(StoreError::Other(e.into())),
        }
    }
}

/// SQLITE_BUSY or SQLITE_LOCKED, extended codes included (the primary code is the low byte).
fn is_busy(e: &sqlx::Error) -> bool {
    let sqlx::Error::Database(db) = e else {
        return false;
    };
    db.code()
        .and_then(|c| c.parse::<i32>().ok())
        .is_some_and(|c| matches!(c & 0xff, 5 | 6))
}

/// Maps a unique-constraint violation to [`StoreError::Conflict`] with `message`.
pub(crate) fn on_unique(e: sqlx::Error, message: impl FnOnce() -> String) -> StoreError {
    match &e {
        sqlx::Error::Database(db) if db.is_unique_violation() => StoreError::Conflict(message()),
        _ => e.into(),
    }
}

/// The connection pool, cheap to clone.
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
}

impl Store {
    /// Opens (creating the file if missing) and migrates the database at `url`, in WAL mode with
    /// foreign keys on.
    ///
    /// Several processes may open a fresh file at once (`serve` and `worker` started together).
    /// Switching a new file to WAL takes an exclusive lock that SQLite's busy timeout does not
    /// wait for, so the losers get "database is locked" at once; such an open is retried for up
    /// to [`OPEN_RETRY_FOR`] rather than failing the process.
    pub async fn connect(url: &str) -> Result<Self, StoreError> {
        let deadline = tokio::time::Instant::now() + OPEN_RETRY_FOR;
        let mut pause = Duration::from_millis(5);
        loop {
            match Self::open_once(url).await {
                Err(OpenError::Busy(e)) if tokio::time::Instant::now() < deadline => {
                    tracing::debug!(error = %e, "database busy while opening; retrying");
                    tokio::time::sleep(pause).await;
                    pause = (pause * 2).min(Duration::from_millis(200));
                }
                Err(OpenError::Busy(e)) => return Err(e.into()),
                Err(OpenError::Failed(e)) => return Err(e),
                Ok(store) => return Ok(store),
            }
        }
    }

    async fn open_once(url: &str) -> Result<Self, OpenError> {
        let options = SqliteConnectOptions::from_str(url)
            .map_err(OpenError::from_sqlx)?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            // `Full` syncs the WAL at every commit, so an acknowledged write survives a power
            // loss too, not only a crash of the process (`Normal` may roll the last ones back).
            .synchronous(SqliteSynchronous::Full)
            .foreign_keys(true)
            // A burst of writes leaves the WAL at its high-water mark; truncate it back to this
            // after each checkpoint.
            .pragma("journal_size_limit", (8 << 20).to_string())
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new()
            .max_connections(8)
            .connect_with(options)
            .await
            .map_err(OpenError::from_sqlx)?;
        // Migrate under the write lock, so one opener applies the migrations and the others then
        // find them applied.
        let migrated = async {
            let mut lock = pool
                .begin_with("BEGIN IMMEDIATE")
                .await
                .map_err(OpenError::from_sqlx)?;
            // (`run_direct` is `run` on a connection; `run(&mut *lock)` makes this future fail
            // the `Send` check of `tokio::spawn`, see sqlx's comment on it.)
            sqlx::migrate!("../migrations")
                .run_direct(None, &mut *lock, false)
                .await
                .map_err(OpenError::from_migrate)?;
            lock.commit().await.map_err(OpenError::from_sqlx)
        }
        .await;
        if let Err(e) = migrated {
            pool.close().await;
            return Err(e);
        }
        Ok(Self { pool })
    }

    /// An empty in-memory database (for tests).
    pub async fn in_memory() -> Result<Self, StoreError> {
        Self::connect("sqlite::memory:").await
    }

    /// The pool.
    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// A write transaction that takes the write lock up front (`BEGIN IMMEDIATE`), so SQLite never
    /// has to upgrade a reader mid-transaction (which fails at once instead of waiting).
    pub(crate) async fn write_tx(
        &self,
    ) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, StoreError> {
        Ok(self.pool.begin_with("BEGIN IMMEDIATE").await?)
    }

    /// Whether the database answers.
    pub async fn ping(&self) -> bool {
        sqlx::query("SELECT 1").execute(&self.pool).await.is_ok()
    }

    /// Closes every connection.
    pub async fn close(&self) {
        self.pool.close().await;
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
