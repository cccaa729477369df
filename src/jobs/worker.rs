//! Worker threads: claim a job, fit it outside the async runtime, record the result.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use mtgp_gp::{GpError, Progress};
use tokio::runtime::Handle;

use super::recovery::requeue_abandoned;
use super::report::output_report;
use super::snapshot::TrainingSnapshot;
use crate::store::jobs::{ClaimedJob, Completion};
use crate::store::{Store, now_millis};

/// Lease and polling settings.
#[derive(Debug, Clone)]
pub struct WorkerSettings {
    /// How long a claim lasts without a heartbeat.
    pub lease: Duration,
    /// How often a running job writes progress and extends its lease (also how fast a cancel is seen).
    pub heartbeat: Duration,
    /// How long an idle worker waits before looking for work again (unless woken).
    pub poll: Duration,
}

impl Default for WorkerSettings {
    fn default() -> Self {
        Self {
            lease: Duration::from_secs(30),
            heartbeat: Duration::from_millis(500),
            poll: Duration::from_secs(1),
        }
    }
}

/// What one [`Worker::run_one`] step did.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// No job was queued.
    Idle,
    /// The output was fitted; `ready` when it was the model's last.
    Succeeded {
        /// The model.
        model_id: String,
        /// The output.
        output: String,
        /// Whether the model became ready.
        ready: bool,
    },
    /// The fit failed; the model records the error.
    Failed {
        /// The model.
        model_id: String,
        /// The error recorded.
        error: String,
    },
    /// The model was cancelled (or deleted) while the job ran.
    Cancelled {
        /// The model.
        model_id: String,
    },
    /// Shutdown interrupted the fit; the job is back in the queue.
    Released {
        /// The model.
        model_id: String,
    },
}

/// Runs jobs one at a time. Blocking: call it from a worker thread or `spawn_blocking`, never from
/// an async task.
#[derive(Clone)]
pub struct Worker {
    store: Store,
    runtime: Handle,
    settings: WorkerSettings,
    owner: String,
    shutdown: Arc<AtomicBool>,
}

impl Worker {
    /// A worker on `store`, using `runtime` for database calls and heartbeats.
    pub fn new(store: Store, runtime: Handle, settings: WorkerSettings, owner: String) -> Self {
        Self {
            store,
            runtime,
            settings,
            owner,
            shutdown: Arc::new(AtomicBool::new(false)),
        }
    }

    fn lease_until(&self) -> i64 {
        now_millis() + self.settings.lease.as_millis() as i64
    }

    /// Claims the oldest queued job, fits it and records the outcome.
    pub fn run_one(&self) -> anyhow::Result<Outcome> {
        let store = self.store.clone();
        let claimed = self
            .runtime
            .block_on(store.claim_job(&self.owner, self.lease_until()))?;
        let Some(job) = claimed else {
            return Ok(Outcome::Idle);
        };
        let span = tracing::info_span!("job", job_id = job.id, model_id = %job.model_id, output = %job.output);
        let _entered = span.enter();
        tracing::info!(attempt = job.attempts, "training");
        match self.fit(&job) {
            Ok(outcome) => Ok(outcome),
            Err(e) => {
                // Not the fit's fault (e.g. the snapshot does not decode): fail the model so it
                // does not come back forever.
                let error = format!("{e:#}");
                tracing::error!(error, "job failed");
                self.runtime
                    .block_on(self.store.fail_job(&job, "internal error"))?;
                Ok(Outcome::Failed {
                    model_id: job.model_id.clone(),
                    error: "internal error".into(),
                })
            }
        }
    }

    fn fit(&self, job: &ClaimedJob) -> anyhow::Result<Outcome> {
        let snapshot: TrainingSnapshot = serde_json::from_str(
            &self
                .runtime
                .block_on(self.store.model_snapshot(&job.model_id))?,
        )
        .context("decoding the training snapshot")?;
        let problem = snapshot
            .outputs
            .get(&job.output)
            .with_context(|| format!("no snapshot for output {}", job.output))?
            .clone();

        let cancel = Arc::new(AtomicBool::new(false));
        let stopped_by_user = Arc::new(AtomicBool::new(false));
        let progress: Arc<Mutex<Option<Progress>>> = Arc::default();
        let beat = self.runtime.spawn(heartbeat(
            self.store.clone(),
            job.id,
            self.owner.clone(),
            self.settings.clone(),
            progress.clone(),
            cancel.clone(),
            stopped_by_user.clone(),
            self.shutdown.clone(),
        ));

        let started = Instant::now();
        let fitted = catch_unwind(AssertUnwindSafe(|| {
            mtgp_gp::fit(
                problem.data,
                &problem.spec,
                &mut |p: &Progress| {
                    if let Ok(mut slot) = progress.lock() {
                        *slot = Some(p.clone());
                    }
                },
                &cancel,
            )
        }));
        let seconds = started.elapsed().as_secs_f64();
        beat.abort();

        let model_id = job.model_id.clone();
        match fitted {
            Ok(Ok(fit)) => {
                metrics::histogram!("mtgp_training_duration_seconds").record(seconds);
                let jittered = fit
                    .report
                    .restarts
                    .iter()
                    .filter(|r| r.jitter > 0.0)
                    .count();
                metrics::counter!("mtgp_cholesky_jitter_retries_total").increment(jittered as u64);
                let report = output_report(&fit.model, &fit.report, seconds);
                let fitted = serde_json::to_string(&fit.model)?;
                let completion = self.runtime.block_on(self.store.complete_job(
                    job,
                    &fitted,
                    &report.to_string(),
                ))?;
                tracing::info!(seconds, ?completion, "fitted");
                Ok(match completion {
                    Completion::Dropped => Outcome::Cancelled { model_id },
                    c => Outcome::Succeeded {
                        model_id,
                        output: job.output.clone(),
                        ready: c == Completion::Ready,
                    },
                })
            }
            Ok(Err(GpError::Cancelled)) if !stopped_by_user.load(Ordering::SeqCst) => {
                self.runtime
                    .block_on(self.store.release_job(job.id, &self.owner))?;
                tracing::info!("handed back to the queue");
                Ok(Outcome::Released { model_id })
            }
            Ok(Err(GpError::Cancelled)) => {
                self.runtime
                    .block_on(self.store.cancel_job(job.id, &self.owner))?;
                tracing::info!("cancelled");
                Ok(Outcome::Cancelled { model_id })
            }
            Ok(Err(e)) => {
                let error = e.to_string();
                tracing::warn!(error, "fit failed");
                self.runtime.block_on(self.store.fail_job(job, &error))?;
                Ok(Outcome::Failed { model_id, error })
            }
            Err(_) => {
                let error = "internal error in the fit".to_string();
                tracing::error!("the fit panicked");
                self.runtime.block_on(self.store.fail_job(job, &error))?;
                Ok(Outcome::Failed { model_id, error })
            }
        }
    }
}

/// Every `settings.heartbeat`: extend the lease and write the latest progress; raise `cancel` when
/// the model was cancelled (`by_user`) or the process shuts down.
#[allow(clippy::too_many_arguments)]
async fn heartbeat(
    store: Store,
    job_id: i64,
    owner: String,
    settings: WorkerSettings,
    progress: Arc<Mutex<Option<Progress>>>,
    cancel: Arc<AtomicBool>,
    by_user: Arc<AtomicBool>,
    shutdown: Arc<AtomicBool>,
) {
    let mut tick = tokio::time::interval(settings.heartbeat);
    loop {
        tick.tick().await;
        if shutdown.load(Ordering::SeqCst) {
            cancel.store(true, Ordering::SeqCst);
        }
        let latest = progress.lock().ok().and_then(|p| {
            p.as_ref()
                .map(|p| serde_json::to_string(p).unwrap_or_default())
        });
        let lease_until = now_millis() + settings.lease.as_millis() as i64;
        match store
            .heartbeat(job_id, &owner, lease_until, latest.as_deref())
            .await
        {
            Ok(true) => {}
            Ok(false) => {
                by_user.store(true, Ordering::SeqCst);
                cancel.store(true, Ordering::SeqCst);
            }
            Err(e) => tracing::warn!(error = %e, "heartbeat failed"),
        }
    }
}

/// A wake-up call for idle workers.
#[derive(Default)]
struct Wakeup {
    pending: Mutex<bool>,
    signal: Condvar,
}

/// `n` worker threads looping over [`Worker::run_one`].
pub struct WorkerPool {
    worker: Worker,
    wakeup: Arc<Wakeup>,
    threads: Mutex<Vec<JoinHandle<()>>>,
    size: usize,
    alive: Arc<AtomicUsize>,
}

impl WorkerPool {
    /// Starts `n` threads (none for `n == 0`: tests then drive [`Worker::run_one`] themselves).
    pub fn start(worker: Worker, n: usize) -> Self {
        let wakeup = Arc::new(Wakeup::default());
        let alive = Arc::new(AtomicUsize::new(0));
        let threads = (0..n)
            .map(|i| {
                let worker = worker.clone();
                let wakeup = wakeup.clone();
                let alive = alive.clone();
                alive.fetch_add(1, Ordering::SeqCst);
                std::thread::Builder::new()
                    .name(format!("mtgp-worker-{i}"))
                    .spawn(move || {
                        run_loop(&worker, &wakeup);
                        alive.fetch_sub(1, Ordering::SeqCst);
                    })
                    .expect("spawning a worker thread")
            })
            .collect();
        Self {
            worker,
            wakeup,
            threads: Mutex::new(threads),
            size: n,
            alive,
        }
    }

    /// Tells idle workers a job was queued.
    pub fn notify(&self) {
        if let Ok(mut pending) = self.wakeup.pending.lock() {
            *pending = true;
            self.wakeup.signal.notify_all();
        }
    }

    /// Threads configured.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Threads still running.
    pub fn alive(&self) -> usize {
        self.alive.load(Ordering::SeqCst)
    }

    /// The worker the threads run (tests call its `run_one`).
    pub fn worker(&self) -> &Worker {
        &self.worker
    }

    /// Stops the threads: running fits are cancelled and their jobs handed back to the queue.
    /// Blocking.
    pub fn shutdown(&self) {
        self.worker.shutdown.store(true, Ordering::SeqCst);
        self.notify();
        let threads = std::mem::take(&mut *self.threads.lock().unwrap_or_else(|p| p.into_inner()));
        for t in threads {
            let _ = t.join();
        }
    }
}

fn run_loop(worker: &Worker, wakeup: &Wakeup) {
    // The runtime can only vanish under the loop when its owner forgot to shut the pool down
    // (a test that failed early); end the thread quietly then.
    let _ = catch_unwind(AssertUnwindSafe(|| loop_steps(worker, wakeup)));
}

fn loop_steps(worker: &Worker, wakeup: &Wakeup) {
    let mut last_requeue: Option<Instant> = None;
    while !worker.shutdown.load(Ordering::SeqCst) {
        if last_requeue.is_none_or(|t| t.elapsed() >= worker.settings.heartbeat) {
            last_requeue = Some(Instant::now());
            match worker
                .runtime
                .block_on(requeue_abandoned(&worker.store, &worker.owner))
            {
                Ok(n) if n > 0 => tracing::info!(jobs = n, "re-queued abandoned jobs"),
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "re-queueing abandoned jobs failed"),
            }
        }
        match worker.run_one() {
            Ok(Outcome::Idle) => {
                let Ok(pending) = wakeup.pending.lock() else {
                    return;
                };
                if let Ok((mut pending, _)) =
                    wakeup
                        .signal
                        .wait_timeout_while(pending, worker.settings.poll, |p| !*p)
                {
                    *pending = false;
                }
            }
            Ok(_) => {}
            Err(e) => {
                tracing::error!(error = %format!("{e:#}"), "worker step failed");
                std::thread::sleep(worker.settings.poll);
            }
        }
    }
}
