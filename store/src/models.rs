//! Models: config, status, error, the training report, and one serialized fitted GP per output.

use serde::Serialize;
use sqlx::FromRow;

use super::backend::{BeginWrite, Conn, with_conn, with_pool};
use super::idempotency::{KeptWrite, forget, keep};
use super::jobs::notify_jobs;
use super::observations::{NewObservation, NewTaskRow, insert_rows};
use super::{ModelStatus, Store, StoreError, now_text};

/// A stored model (without its snapshot of training rows, which only training reads).
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct ModelRecord {
    /// Id.
    pub id: String,
    /// Optional name.
    pub name: Option<String>,
    /// The dataset it was trained on (None once that dataset is deleted).
    pub dataset_id: Option<String>,
    /// The model it was adapted from.
    pub parent_id: Option<String>,
    /// The config as posted (JSON text).
    pub config: String,
    /// Where the model is in its life.
    pub status: ModelStatus,
    /// Why it failed.
    pub error: Option<String>,
    /// The training report (JSON text), once ready.
    pub training: Option<String>,
    /// RFC 3339.
    pub created_at: String,
    /// RFC 3339.
    pub updated_at: String,
}

/// One output's fitted GP.
#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct ModelOutput {
    /// The output column.
    pub output: String,
    /// The serialized fitted model (JSON text).
    pub fitted: String,
    /// This output's training report (JSON text).
    pub report: String,
}

/// A model to queue: one training job per output is created with it.
#[derive(Debug, Clone)]
pub struct NewModel {
    /// Id.
    pub id: String,
    /// Optional name.
    pub name: Option<String>,
    /// The dataset.
    pub dataset_id: Option<String>,
    /// The parent model, for adapted or retrained models.
    pub parent_id: Option<String>,
    /// Config (JSON text).
    pub config: String,
    /// The training rows (JSON text).
    pub snapshot: String,
    /// The output columns, one job each.
    pub outputs: Vec<String>,
}

/// A ready model made without training (adaptation), stored with the rows it adds to its dataset.
#[derive(Debug, Clone)]
pub struct ReadyModel {
    /// The model.
    pub model: NewModel,
    /// The training report (JSON text).
    pub training: String,
    /// One fitted GP per output.
    pub outputs: Vec<ModelOutput>,
}

const COLUMNS: &str = "SELECT id, name, dataset_id, parent_id, config, status, error, training, \
                       created_at, updated_at FROM models";

async fn insert_model(
    conn: impl Into<Conn<'_>>,
    m: &NewModel,
    status: ModelStatus,
    training: Option<&str>,
) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        let now = now_text();
        sqlx::query(
        "INSERT INTO models (id, name, dataset_id, parent_id, config, snapshot, status, training, \
         created_at, updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $9)",
    )
    .bind(&m.id)
    .bind(&m.name)
    .bind(&m.dataset_id)
    .bind(&m.parent_id)
    .bind(&m.config)
    .bind(&m.snapshot)
    .bind(status)
    .bind(training)
    .bind(&now)
    .execute(conn)
    .await?;
        Ok(())
    })
}

impl Store {
    /// Stores a queued model and its jobs, and optionally (for a retrain from adaptation) new rows
    /// of its dataset, in one transaction; [`StoreError::AtCapacity`] when `cap` models of its
    /// dataset are already queued or training (counted in that transaction, under the dataset's
    /// lock, so concurrent creations through any process cannot both take the last slot).
    #[tracing::instrument(skip_all, fields(model_id = %m.id))]
    pub async fn create_model(
        &self,
        m: &NewModel,
        new_tasks: &[NewTaskRow],
        rows: &[NewObservation],
        kept: Option<&KeptWrite>,
        cap: Option<usize>,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            keep(&mut *tx, kept, &m.id).await?;
            if let (Some(cap), Some(dataset_id)) = (cap, &m.dataset_id) {
                if let Some(lock) = d.lock_dataset_for_rows {
                    sqlx::query(lock).bind(dataset_id).execute(&mut *tx).await?;
                }
                let (busy,): (i64,) = sqlx::query_as(
                    "SELECT COUNT(*) FROM models WHERE dataset_id = $1 \
                     AND status IN ('queued', 'training')",
                )
                .bind(dataset_id)
                .fetch_one(&mut *tx)
                .await?;
                if busy >= cap as i64 {
                    return Err(StoreError::AtCapacity { busy });
                }
            }
            if let Some(dataset_id) = &m.dataset_id
                && !rows.is_empty()
            {
                insert_rows(&mut *tx, dataset_id, new_tasks, rows).await?;
            }
            insert_model(&mut *tx, m, ModelStatus::Queued, None).await?;
            let now = now_text();
            for output in &m.outputs {
                sqlx::query(
                    "INSERT INTO jobs (model_id, output, state, attempts, created_at, updated_at) \
                 VALUES ($1, $2, 'queued', 0, $3, $3)",
                )
                .bind(&m.id)
                .bind(output)
                .bind(&now)
                .execute(&mut *tx)
                .await?;
            }
            notify_jobs(&mut *tx).await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Stores a ready model with its fitted outputs and the new task and rows it adds to its
    /// dataset, in one transaction.
    #[tracing::instrument(skip_all, fields(model_id = %r.model.id))]
    pub async fn create_ready_model(
        &self,
        r: &ReadyModel,
        new_tasks: &[NewTaskRow],
        rows: &[NewObservation],
        kept: Option<&KeptWrite>,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            keep(&mut *tx, kept, &r.model.id).await?;
            if let Some(dataset_id) = &r.model.dataset_id {
                insert_rows(&mut *tx, dataset_id, new_tasks, rows).await?;
            }
            insert_model(&mut *tx, &r.model, ModelStatus::Ready, Some(&r.training)).await?;
            for o in &r.outputs {
                sqlx::query(
                "INSERT INTO model_outputs (model_id, output, fitted, report) VALUES ($1, $2, $3, $4)",
            )
            .bind(&r.model.id)
            .bind(&o.output)
            .bind(&o.fitted)
            .bind(&o.report)
            .execute(&mut *tx)
            .await?;
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// The model `id`.
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn model(&self, id: &str) -> Result<ModelRecord, StoreError> {
        with_pool!(self, |pool, d| {
            sqlx::query_as(sqlx::AssertSqlSafe(format!("{COLUMNS} WHERE id = $1")))
                .bind(id)
                .fetch_optional(pool)
                .await?
                .ok_or_else(|| StoreError::NotFound(format!("model {id:?}")))
        })
    }

    /// Every model, oldest first.
    #[tracing::instrument(skip_all)]
    pub async fn models(&self) -> Result<Vec<ModelRecord>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(sqlx::AssertSqlSafe(format!(
                "{COLUMNS} ORDER BY created_at, id"
            )))
            .fetch_all(pool)
            .await?)
        })
    }

    /// The ready models whose status changed at or after `since` (RFC 3339 text, as
    /// [`crate::now_text`] writes it; `""` for every ready model), newest first, with that time.
    #[tracing::instrument(skip_all)]
    pub async fn ready_models_since(
        &self,
        since: &str,
    ) -> Result<Vec<(String, String)>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(
                "SELECT id, updated_at FROM models WHERE status = 'ready' AND updated_at >= $1 \
             ORDER BY updated_at DESC, id",
            )
            .bind(since)
            .fetch_all(pool)
            .await?)
        })
    }

    /// The training rows a model was created with (JSON text).
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn model_snapshot(&self, id: &str) -> Result<String, StoreError> {
        with_pool!(self, |pool, d| {
            let row: Option<(String,)> =
                sqlx::query_as("SELECT snapshot FROM models WHERE id = $1")
                    .bind(id)
                    .fetch_optional(pool)
                    .await?;
            Ok(row
                .ok_or_else(|| StoreError::NotFound(format!("model {id:?}")))?
                .0)
        })
    }

    /// The fitted outputs of a model, by output name.
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn model_outputs(&self, id: &str) -> Result<Vec<ModelOutput>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(
            "SELECT output, fitted, report FROM model_outputs WHERE model_id = $1 ORDER BY output",
        )
        .bind(id)
        .fetch_all(pool)
        .await?)
        })
    }

    /// Cancels a queued or training model and its unfinished jobs (a running job stops at its next
    /// heartbeat). Cancelling a cancelled model is a no-op; a ready or failed one is a conflict.
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn cancel_model(&self, id: &str) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let (status,): (ModelStatus,) = sqlx::query_as(d.model_status_locked)
                .bind(id)
                .fetch_optional(&mut *tx)
                .await?
                .ok_or_else(|| StoreError::NotFound(format!("model {id:?}")))?;
            match status {
                ModelStatus::Cancelled => return Ok(()),
                ModelStatus::Queued | ModelStatus::Training => {}
                other => return Err(StoreError::Conflict(format!("model is already {other}"))),
            }
            let now = now_text();
            sqlx::query("UPDATE models SET status = 'cancelled', updated_at = $2 WHERE id = $1")
                .bind(id)
                .bind(&now)
                .execute(&mut *tx)
                .await?;
            sqlx::query(
                "UPDATE jobs SET state = 'cancelled', updated_at = $2 \
             WHERE model_id = $1 AND state = 'queued'",
            )
            .bind(id)
            .bind(&now)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Deletes a model that is not queued or training (those are a conflict: cancel them first).
    /// Its children keep their own rows and lose only the parent link.
    #[tracing::instrument(skip_all, fields(id))]
    pub async fn delete_model(&self, id: &str) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let (status,): (ModelStatus,) = sqlx::query_as(d.model_status_locked)
                .bind(id)
                .fetch_optional(&mut *tx)
                .await?
                .ok_or_else(|| StoreError::NotFound(format!("model {id:?}")))?;
            if status.is_active() {
                return Err(StoreError::Conflict(format!(
                    "model is {status}; cancel it before deleting"
                )));
            }
            sqlx::query("DELETE FROM models WHERE id = $1")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            forget(&mut *tx, id).await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Which of `ids` name stored models: what a replica checks its cached models against, so a
    /// model deleted through another replica stops answering here too.
    #[tracing::instrument(skip_all, fields(ids = ids.len()))]
    pub async fn existing_models(&self, ids: &[String]) -> Result<Vec<String>, StoreError> {
        with_pool!(self, |pool, d| {
            let mut found = Vec::with_capacity(ids.len());
            for chunk in ids.chunks(500) {
                let mut query = sqlx::QueryBuilder::new("SELECT id FROM models WHERE id IN (");
                let mut list = query.separated(", ");
                for id in chunk {
                    list.push_bind(id);
                }
                query.push(")");
                let rows: Vec<(String,)> = query.build_query_as().fetch_all(pool).await?;
                found.extend(rows.into_iter().map(|(id,)| id));
            }
            Ok(found)
        })
    }
}
