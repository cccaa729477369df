//! Opening a database: the URL decides the backend; both are migrated at start-up under a lock.

use std::str::FromStr;
use std::time::Duration;

use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{ConnectOptions, Connection, PgPool, SqlitePool};

use super::StoreError;

/// How long opening keeps retrying a SQLite file that another opener has locked.
pub const OPEN_RETRY_FOR: Duration = Duration::from_secs(30);

/// Connections per process on PostgreSQL: a `serve` and a `worker` each hold at most this many,
/// so a few replicas stay well inside the server's default `max_connections` (100).
const POSTGRES_CONNECTIONS: u32 = 10;

/// How long a query waits for a free (or new) connection before the request is answered 503:
/// bounded, so an unreachable database is reported instead of hanging every request.
const POSTGRES_ACQUIRE_TIMEOUT: Duration = Duration::from_secs(5);

/// Whether `url` names a PostgreSQL database.
pub(crate) fn is_postgres(url: &str) -> bool {
    url.starts_with("postgres://") || url.starts_with("postgresql://")
}

/// `url` with the password of its user info replaced by `****`, for messages and logs.
pub fn mask_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let authority_end = rest.find(['/', '?', '#']).unwrap_or(rest.len());
    let (authority, tail) = rest.split_at(authority_end);
    let Some((user_info, host)) = authority.rsplit_once('@') else {
        return url.to_owned();
    };
    match user_info.split_once(':') {
        Some((user, _password)) => format!("{scheme}://{user}:****@{host}{tail}"),
        None => url.to_owned(),
    }
}

/// Opens and migrates a PostgreSQL database. sqlx's migrator holds an advisory lock while it
/// runs, so replicas started together apply each migration once.
pub(crate) async fn postgres(url: &str) -> Result<PgPool, StoreError> {
    let unreachable = |e: &dyn std::fmt::Display| {
        StoreError::Unavailable(format!(
            "cannot open the database at {}: {e}",
            mask_password(url)
        ))
    };
    let options = PgConnectOptions::from_str(url).map_err(|e| unreachable(&e))?;
    // One connection first, so that a server that cannot be reached is reported with why
    // (refused, unknown host, bad password) rather than as the pool's timeout.
    match tokio::time::timeout(POSTGRES_ACQUIRE_TIMEOUT, options.connect()).await {
        Ok(Ok(first)) => first.close().await.map_err(|e| unreachable(&e))?,
        Ok(Err(e)) => return Err(unreachable(&e)),
        Err(_) => return Err(unreachable(&"no answer within 5 s")),
    }
    let pool = PgPoolOptions::new()
        .max_connections(POSTGRES_CONNECTIONS)
        .acquire_timeout(POSTGRES_ACQUIRE_TIMEOUT)
        .connect_with(options)
        .await
        .map_err(|e| unreachable(&e))?;
    if let Err(e) = sqlx::migrate!("../migrations/postgres").run(&pool).await {
        pool.close().await;
        return Err(StoreError::Other(anyhow::anyhow!(
            "migrating the database at {}: {e}",
            mask_password(url)
        )));
    }
    Ok(pool)
}

/// Opens (creating the file if missing) and migrates a SQLite database, in WAL mode with foreign
/// keys on.
///
/// Several processes may open a fresh file at once (`serve` and `worker` started together).
/// Switching a new file to WAL takes an exclusive lock that SQLite's busy timeout does not wait
/// for, so the losers get "database is locked" at once; such an open is retried for up to
/// [`OPEN_RETRY_FOR`] rather than failing the process.
pub(crate) async fn sqlite(url: &str) -> Result<SqlitePool, StoreError> {
    let deadline = tokio::time::Instant::now() + OPEN_RETRY_FOR;
    let mut pause = Duration::from_millis(5);
    loop {
        match sqlite_once(url).await {
            Err(OpenError::Busy(e)) if tokio::time::Instant::now() < deadline => {
                tracing::debug!(error = %e, "database busy while opening; retrying");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_millis(200));
            }
            Err(OpenError::Busy(e)) => return Err(e.into()),
            Err(OpenError::Failed(e)) => return Err(e),
            Ok(pool) => return Ok(pool),
        }
    }
}

async fn sqlite_once(url: &str) -> Result<SqlitePool, OpenError> {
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
        sqlx::migrate!("../migrations/sqlite")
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
    Ok(pool)
}

/// Why one attempt to open a SQLite file failed: locked by another opener (worth retrying), or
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
    db.code().is_some_and(|c| is_sqlite_busy_code(&c))
}

/// Whether a database error code is SQLite's BUSY or LOCKED (numeric codes; PostgreSQL's are
/// five characters with letters or a leading class that is never all digits below 256).
pub(crate) fn is_sqlite_busy_code(code: &str) -> bool {
    code.len() < 5 && code.parse::<i32>().is_ok_and(|c| matches!(c & 0xff, 5 | 6))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_password_is_masked() {
        assert_eq!(
            mask_password("postgres://mtgp:s3cret@db.lab:5432/mtgp?sslmode=require"),
            "postgres://mtgp:****@db.lab:5432/mtgp?sslmode=require"
        );
        assert_eq!(
            mask_password("postgresql://a:b:c@[::1]/x"),
            "postgresql://a:****@[::1]/x"
        );
        assert_eq!(
            mask_password("postgres://postgres@127.0.0.1/test"),
            "postgres://postgres@127.0.0.1/test"
        );
        assert_eq!(mask_password("sqlite://mtgp.db"), "sqlite://mtgp.db");
        assert!(is_postgres("postgresql://h/d") && !is_postgres("sqlite::memory:"));
    }
}
