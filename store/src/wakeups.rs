//! Wake-ups for idle workers in other processes: on PostgreSQL, every statement that queues a job
//! notifies [`JOBS_CHANNEL`](crate::backend::JOBS_CHANNEL) when its transaction commits, and a
//! worker process listens there instead of polling fast. SQLite has no such channel (its workers
//! share a host, and the processes that queue wake their own workers directly).

use sqlx::postgres::PgListener;

use super::backend::{JOBS_CHANNEL, Pool};
use super::{Store, StoreError};

/// A subscription to "a job was queued".
pub struct JobWakeups {
    listener: PgListener,
}

impl JobWakeups {
    /// Waits for the next notification. After a lost connection the listener reconnects on the
    /// next call (notifications sent meanwhile are lost: the workers' slow poll covers them).
    pub async fn next(&mut self) -> Result<(), StoreError> {
        self.listener.recv().await?;
        Ok(())
    }
}

impl Store {
    /// A subscription to queued jobs on PostgreSQL; `None` on SQLite.
    pub async fn job_wakeups(&self) -> Result<Option<JobWakeups>, StoreError> {
        match &self.pool {
            Pool::Sqlite(_) => Ok(None),
            Pool::Postgres(pool) => {
                let mut listener = PgListener::connect_with(pool).await?;
                listener.listen(JOBS_CHANNEL).await?;
                Ok(Some(JobWakeups { listener }))
            }
        }
    }
}
