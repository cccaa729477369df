//! Training jobs: one row per model output with a state, an attempt count and a lease.
//!
//! A worker claims the oldest queued job with a single `UPDATE … RETURNING` (atomic in SQLite; on
//! PostgreSQL the inner `SELECT` takes `FOR UPDATE SKIP LOCKED`), extends its lease with every
//! heartbeat, and finishes it. A lease that runs out (the worker died) puts the job back in the queue,
//! and so, at once, does a lease whose holder is known to be dead (`jobs::owner` decides which).

use std::collections::BTreeMap;

use serde::Serialize;
use sqlx::FromRow;

use super::{JobState, ModelStatus, Store, StoreError, now_text};

/// A job may be claimed this many times; after that an expired lease fails it.
pub const MAX_ATTEMPTS: i64 = 3;

/// A claimed job.
#[derive(Debug, Clone, PartialEq, FromRow)]
pub struct ClaimedJob {
    /// Id.
    pub id: i64,
    /// Its model.
    pub model_id: String,
    /// The output column to fit.
    pub output: String,
    /// Claims so far, this one included.
    pub attempts: i64,
}

/// A job as shown with its model.
#[derive(Debug, Clone, PartialEq, Serialize, FromRow)]
pub struct JobRecord {
    /// The output column.
    pub output: String,
    /// Where the job is.
    pub state: JobState,
    /// Claims so far.
    pub attempts: i64,
    /// The last progress written (JSON text).
    pub progress: Option<String>,
}

/// Where a finished job leaves its model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Completion {
    /// Other outputs are still to be fitted.
    Partial,
    /// Every output is fitted: the model is ready.
    Ready,
    /// The model was cancelled or deleted meanwhile; the result was dropped.
    Dropped,
}

/// The running jobs `requeue_stale` sweeps ($1: lease ended before, $2: held by).
macro_rules! stale {
    () => {
        "state = 'running' AND (lease_expires_at < $1 OR lease_owner = $2)"
    };
}

impl Store {
    /// Claims the oldest queued job of a live model for `owner` until `lease_until` (unix ms).
    #[tracing::instrument(skip_all, fields(owner))]
    pub async fn claim_job(
        &self,
        owner: &str,
        lease_until: i64,
    ) -> Result<Option<ClaimedJob>, StoreError> {
        let now = now_text();
        let job: Option<ClaimedJob> = sqlx::query_as(
            "UPDATE jobs SET state = 'running', attempts = attempts + 1, lease_owner = $1, \
             lease_expires_at = $2, updated_at = $3 \
             WHERE id = (SELECT j.id FROM jobs j JOIN models m ON m.id = j.model_id \
                         WHERE j.state = 'queued' AND m.status IN ('queued', 'training') \
                         ORDER BY j.id LIMIT 1) \
             RETURNING id, model_id, output, attempts",
        )
        .bind(owner)
        .bind(lease_until)
        .bind(&now)
        .fetch_optional(self.pool())
        .await?;
        if let Some(job) = &job {
            sqlx::query(
                "UPDATE models SET status = 'training', updated_at = $2 \
                 WHERE id = $1 AND status = 'queued'",
            )
            .bind(&job.model_id)
            .bind(&now)
            .execute(self.pool())
            .await?;
        }
        Ok(job)
    }

    /// Extends a running job's lease and records its progress. Returns false when the job is no
    /// longer this owner's or its model was cancelled or deleted: the worker should stop.
    #[tracing::instrument(skip_all, fields(job_id))]
    pub async fn heartbeat(
        &self,
        job_id: i64,
        owner: &str,
        lease_until: i64,
        progress: Option<&str>,
    ) -> Result<bool, StoreError> {
        let done = sqlx::query(
            "UPDATE jobs SET lease_expires_at = $3, progress = COALESCE($4, progress), updated_at = $5 \
             WHERE id = $1 AND lease_owner = $2 AND state = 'running' \
             AND EXISTS (SELECT 1 FROM models m WHERE m.id = jobs.model_id AND m.status = 'training')",
        )
        .bind(job_id)
        .bind(owner)
        .bind(lease_until)
        .bind(progress)
        .bind(now_text())
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Stores a fitted output and marks its job succeeded; the last one makes the model ready with
    /// `training` built from every output's report.
    #[tracing::instrument(skip_all, fields(job_id))]
    pub async fn complete_job(
        &self,
        job: &ClaimedJob,
        fitted: &str,
        report: &str,
    ) -> Result<Completion, StoreError> {
        let mut tx = self.write_tx().await?;
        let status: Option<(ModelStatus,)> =
            sqlx::query_as("SELECT status FROM models WHERE id = $1")
                .bind(&job.model_id)
                .fetch_optional(&mut *tx)
                .await?;
        let now = now_text();
        if status.map(|s| s.0) != Some(ModelStatus::Training) {
            sqlx::query("UPDATE jobs SET state = 'cancelled', updated_at = $2 WHERE id = $1")
                .bind(job.id)
                .bind(&now)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            return Ok(Completion::Dropped);
        }
        sqlx::query(
            "INSERT INTO model_outputs (model_id, output, fitted, report) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (model_id, output) DO UPDATE SET fitted = excluded.fitted, report = excluded.report",
        )
        .bind(&job.model_id)
        .bind(&job.output)
        .bind(fitted)
        .bind(report)
        .execute(&mut *tx)
        .await?;
        sqlx::query(
            "UPDATE jobs SET state = 'succeeded', lease_owner = NULL, lease_expires_at = NULL, \
             updated_at = $2 WHERE id = $1",
        )
        .bind(job.id)
        .bind(&now)
        .execute(&mut *tx)
        .await?;
        let (left,): (i64,) = sqlx::query_as(
            "SELECT COUNT(*) FROM jobs WHERE model_id = $1 AND state <> 'succeeded'",
        )
        .bind(&job.model_id)
        .fetch_one(&mut *tx)
        .await?;
        let completion = if left == 0 {
            let reports: Vec<(String, String)> = sqlx::query_as(
                "SELECT output, report FROM model_outputs WHERE model_id = $1 ORDER BY output",
            )
            .bind(&job.model_id)
            .fetch_all(&mut *tx)
            .await?;
            let mut outputs = BTreeMap::new();
            for (output, report) in reports {
                outputs.insert(output, serde_json::from_str::<serde_json::Value>(&report)?);
            }
            let training = serde_json::json!({ "outputs": outputs });
            sqlx::query(
                "UPDATE models SET status = 'ready', training = $2, updated_at = $3 WHERE id = $1",
            )
            .bind(&job.model_id)
            .bind(training.to_string())
            .bind(&now)
            .execute(&mut *tx)
            .await?;
            Completion::Ready
        } else {
            Completion::Partial
        };
        tx.commit().await?;
        Ok(completion)
    }

    /// Fails a job and its model with `error`; the model's other unfinished jobs are cancelled.
    #[tracing::instrument(skip_all, fields(job_id))]
    pub async fn fail_job(&self, job: &ClaimedJob, error: &str) -> Result<(), StoreError> {
        let mut tx = self.write_tx().await?;
        let now = now_text();
        sqlx::query(
            "UPDATE jobs SET state = 'failed', error = $2, lease_owner = NULL, \
             lease_expires_at = NULL, updated_at = $3 WHERE id = $1",
        )
        .bind(job.id)
        .bind(error)
        .bind(&now)
        .execute(&mut *tx)
        .await?;
        fail_model(
            &mut tx,
            &job.model_id,
            &format!("output {}: {error}", job.output),
            &now,
        )
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Ends a job that stopped because its model was cancelled (only while `owner` holds it: a
    /// job whose lease ran out may already be another worker's).
    #[tracing::instrument(skip_all, fields(job_id))]
    pub async fn cancel_job(&self, job_id: i64, owner: &str) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE jobs SET state = 'cancelled', lease_owner = NULL, lease_expires_at = NULL, \
             updated_at = $2 WHERE id = $1 AND state = 'running' AND lease_owner = $3",
        )
        .bind(job_id)
        .bind(now_text())
        .bind(owner)
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// Hands a running job `owner` holds back to the queue (shutdown): the interrupted claim does
    /// not count.
    #[tracing::instrument(skip_all, fields(job_id))]
    pub async fn release_job(&self, job_id: i64, owner: &str) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE jobs SET state = 'queued', attempts = attempts - 1, lease_owner = NULL, \
             lease_expires_at = NULL, updated_at = $2 \
             WHERE id = $1 AND state = 'running' AND lease_owner = $3",
        )
        .bind(job_id)
        .bind(now_text())
        .bind(owner)
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// Puts running jobs whose lease ended before `now_ms` back in the queue, or fails them (and
    /// their models) once they have used up their attempts. Returns how many were re-queued.
    pub async fn requeue_expired(&self, now_ms: i64) -> Result<u64, StoreError> {
        self.requeue_stale(Some(now_ms), None).await
    }

    /// Puts every running job `owner` holds back in the queue (or fails it once its attempts are
    /// used up), whatever its lease: for an owner known to be dead (e.g. after `kill -9`).
    pub async fn requeue_owner(&self, owner: &str) -> Result<u64, StoreError> {
        self.requeue_stale(None, Some(owner)).await
    }

    /// The distinct holders of running jobs.
    #[tracing::instrument(skip_all)]
    pub async fn running_owners(&self) -> Result<Vec<String>, StoreError> {
        let owners: Vec<(String,)> = sqlx::query_as(
            "SELECT DISTINCT lease_owner FROM jobs \
             WHERE state = 'running' AND lease_owner IS NOT NULL ORDER BY lease_owner",
        )
        .fetch_all(self.pool())
        .await?;
        Ok(owners.into_iter().map(|(o,)| o).collect())
    }

    /// Requeues (or fails, or ends if cancelled) the running jobs that are stale: whose lease
    /// ended before `expired_before`, or whose holder is `held_by`. An unset condition binds
    /// NULL, which selects nothing (`x < NULL` and `x = NULL` are not true).
    #[tracing::instrument(skip_all)]
    async fn requeue_stale(
        &self,
        expired_before: Option<i64>,
        held_by: Option<&str>,
    ) -> Result<u64, StoreError> {
        let mut tx = self.write_tx().await?;
        let now = now_text();
        // A dead worker's job whose model was cancelled meanwhile just ends.
        sqlx::query(concat!(
            "UPDATE jobs SET state = 'cancelled', lease_owner = NULL, lease_expires_at = NULL, \
             updated_at = $3 WHERE ",
            stale!(),
            " AND model_id IN (SELECT id FROM models WHERE status NOT IN ('queued', 'training'))"
        ))
        .bind(expired_before)
        .bind(held_by)
        .bind(&now)
        .execute(&mut *tx)
        .await?;
        let exhausted: Vec<(i64, String, String)> = sqlx::query_as(concat!(
            "UPDATE jobs SET state = 'failed', error = 'the worker stopped responding too often', \
             lease_owner = NULL, lease_expires_at = NULL, updated_at = $3 \
             WHERE ",
            stale!(),
            " AND attempts >= $4 \
             RETURNING id, model_id, output"
        ))
        .bind(expired_before)
        .bind(held_by)
        .bind(&now)
        .bind(MAX_ATTEMPTS)
        .fetch_all(&mut *tx)
        .await?;
        for (_, model_id, output) in &exhausted {
            let message = format!("output {output}: training was interrupted {MAX_ATTEMPTS} times");
            fail_model(&mut tx, model_id, &message, &now).await?;
        }
        let requeued = sqlx::query(concat!(
            "UPDATE jobs SET state = 'queued', lease_owner = NULL, lease_expires_at = NULL, \
             updated_at = $3 WHERE ",
            stale!(),
            ""
        ))
        .bind(expired_before)
        .bind(held_by)
        .bind(&now)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        tx.commit().await?;
        Ok(requeued)
    }

    /// The jobs of a model, by output.
    #[tracing::instrument(skip_all, fields(model_id))]
    pub async fn jobs_of(&self, model_id: &str) -> Result<Vec<JobRecord>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT output, state, attempts, progress FROM jobs WHERE model_id = $1 ORDER BY id",
        )
        .bind(model_id)
        .fetch_all(self.pool())
        .await?)
    }

    /// Jobs per state.
    #[tracing::instrument(skip_all)]
    pub async fn job_counts(&self) -> Result<Vec<(JobState, i64)>, StoreError> {
        Ok(
            sqlx::query_as("SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state")
                .fetch_all(self.pool())
                .await?,
        )
    }
}

async fn fail_model(
    conn: &mut sqlx::SqliteConnection,
    model_id: &str,
    error: &str,
    now: &str,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE models SET status = 'failed', error = $2, updated_at = $3 \
         WHERE id = $1 AND status IN ('queued', 'training')",
    )
    .bind(model_id)
    .bind(error)
    .bind(now)
    .execute(&mut *conn)
    .await?;
    sqlx::query(
        "UPDATE jobs SET state = 'cancelled', updated_at = $2 WHERE model_id = $1 AND state = 'queued'",
    )
    .bind(model_id)
    .bind(now)
    .execute(&mut *conn)
    .await?;
    Ok(())
}
