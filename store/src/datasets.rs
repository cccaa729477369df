//! Datasets: a named table of numeric columns.

use serde::Serialize;
use sqlx::FromRow;

use super::backend::{BeginWrite, with_pool};
use super::idempotency::{KeptWrite, forget, keep};
use super::{Store, StoreError, new_id, now_text, on_unique};

/// A dataset with its row counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dataset {
    /// Id.
    pub id: String,
    /// Unique name.
    pub name: String,
    /// Column names, in row order.
    pub columns: Vec<String>,
    /// Free text.
    pub description: Option<String>,
    /// Number of tasks.
    pub task_count: i64,
    /// Number of observations.
    pub observation_count: i64,
    /// RFC 3339.
    pub created_at: String,
}

#[derive(FromRow)]
struct DatasetRow {
    id: String,
    name: String,
    columns: String,
    description: Option<String>,
    task_count: i64,
    observation_count: i64,
    created_at: String,
}

impl TryFrom<DatasetRow> for Dataset {
    type Error = StoreError;
    fn try_from(r: DatasetRow) -> Result<Self, StoreError> {
        Ok(Dataset {
            id: r.id,
            name: r.name,
            columns: serde_json::from_str(&r.columns)?,
            description: r.description,
            task_count: r.task_count,
            observation_count: r.observation_count,
            created_at: r.created_at,
        })
    }
}

macro_rules! select_datasets {
    () => {
        "SELECT d.id, d.name, d.columns, d.description, d.created_at, \
         (SELECT COUNT(*) FROM tasks t WHERE t.dataset_id = d.id) AS task_count, \
         (SELECT COUNT(*) FROM observations o WHERE o.dataset_id = d.id) AS observation_count \
         FROM datasets d"
    };
}

impl Store {
    /// Creates a dataset; a duplicate name is a conflict.
    #[tracing::instrument(skip_all, fields(name))]
    pub async fn create_dataset(
        &self,
        name: &str,
        columns: &[String],
        description: Option<&str>,
        kept: Option<&KeptWrite>,
    ) -> Result<Dataset, StoreError> {
        with_pool!(self, |pool, d| {
            let id = new_id();
            let mut tx = pool.begin_write().await?;
            sqlx::query(
                "INSERT INTO datasets (id, name, columns, description, created_at) \
             VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(&id)
            .bind(name)
            .bind(serde_json::to_string(columns)?)
            .bind(description)
            .bind(now_text())
            .execute(&mut *tx)
            .await
            .map_err(|e| on_unique(e, || format!("a dataset named {name:?} already exists")))?;
            keep(&mut *tx, kept, &id).await?;
            tx.commit().await?;
            self.dataset(&id).await
        })
    }

    /// Every dataset, oldest first.
    #[tracing::instrument(skip_all)]
    pub async fn datasets(&self) -> Result<Vec<Dataset>, StoreError> {
        with_pool!(self, |pool, d| {
            let rows: Vec<DatasetRow> =
                sqlx::query_as(concat!(select_datasets!(), " ORDER BY d.created_at, d.id"))
                    .fetch_all(pool)
                    .await?;
            rows.into_iter().map(Dataset::try_from).collect()
        })
    }

    /// The dataset whose id or, failing that, name is `key`.
    #[tracing::instrument(skip_all, fields(key))]
    pub async fn dataset(&self, key: &str) -> Result<Dataset, StoreError> {
        with_pool!(self, |pool, d| {
            let row: Option<DatasetRow> = sqlx::query_as(concat!(
                select_datasets!(),
                " WHERE d.id = $1 OR d.name = $1 ORDER BY (d.id = $1) DESC LIMIT 1"
            ))
            .bind(key)
            .fetch_optional(pool)
            .await?;
            row.ok_or_else(|| StoreError::NotFound(format!("dataset {key:?}")))?
                .try_into()
        })
    }

    /// Deletes a dataset with its tasks and observations; a conflict while one of its models is
    /// queued or training. Models already trained keep their own copy of the rows.
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn delete_dataset(&self, id: &str) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            if let Some(lock) = d.lock_dataset {
                sqlx::query(lock).bind(id).execute(&mut *tx).await?;
            }
            let (busy,): (i64,) = sqlx::query_as(
            "SELECT COUNT(*) FROM models WHERE dataset_id = $1 AND status IN ('queued', 'training')",
        )
        .bind(id)
        .fetch_one(&mut *tx)
        .await?;
            if busy > 0 {
                return Err(StoreError::Conflict(format!(
                    "{busy} model(s) are still training on this dataset"
                )));
            }
            let done = sqlx::query("DELETE FROM datasets WHERE id = $1")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            if done.rows_affected() == 0 {
                return Err(StoreError::NotFound(format!("dataset {id:?}")));
            }
            forget(&mut *tx, id).await?;
            tx.commit().await?;
            Ok(())
        })
    }
}
