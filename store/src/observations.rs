//! Observations: one row of a task, a value for every column of its dataset.

use std::collections::HashMap;

use serde::Serialize;
use sqlx::{FromRow, QueryBuilder};

use super::backend::{BeginWrite, Conn, with_conn, with_pool};

use super::idempotency::{KeptWrite, keep};
use super::tasks::{ensure_task, task_ids};
use super::{Store, StoreError};

/// A task to create along with an upload.
#[derive(Debug, Clone, PartialEq)]
pub struct NewTaskRow {
    /// Name.
    pub name: String,
    /// Free attributes.
    pub attributes: serde_json::Map<String, serde_json::Value>,
}

/// A row to insert: its task's name and a value per dataset column, in column order.
#[derive(Debug, Clone, PartialEq)]
pub struct NewObservation {
    /// The task's name.
    pub task: String,
    /// Values in the dataset's column order; `None` where the row has none (stored as `null`).
    pub values: Vec<Option<f64>>,
}

/// A stored row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// Id (increasing in insertion order; the paging cursor).
    pub id: i64,
    /// Its task's name.
    pub task: String,
    /// Values in the dataset's column order; `None` where the row has none.
    pub values: Vec<Option<f64>>,
}

#[derive(FromRow)]
struct ObservationRow {
    id: i64,
    task: String,
    vals: String,
}

/// Rows per multi-row `INSERT` (3 parameters each, well under either backend's limit).
const INSERT_CHUNK: usize = 200;

/// Creates `new_tasks` and inserts `rows` inside the caller's transaction. Every row's task must
/// exist afterwards (else [`StoreError::NotFound`]). Returns the number of rows inserted.
pub(crate) async fn insert_rows(
    conn: impl Into<Conn<'_>>,
    dataset_id: &str,
    new_tasks: &[NewTaskRow],
    rows: &[NewObservation],
) -> Result<usize, StoreError> {
    with_conn!(conn, |conn, d| {
        // One upload into a dataset at a time (SQLite's write lock gives that already): the
        // rows' ids then commit in increasing order, so a reader paging by id never skips a row
        // that a slower upload commits later under a smaller id.
        if let Some(lock) = d.lock_dataset_for_rows {
            sqlx::query(lock)
                .bind(dataset_id)
                .execute(&mut *conn)
                .await?;
        }
        for task in new_tasks {
            ensure_task(&mut *conn, dataset_id, &task.name, &task.attributes).await?;
        }
        let ids: HashMap<String, i64> = task_ids(&mut *conn, dataset_id)
            .await?
            .into_iter()
            .collect();
        let mut encoded = Vec::with_capacity(rows.len());
        for row in rows {
            let task_id = *ids
                .get(&row.task)
                .ok_or_else(|| StoreError::NotFound(format!("task {:?}", row.task)))?;
            encoded.push((task_id, serde_json::to_string(&row.values)?));
        }
        for chunk in encoded.chunks(INSERT_CHUNK) {
            let mut insert =
                QueryBuilder::new("INSERT INTO observations (dataset_id, task_id, vals) ");
            insert.push_values(chunk, |mut b, (task_id, vals)| {
                b.push_bind(dataset_id).push_bind(*task_id).push_bind(vals);
            });
            insert.build().execute(&mut *conn).await?;
        }
        Ok(rows.len())
    })
}

impl Store {
    /// Creates `new_tasks` and inserts `rows`, all or nothing, in one transaction.
    #[tracing::instrument(skip_all, fields(dataset_id, rows = rows.len()))]
    pub async fn insert_observations(
        &self,
        dataset_id: &str,
        new_tasks: &[NewTaskRow],
        rows: &[NewObservation],
        kept: Option<&KeptWrite>,
    ) -> Result<usize, StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let n = insert_rows(&mut *tx, dataset_id, new_tasks, rows).await?;
            keep(&mut *tx, kept, &n.to_string()).await?;
            tx.commit().await?;
            Ok(n)
        })
    }

    /// Up to `limit` rows of a dataset with ids above `after`, optionally of one task, by id.
    #[tracing::instrument(skip_all, fields(dataset_id, limit))]
    pub async fn observations_page(
        &self,
        dataset_id: &str,
        task: Option<&str>,
        after: i64,
        limit: i64,
    ) -> Result<Vec<Observation>, StoreError> {
        with_pool!(self, |pool, d| {
            let rows: Vec<ObservationRow> = sqlx::query_as(
                "SELECT o.id, t.name AS task, o.vals FROM observations o \
             JOIN tasks t ON t.id = o.task_id \
             WHERE o.dataset_id = $1 AND o.id > $2 AND ($3 IS NULL OR t.name = $3) \
             ORDER BY o.id LIMIT $4",
            )
            .bind(dataset_id)
            .bind(after)
            .bind(task)
            .bind(limit)
            .fetch_all(pool)
            .await?;
            rows.into_iter()
                .map(|r| {
                    Ok(Observation {
                        id: r.id,
                        task: r.task,
                        values: serde_json::from_str(&r.vals)?,
                    })
                })
                .collect()
        })
    }

    /// Every row of a dataset, by id.
    #[tracing::instrument(skip_all, fields(dataset_id))]
    pub async fn all_observations(&self, dataset_id: &str) -> Result<Vec<Observation>, StoreError> {
        self.observations_page(dataset_id, None, i64::MIN, i64::MAX)
            .await
    }
}
