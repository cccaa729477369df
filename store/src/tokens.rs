//! API tokens: a name, a scope and the SHA-256 of the secret (never the secret itself).

use sqlx::FromRow;

use super::backend::with_pool;
use super::{Store, StoreError, new_id, now_text, on_unique};

/// A token as listed: everything but its hash.
#[derive(Debug, Clone, PartialEq, Eq, FromRow)]
pub struct TokenRecord {
    /// Id.
    pub id: String,
    /// Optional unique name.
    pub name: Option<String>,
    /// `read` or `write`.
    pub scope: String,
    /// RFC 3339.
    pub created_at: String,
    /// RFC 3339, once revoked.
    pub revoked_at: Option<String>,
}

/// An active token found by its hash.
#[derive(Debug, Clone, PartialEq, Eq, FromRow)]
pub struct ActiveToken {
    /// Id.
    pub id: String,
    /// `read` or `write`.
    pub scope: String,
    /// The stored hash (lowercase hex), for the caller's constant-time comparison.
    pub token_hash: String,
}

/// The listed columns (a macro, since queries take static SQL).
macro_rules! columns {
    () => {
        "id, name, scope, created_at, revoked_at"
    };
}

impl Store {
    /// Stores a new token by its hash.
    pub async fn insert_token(
        &self,
        name: Option<&str>,
        scope: &str,
        token_hash: &str,
    ) -> Result<TokenRecord, StoreError> {
        with_pool!(self, |pool, d| {
            sqlx::query_as::<_, TokenRecord>(concat!(
                "INSERT INTO api_tokens (id, name, scope, token_hash, created_at) \
             VALUES ($1, $2, $3, $4, $5) RETURNING ",
                columns!()
            ))
            .bind(new_id())
            .bind(name)
            .bind(scope)
            .bind(token_hash)
            .bind(now_text())
            .fetch_one(pool)
            .await
            .map_err(|e| {
                on_unique(e, || match name {
                    Some(n) => format!("a token named \"{n}\" already exists"),
                    None => "a token with this hash already exists".into(),
                })
            })
        })
    }

    /// Every token, oldest first.
    pub async fn list_tokens(&self) -> Result<Vec<TokenRecord>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as::<_, TokenRecord>(concat!(
                "SELECT ",
                columns!(),
                " FROM api_tokens ORDER BY created_at, id"
            ))
            .fetch_all(pool)
            .await?)
        })
    }

    /// The unrevoked token with this hash, if any.
    pub async fn active_token(&self, token_hash: &str) -> Result<Option<ActiveToken>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as::<_, ActiveToken>(
                "SELECT id, scope, token_hash FROM api_tokens \
             WHERE token_hash = $1 AND revoked_at IS NULL",
            )
            .bind(token_hash)
            .fetch_optional(pool)
            .await?)
        })
    }

    /// How many tokens are not revoked.
    pub async fn active_token_count(&self) -> Result<i64, StoreError> {
        with_pool!(self, |pool, d| {
            let (n,): (i64,) =
                sqlx::query_as("SELECT COUNT(*) FROM api_tokens WHERE revoked_at IS NULL")
                    .fetch_one(pool)
                    .await?;
            Ok(n)
        })
    }

    /// Revokes the token with this id or name; revoking a revoked token is a conflict.
    pub async fn revoke_token(&self, id_or_name: &str) -> Result<TokenRecord, StoreError> {
        with_pool!(self, |pool, d| {
            let revoked = sqlx::query_as::<_, TokenRecord>(concat!(
                "UPDATE api_tokens SET revoked_at = $1 \
             WHERE (id = $2 OR name = $2) AND revoked_at IS NULL RETURNING ",
                columns!()
            ))
            .bind(now_text())
            .bind(id_or_name)
            .fetch_all(pool)
            .await?;
            match revoked.into_iter().next() {
                Some(one) => Ok(one),
                None => {
                    let exists: Option<(String,)> =
                        sqlx::query_as("SELECT id FROM api_tokens WHERE id = $1 OR name = $1")
                            .bind(id_or_name)
                            .fetch_optional(pool)
                            .await?;
                    match exists {
                        Some(_) => Err(StoreError::Conflict(format!(
                            "token \"{id_or_name}\" is already revoked"
                        ))),
                        None => Err(StoreError::NotFound(format!("token \"{id_or_name}\""))),
                    }
                }
            }
        })
    }

    /// Every stored hash, oldest token first: all the database keeps of the tokens themselves.
    pub async fn token_hashes(&self) -> Result<Vec<String>, StoreError> {
        with_pool!(self, |pool, d| {
            let rows: Vec<(String,)> =
                sqlx::query_as("SELECT token_hash FROM api_tokens ORDER BY created_at, id")
                    .fetch_all(pool)
                    .await?;
            Ok(rows.into_iter().map(|(h,)| h).collect())
        })
    }
}
