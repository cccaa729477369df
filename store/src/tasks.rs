//! Tasks: the loads of a dataset, with free attributes.

use serde::Serialize;
use sqlx::FromRow;

use super::backend::{BeginWrite, Conn, with_conn, with_pool};

use super::idempotency::{KeptWrite, keep};
use super::{Store, StoreError, now_text, on_unique};

/// A task with its row count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Task {
    /// Internal id.
    #[serde(skip)]
    pub id: i64,
    /// Name, unique in its dataset.
    pub name: String,
    /// Free attributes, e.g. `{"load_g": 430}`.
    pub attributes: serde_json::Map<String, serde_json::Value>,
    /// Observations of this task.
    pub observation_count: i64,
    /// RFC 3339.
    pub created_at: String,
}

#[derive(FromRow)]
struct TaskRow {
    id: i64,
    name: String,
    attributes: String,
    observation_count: i64,
    created_at: String,
}

impl TryFrom<TaskRow> for Task {
    type Error = StoreError;
    fn try_from(r: TaskRow) -> Result<Self, StoreError> {
        Ok(Task {
            id: r.id,
            name: r.name,
            attributes: serde_json::from_str(&r.attributes)?,
            observation_count: r.observation_count,
            created_at: r.created_at,
        })
    }
}

/// Inserts a task inside a transaction; a duplicate name is a conflict. Returns its id.
pub(crate) async fn insert_task(
    conn: impl Into<Conn<'_>>,
    dataset_id: &str,
    name: &str,
    attributes: &serde_json::Map<String, serde_json::Value>,
) -> Result<i64, StoreError> {
    with_conn!(conn, |conn, d| {
        let (id,): (i64,) = sqlx::query_as(
            "INSERT INTO tasks (dataset_id, name, attributes, created_at) VALUES ($1, $2, $3, $4) \
         RETURNING id",
        )
        .bind(dataset_id)
        .bind(name)
        .bind(serde_json::to_string(attributes)?)
        .bind(now_text())
        .fetch_one(conn)
        .await
        .map_err(|e| on_unique(e, || format!("a task named {name:?} already exists")))?;
        Ok(id)
    })
}

/// Creates a task unless one of that name exists (two uploads may create the same new task at
/// once: both then see it created).
pub(crate) async fn ensure_task(
    conn: impl Into<Conn<'_>>,
    dataset_id: &str,
    name: &str,
    attributes: &serde_json::Map<String, serde_json::Value>,
) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        sqlx::query(
            "INSERT INTO tasks (dataset_id, name, attributes, created_at) VALUES ($1, $2, $3, $4) \
         ON CONFLICT (dataset_id, name) DO NOTHING",
        )
        .bind(dataset_id)
        .bind(name)
        .bind(serde_json::to_string(attributes)?)
        .bind(now_text())
        .execute(conn)
        .await?;
        Ok(())
    })
}

/// Ids of a dataset's tasks by name (without counting rows: an upload needs only these).
pub(crate) async fn task_ids(
    conn: impl Into<Conn<'_>>,
    dataset_id: &str,
) -> Result<Vec<(String, i64)>, StoreError> {
    with_conn!(conn, |conn, d| {
        Ok(
            sqlx::query_as("SELECT name, id FROM tasks WHERE dataset_id = $1")
                .bind(dataset_id)
                .fetch_all(conn)
                .await?,
        )
    })
}

/// Every task of a dataset in creation order, with row counts.
pub(crate) async fn tasks_of(
    conn: impl Into<Conn<'_>>,
    dataset_id: &str,
) -> Result<Vec<Task>, StoreError> {
    with_conn!(conn, |conn, d| {
        let rows: Vec<TaskRow> = sqlx::query_as(
            "SELECT t.id, t.name, t.attributes, t.created_at, \
         (SELECT COUNT(*) FROM observations o WHERE o.task_id = t.id) AS observation_count \
         FROM tasks t WHERE t.dataset_id = $1 ORDER BY t.id",
        )
        .bind(dataset_id)
        .fetch_all(conn)
        .await?;
        rows.into_iter().map(Task::try_from).collect()
    })
}

impl Store {
    /// Creates a task in a dataset.
    #[tracing::instrument(skip_all, fields(dataset_id, name))]
    pub async fn create_task(
        &self,
        dataset_id: &str,
        name: &str,
        attributes: &serde_json::Map<String, serde_json::Value>,
        kept: Option<&KeptWrite>,
    ) -> Result<Task, StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let id = insert_task(&mut *tx, dataset_id, name, attributes).await?;
            keep(&mut *tx, kept, &format!("{dataset_id}/{id}")).await?;
            tx.commit().await?;
            Ok(Task {
                id,
                name: name.to_owned(),
                attributes: attributes.clone(),
                observation_count: 0,
                created_at: now_text(),
            })
        })
    }

    /// Every task of a dataset in creation order, with row counts.
    #[tracing::instrument(skip_all, fields(dataset_id))]
    pub async fn tasks(&self, dataset_id: &str) -> Result<Vec<Task>, StoreError> {
        with_pool!(self, |pool, d| {
            let mut conn = pool.acquire().await?;
            tasks_of(&mut *conn, dataset_id).await
        })
    }
}
