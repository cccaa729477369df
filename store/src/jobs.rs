//! Training jobs: one row per model output with a state, an attempt count and a lease.
//!
//! A worker claims the oldest queued job with a single `UPDATE … RETURNING` (atomic in SQLite; on
//! PostgreSQL the inner `SELECT` takes `FOR UPDATE SKIP LOCKED`), extends its lease with every
//! heartbeat, and finishes it. A lease that runs out (the worker died) puts the job back in the
//! queue, and so, at once, does a lease whose holder is known to be dead (`jobs::owner` decides
//! which).
//!
//! Every write of a worker is fenced on the claim it holds: the job must still be running under
//! that owner *and* that attempt number. A worker whose lease ran out while it was still fitting
//! (stalled, or cut off from the database) finds its claim gone when it reports, and its result is
//! dropped; the job's new holder is the only one that can finish it. Each claim and each end of a
//! claim is appended to `job_events`, the history from which "never held by two at once" can be
//! checked.

use std::collections::BTreeMap;

use serde::Serialize;
use sqlx::FromRow;

use super::backend::{BeginWrite, Conn, with_conn, with_pool};
use super::models::ModelOutput;
use super::{JobState, ModelStatus, Store, StoreError, now_millis, now_text};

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
    /// Claims so far, this one included: with `owner`, the fence of every later write.
    pub attempts: i64,
    /// Who holds the claim.
    pub owner: String,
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
    /// The claim was no longer this worker's (its lease ran out and the job went back to the
    /// queue, or to another worker); the result was dropped.
    Lost,
}

/// The running jobs `requeue_stale` sweeps ($1: lease ended before, $2: held by).
macro_rules! stale {
    () => {
        "state = 'running' AND (lease_expires_at < $1 OR lease_owner = $2)"
    };
}

/// A claim still held: the job runs under this owner and this attempt ($1 id, $2 owner,
/// $3 attempt, and the job's model in the placeholder given: SQLite may give a deleted model's
/// job id to a new job, which the same process may hold under the same attempt number).
macro_rules! held {
    ($model:literal) => {
        concat!(
            "id = $1 AND lease_owner = $2 AND attempts = $3 AND state = 'running' AND model_id = ",
            $model
        )
    };
}

/// One entry of a job's history.
#[derive(Debug, Clone, PartialEq, Eq, FromRow)]
pub struct JobEvent {
    /// The job.
    pub job_id: i64,
    /// The claim's attempt number.
    pub attempt: i64,
    /// The claim's owner.
    pub owner: String,
    /// `claimed`, or how the claim ended: `succeeded`, `failed`, `cancelled`, `released`
    /// (handed back at shutdown), `expired` (its lease ran out or its holder died: the job went
    /// back to the queue, or failed after its last attempt), `dropped` (the model was cancelled
    /// or deleted when the result came).
    pub event: String,
    /// Unix milliseconds.
    pub at_ms: i64,
}

impl Store {
    /// Claims the oldest queued job of a live model for `owner` until `lease_until` (unix ms).
    #[tracing::instrument(skip_all, fields(owner))]
    pub async fn claim_job(
        &self,
        owner: &str,
        lease_until: i64,
    ) -> Result<Option<ClaimedJob>, StoreError> {
        with_pool!(self, |pool, d| {
            let now = now_text();
            let mut tx = pool.begin_write().await?;
            let job: Option<ClaimedJob> = sqlx::query_as(d.claim)
                .bind(owner)
                .bind(lease_until)
                .bind(&now)
                .fetch_optional(&mut *tx)
                .await?;
            let Some(job) = job else {
                tx.rollback().await?;
                return Ok(None);
            };
            log_event(&mut *tx, job.id, job.attempts, owner, "claimed").await?;
            tx.commit().await?;
            // Outside the claim's transaction, so the claim never waits on a model row while
            // holding a job row (a cancel locks them the other way round). The claim stands
            // even if this fails: heartbeats and the completion take a queued model as training.
            if let Err(e) = sqlx::query(
                "UPDATE models SET status = 'training', updated_at = $2 \
                 WHERE id = $1 AND status = 'queued'",
            )
            .bind(&job.model_id)
            .bind(&now)
            .execute(pool)
            .await
            {
                tracing::warn!(error = %e, model_id = %job.model_id, "marking the model training failed");
            }
            Ok(Some(job))
        })
    }

    /// Extends a running job's lease and records its progress. Returns false when the claim is
    /// no longer held or its model was cancelled or deleted: the worker should stop.
    #[tracing::instrument(skip_all, fields(job_id = job.id))]
    pub async fn heartbeat(
        &self,
        job: &ClaimedJob,
        lease_until: i64,
        progress: Option<&str>,
    ) -> Result<bool, StoreError> {
        with_pool!(self, |pool, d| {
            let done = sqlx::query(concat!(
                "UPDATE jobs SET lease_expires_at = $4, progress = COALESCE($5, progress), \
                 updated_at = $6 WHERE ",
                held!("$7"),
                " AND EXISTS (SELECT 1 FROM models m \
                   WHERE m.id = jobs.model_id AND m.status IN ('queued', 'training'))"
            ))
            .bind(job.id)
            .bind(&job.owner)
            .bind(job.attempts)
            .bind(lease_until)
            .bind(progress)
            .bind(now_text())
            .bind(&job.model_id)
            .execute(pool)
            .await?;
            Ok(done.rows_affected() == 1)
        })
    }

    /// Stores the outputs a job fitted (its own, or all of a model whose outputs share their task
    /// features) and marks it succeeded; the last job makes the model ready with `training` built
    /// from every output's report. Nothing is written unless the claim is
    /// still held ([`Completion::Lost`]) and the model still training ([`Completion::Dropped`]).
    #[tracing::instrument(skip_all, fields(job_id = job.id))]
    pub async fn complete_job(
        &self,
        job: &ClaimedJob,
        outputs: &[ModelOutput],
    ) -> Result<Completion, StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            // The model's row first: completions of one model's outputs run one after the other,
            // so the last one sees every other output succeeded.
            let status: Option<(ModelStatus,)> = sqlx::query_as(d.model_status_locked)
                .bind(&job.model_id)
                .fetch_optional(&mut *tx)
                .await?;
            let now = now_text();
            // Queued too: the claim marks its model training in a statement of its own, which a
            // lost connection may have kept from running.
            let training = status.is_some_and(|s| s.0.is_active());
            let ended = sqlx::query(concat!(
                "UPDATE jobs SET state = $4, lease_owner = NULL, lease_expires_at = NULL, \
                 updated_at = $5 WHERE ",
                held!("$6")
            ))
            .bind(job.id)
            .bind(&job.owner)
            .bind(job.attempts)
            .bind(if training {
                JobState::Succeeded
            } else {
                JobState::Cancelled
            })
            .bind(&now)
            .bind(&job.model_id)
            .execute(&mut *tx)
            .await?;
            if ended.rows_affected() == 0 {
                tx.rollback().await?;
                // A retry after a commit whose answer was lost finds its own success.
                return self.already_completed(job).await;
            }
            if !training {
                log_event(&mut *tx, job.id, job.attempts, &job.owner, "dropped").await?;
                tx.commit().await?;
                return Ok(Completion::Dropped);
            }
            log_event(&mut *tx, job.id, job.attempts, &job.owner, "succeeded").await?;
            for o in outputs {
                sqlx::query(
                    "INSERT INTO model_outputs (model_id, output, fitted, report) \
                     VALUES ($1, $2, $3, $4) ON CONFLICT (model_id, output) \
                     DO UPDATE SET fitted = excluded.fitted, report = excluded.report",
                )
                .bind(&job.model_id)
                .bind(&o.output)
                .bind(&o.fitted)
                .bind(&o.report)
                .execute(&mut *tx)
                .await?;
            }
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
                    "UPDATE models SET status = 'ready', training = $2, updated_at = $3 \
                     WHERE id = $1",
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
        })
    }

    /// What a completion whose claim is no longer held finds: its own earlier success (a retry
    /// after a commit whose answer was lost, the last event of this claim says `succeeded`), or
    /// a claim lost to a sweep.
    async fn already_completed(&self, job: &ClaimedJob) -> Result<Completion, StoreError> {
        with_pool!(self, |pool, d| {
            let last: Option<(String,)> = sqlx::query_as(
                "SELECT event FROM job_events WHERE job_id = $1 AND attempt = $2 AND owner = $3 \
                 ORDER BY id DESC LIMIT 1",
            )
            .bind(job.id)
            .bind(job.attempts)
            .bind(&job.owner)
            .fetch_optional(pool)
            .await?;
            if last.is_none_or(|(event,)| event != "succeeded") {
                return Ok(Completion::Lost);
            }
            let (status,): (ModelStatus,) =
                sqlx::query_as("SELECT status FROM models WHERE id = $1")
                    .bind(&job.model_id)
                    .fetch_one(pool)
                    .await?;
            Ok(if status == ModelStatus::Ready {
                Completion::Ready
            } else {
                Completion::Partial
            })
        })
    }

    /// Fails a job and its model with `error` (the model's other unfinished jobs are
    /// cancelled), while the claim is held. Returns whether it was.
    #[tracing::instrument(skip_all, fields(job_id = job.id))]
    pub async fn fail_job(&self, job: &ClaimedJob, error: &str) -> Result<bool, StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            // The model's row before the job's, in the order a cancel takes them.
            sqlx::query(d.model_status_locked)
                .bind(&job.model_id)
                .fetch_optional(&mut *tx)
                .await?;
            let now = now_text();
            let ended = sqlx::query(concat!(
                "UPDATE jobs SET state = 'failed', error = $4, lease_owner = NULL, \
                 lease_expires_at = NULL, updated_at = $5 WHERE ",
                held!("$6")
            ))
            .bind(job.id)
            .bind(&job.owner)
            .bind(job.attempts)
            .bind(error)
            .bind(&now)
            .bind(&job.model_id)
            .execute(&mut *tx)
            .await?;
            if ended.rows_affected() == 0 {
                tx.rollback().await?;
                return Ok(false);
            }
            log_event(&mut *tx, job.id, job.attempts, &job.owner, "failed").await?;
            fail_model(
                &mut *tx,
                &job.model_id,
                &format!("output {}: {error}", job.output),
                &now,
            )
            .await?;
            tx.commit().await?;
            Ok(true)
        })
    }

    /// Ends a job that stopped because its model was cancelled, while the claim is held (a job
    /// whose lease ran out may already be another worker's).
    #[tracing::instrument(skip_all, fields(job_id = job.id))]
    pub async fn cancel_job(&self, job: &ClaimedJob) -> Result<(), StoreError> {
        self.end_claim(
            job,
            concat!(
                "UPDATE jobs SET state = 'cancelled', lease_owner = NULL, \
                 lease_expires_at = NULL, updated_at = $4 WHERE ",
                held!("$5")
            ),
            "cancelled",
        )
        .await
    }

    /// Hands a held job back to the queue (shutdown): the interrupted claim does not count.
    #[tracing::instrument(skip_all, fields(job_id = job.id))]
    pub async fn release_job(&self, job: &ClaimedJob) -> Result<(), StoreError> {
        self.end_claim(
            job,
            concat!(
                "UPDATE jobs SET state = 'queued', attempts = attempts - 1, lease_owner = NULL, \
                 lease_expires_at = NULL, updated_at = $4 WHERE ",
                held!("$5")
            ),
            "released",
        )
        .await
    }

    /// Runs `update` ($1 id, $2 owner, $3 attempt, $4 now, $5 model) on a held claim and logs
    /// `event` when it matched; a requeue wakes the workers.
    async fn end_claim(
        &self,
        job: &ClaimedJob,
        update: &'static str,
        event: &'static str,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let ended = sqlx::query(update)
                .bind(job.id)
                .bind(&job.owner)
                .bind(job.attempts)
                .bind(now_text())
                .bind(&job.model_id)
                .execute(&mut *tx)
                .await?;
            if ended.rows_affected() == 1 {
                log_event(&mut *tx, job.id, job.attempts, &job.owner, event).await?;
                if event == "released" {
                    notify_jobs(&mut *tx).await?;
                }
            }
            tx.commit().await?;
            Ok(())
        })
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
        with_pool!(self, |pool, d| {
            let owners: Vec<(String,)> = sqlx::query_as(
                "SELECT DISTINCT lease_owner FROM jobs \
                 WHERE state = 'running' AND lease_owner IS NOT NULL ORDER BY lease_owner",
            )
            .fetch_all(pool)
            .await?;
            Ok(owners.into_iter().map(|(o,)| o).collect())
        })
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
        with_pool!(self, |pool, d| {
            let mut tx = pool.begin_write().await?;
            let now = now_text();
            // The models of the stale jobs first, in the order completions and cancels lock
            // them (model, then job), so that no status changes under the statements below.
            if let Some(lock) = d.lock_stale_models {
                sqlx::query(lock)
                    .bind(expired_before)
                    .bind(held_by)
                    .execute(&mut *tx)
                    .await?;
            }
            // The stale claims end ("expired" in the history); each update keeps
            // `lease_owner`, the last holder, so that its RETURNING names whose claim ended.
            // A dead worker's job whose model was cancelled meanwhile just ends.
            let cancelled: Vec<(i64, i64, String)> = sqlx::query_as(concat!(
                "UPDATE jobs SET state = 'cancelled', lease_expires_at = NULL, updated_at = $3 \
                 WHERE ",
                stale!(),
                " AND model_id IN (SELECT id FROM models \
                   WHERE status NOT IN ('queued', 'training')) \
                 RETURNING id, attempts, lease_owner"
            ))
            .bind(expired_before)
            .bind(held_by)
            .bind(&now)
            .fetch_all(&mut *tx)
            .await?;
            let exhausted: Vec<(i64, i64, String, String, String)> = sqlx::query_as(concat!(
                "UPDATE jobs SET state = 'failed', \
                 error = 'the worker stopped responding too often', \
                 lease_expires_at = NULL, updated_at = $3 WHERE ",
                stale!(),
                " AND attempts >= $4 RETURNING id, attempts, lease_owner, model_id, output"
            ))
            .bind(expired_before)
            .bind(held_by)
            .bind(&now)
            .bind(MAX_ATTEMPTS)
            .fetch_all(&mut *tx)
            .await?;
            for (_, _, _, model_id, output) in &exhausted {
                let message =
                    format!("output {output}: training was interrupted {MAX_ATTEMPTS} times");
                fail_model(&mut *tx, model_id, &message, &now).await?;
            }
            let requeued: Vec<(i64, i64, String)> = sqlx::query_as(concat!(
                "UPDATE jobs SET state = 'queued', lease_expires_at = NULL, updated_at = $3 \
                 WHERE ",
                stale!(),
                " RETURNING id, attempts, lease_owner"
            ))
            .bind(expired_before)
            .bind(held_by)
            .bind(&now)
            .fetch_all(&mut *tx)
            .await?;
            let ended = cancelled
                .iter()
                .chain(&requeued)
                .cloned()
                .chain(exhausted.into_iter().map(|(id, a, o, _, _)| (id, a, o)));
            for (id, attempt, owner) in ended {
                log_event(&mut *tx, id, attempt, &owner, "expired").await?;
            }
            let requeued = requeued.len() as u64;
            if requeued > 0 {
                notify_jobs(&mut *tx).await?;
            }
            tx.commit().await?;
            Ok(requeued)
        })
    }

    /// The jobs of a model, by output.
    #[tracing::instrument(skip_all, fields(model_id))]
    pub async fn jobs_of(&self, model_id: &str) -> Result<Vec<JobRecord>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(
                "SELECT output, state, attempts, progress FROM jobs WHERE model_id = $1 ORDER BY id",
            )
            .bind(model_id)
            .fetch_all(pool)
            .await?)
        })
    }

    /// Jobs per state.
    #[tracing::instrument(skip_all)]
    pub async fn job_counts(&self) -> Result<Vec<(JobState, i64)>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(
                sqlx::query_as("SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state")
                    .fetch_all(pool)
                    .await?,
            )
        })
    }

    /// Every claim and end of a claim, in the order they were written.
    #[tracing::instrument(skip_all)]
    pub async fn job_events(&self) -> Result<Vec<JobEvent>, StoreError> {
        with_pool!(self, |pool, d| {
            Ok(sqlx::query_as(
                "SELECT job_id, attempt, owner, event, at_ms FROM job_events ORDER BY id",
            )
            .fetch_all(pool)
            .await?)
        })
    }
}

/// Appends to a job's history inside the caller's transaction.
async fn log_event(
    conn: impl Into<Conn<'_>>,
    job_id: i64,
    attempt: i64,
    owner: &str,
    event: &str,
) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        sqlx::query(
            "INSERT INTO job_events (job_id, attempt, owner, event, at_ms) \
             VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(job_id)
        .bind(attempt)
        .bind(owner)
        .bind(event)
        .bind(now_millis())
        .execute(conn)
        .await?;
        Ok(())
    })
}

/// Wakes the idle workers of every process once the caller's transaction commits (PostgreSQL;
/// nothing on SQLite).
pub(crate) async fn notify_jobs(conn: impl Into<Conn<'_>>) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
        if let Some(notify) = d.notify_jobs {
            sqlx::query(notify).execute(conn).await?;
        }
        Ok(())
    })
}

async fn fail_model(
    conn: impl Into<Conn<'_>>,
    model_id: &str,
    error: &str,
    now: &str,
) -> Result<(), StoreError> {
    with_conn!(conn, |conn, d| {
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
            "UPDATE jobs SET state = 'cancelled', updated_at = $2 \
             WHERE model_id = $1 AND state = 'queued'",
        )
        .bind(model_id)
        .bind(now)
        .execute(&mut *conn)
        .await?;
        Ok(())
    })
}
