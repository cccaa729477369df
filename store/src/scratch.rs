//! Throw-away PostgreSQL databases for tests and benchmarks: each one created on the server that
//! `MTGP_TEST_POSTGRES_URL` names, under a fresh name, and dropped when its handle is.
//!
//! Without that variable the PostgreSQL half of a test suite does not run, and says so once on
//! the terminal; with it, a server that cannot be reached fails the tests.

use std::io::Write;
use std::str::FromStr;
use std::sync::Once;

use sqlx::postgres::PgConnectOptions;
use sqlx::{ConnectOptions, Connection};

/// The variable naming the server (any database on it that the user may connect to).
pub const ENV: &str = "MTGP_TEST_POSTGRES_URL";

/// A database made for one test; dropped (its connections ended) with the handle.
#[derive(Debug)]
pub struct ScratchDatabase {
    admin: String,
    name: String,
    url: String,
}

impl ScratchDatabase {
    /// A fresh database on the server of [`ENV`], or `None` (with a note on stderr, printed once
    /// per process) when the variable is unset. Panics when the server cannot be reached.
    pub async fn from_env() -> Option<Self> {
        let Ok(admin) = std::env::var(ENV) else {
            static NOTE: Once = Once::new();
            NOTE.call_once(|| {
                // Straight to the terminal: the test harness captures `eprintln!`.
                let _ = writeln!(
                    std::io::stderr().lock(),
                    "note: {ENV} is not set, so the PostgreSQL half of these tests was not run"
                );
            });
            return None;
        };
        Some(
            Self::create(&admin)
                .await
                .unwrap_or_else(|e| panic!("creating a test database on {admin}: {e}")),
        )
    }

    /// A fresh database on the server `admin` names.
    pub async fn create(admin: &str) -> Result<Self, sqlx::Error> {
        let name = format!("mtgp_test_{}", uuid::Uuid::new_v4().simple());
        let mut conn = PgConnectOptions::from_str(admin)?.connect().await?;
        sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
            .execute(&mut conn)
            .await?;
        conn.close().await?;
        let url = with_database(admin, &name);
        Ok(Self {
            admin: admin.to_owned(),
            name,
            url,
        })
    }

    /// [`create`](Self::create) from any context, async or not (on a thread of its own).
    pub fn create_blocking(admin: &str) -> Result<Self, anyhow::Error> {
        let admin = admin.to_owned();
        std::thread::spawn(move || {
            tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?
                .block_on(Self::create(&admin))
                .map_err(anyhow::Error::from)
        })
        .join()
        .map_err(|_| anyhow::anyhow!("the thread creating a test database panicked"))?
    }

    /// Ends every connection to this database (`pg_terminate_backend`, as a restart of the
    /// server would end them); returns how many there were.
    pub async fn terminate_connections(&self) -> Result<u64, sqlx::Error> {
        let mut conn = PgConnectOptions::from_str(&self.admin)?.connect().await?;
        let ended: Vec<(bool,)> = sqlx::query_as(
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity \
             WHERE datname = $1 AND pid <> pg_backend_pid()",
        )
        .bind(&self.name)
        .fetch_all(&mut conn)
        .await?;
        conn.close().await?;
        Ok(ended.into_iter().filter(|(ok,)| *ok).count() as u64)
    }

    /// Its URL.
    pub fn url(&self) -> &str {
        &self.url
    }
}

impl Drop for ScratchDatabase {
    fn drop(&mut self) {
        let admin = self.admin.clone();
        let name = self.name.clone();
        // On a thread of its own: the handle may be dropped inside an async runtime, which must
        // not be blocked on from within.
        let dropped = std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            runtime.block_on(async {
                let mut conn = PgConnectOptions::from_str(&admin)?.connect().await?;
                sqlx::query(sqlx::AssertSqlSafe(format!(
                    "DROP DATABASE IF EXISTS {name} WITH (FORCE)"
                )))
                .execute(&mut conn)
                .await?;
                conn.close().await?;
                Ok::<_, anyhow::Error>(())
            })
        })
        .join();
        if !matches!(dropped, Ok(Ok(()))) {
            let _ = writeln!(
                std::io::stderr().lock(),
                "warning: the test database {} was not dropped",
                self.name
            );
        }
    }
}

/// `url` with its database (the path) replaced by `name`, the query kept.
fn with_database(url: &str, name: &str) -> String {
    let (scheme, rest) = url.split_once("://").unwrap_or(("postgres", url));
    let (before_query, query) = match rest.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (rest, None),
    };
    let authority = before_query.split('/').next().unwrap_or(before_query);
    match query {
        Some(q) => format!("{scheme}://{authority}/{name}?{q}"),
        None => format!("{scheme}://{authority}/{name}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_database_is_replaced_and_the_rest_kept() {
        assert_eq!(
            with_database("postgres://postgres@127.0.0.1:5432/test", "x"),
            "postgres://postgres@127.0.0.1:5432/x"
        );
        assert_eq!(
            with_database("postgresql://u:p@h/db?sslmode=disable", "x"),
            "postgresql://u:p@h/x?sslmode=disable"
        );
        assert_eq!(with_database("postgres://h", "x"), "postgres://h/x");
    }
}
