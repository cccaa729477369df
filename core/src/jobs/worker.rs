//! One worker step: claim a job, fit it outside the async runtime with a heartbeat beside it, and
//! record the result.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use mtgp_gp::{GpError, Parallelism, Progress};
use tokio::runtime::Handle;

use mtgp_store::jobs::{ClaimedJob, Completion};
use mtgp_store::models::ModelOutput;
use mtgp_store::{Store, StoreError, now_millis};

use super::snapshot::{OutputSnapshot, TrainingSnapshot};
use crate::report::output_report;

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
    /// The claim ran out while the fit ran (the lease was not renewed in time, e.g. the
    /// database was out of reach); the job went back to the queue and the result was dropped.
    Lost {
        /// The model.
        model_id: String,
    },
}

/// Runs jobs one at a time. Blocking: call it from a worker thread or `spawn_blocking`, never from
/// an async task.
#[derive(Clone)]
pub struct Worker {
    pub(super) store: Store,
    pub(super) runtime: Handle,
    pub(super) settings: WorkerSettings,
    parallelism: Parallelism,
    pub(super) owner: String,
    pub(super) shutdown: Arc<AtomicBool>,
}

/// What a running job shares with its heartbeat.
#[derive(Default)]
struct Running {
    /// The fit's latest progress, written with the next heartbeat.
    progress: Mutex<Option<Progress>>,
    /// Raised to stop the fit: its model was cancelled, or the process shuts down.
    cancel: AtomicBool,
    /// Set with `cancel` when the model was cancelled (or deleted), not the process stopped.
    stopped_by_user: AtomicBool,
}

impl Worker {
    /// A worker on `store`, using `runtime` for database calls and heartbeats, fitting with
    /// `parallelism`.
    pub fn new(
        store: Store,
        runtime: Handle,
        settings: WorkerSettings,
        parallelism: Parallelism,
        owner: String,
    ) -> Self {
        Self {
            store,
            runtime,
            settings,
            parallelism,
            owner,
            shutdown: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Runs the write that ends a claim, retrying while the database is out of reach: a fit's
    /// result is worth waiting for, and the claim's fence decides afterwards whether it still
    /// counts. Gives up after four leases (the job has long been someone else's by then).
    fn write_result<T, F, Fut>(&self, mut write: F) -> Result<T, StoreError>
    where
        F: FnMut() -> Fut,
        Fut: std::future::Future<Output = Result<T, StoreError>>,
    {
        let deadline = Instant::now() + self.settings.lease * 4;
        let mut pause = Duration::from_millis(100);
        loop {
            match self.runtime.block_on(write()) {
                Err(StoreError::Unavailable(why)) if Instant::now() < deadline => {
                    tracing::warn!(error = %why, "the database is unavailable; retrying the result");
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_secs(2));
                }
                done => return done,
            }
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
            Err(e) if is_unavailable(&e) => {
                // The database went away, not the job: hand it back (once it answers again) so
                // that another claim fits it; if even that fails, its lease runs out.
                tracing::warn!(error = %format!("{e:#}"), "the database is unavailable; handing the job back");
                self.write_result(|| self.store.release_job(&job))?;
                Ok(Outcome::Released {
                    model_id: job.model_id.clone(),
                })
            }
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
        // The outputs this job fits: its own, or all of them when they share task features.
        let problems: Vec<(String, OutputSnapshot)> = if snapshot.shared_features {
            snapshot.outputs.into_iter().collect()
        } else {
            let problem = snapshot
                .outputs
                .get(&job.output)
                .with_context(|| format!("no snapshot for output {}", job.output))?
                .clone();
            vec![(job.output.clone(), problem)]
        };
        let shared = snapshot.shared_features;

        let running = Arc::new(Running::default());
        let beat = self
            .runtime
            .spawn(heartbeat(self.clone(), job.clone(), running.clone()));

        let started = Instant::now();
        let names: Vec<String> = problems.iter().map(|(n, _)| n.clone()).collect();
        let fitted = catch_unwind(AssertUnwindSafe(|| {
            let mut progress = |p: &Progress| {
                if let Ok(mut slot) = running.progress.lock() {
                    *slot = Some(p.clone());
                }
            };
            if shared {
                mtgp_gp::fit_shared(
                    problems
                        .into_iter()
                        .map(|(_, p)| (p.spec, p.data))
                        .collect(),
                    self.parallelism,
                    &mut progress,
                    &running.cancel,
                )
            } else {
                let (_, problem) = problems.into_iter().next().expect("one output");
                mtgp_gp::fit(
                    problem.data,
                    &problem.spec,
                    self.parallelism,
                    &mut progress,
                    &running.cancel,
                )
                .map(|fit| vec![fit])
            }
        }));
        let seconds = started.elapsed().as_secs_f64();
        beat.abort();

        let model_id = job.model_id.clone();
        match fitted {
            Ok(Ok(fits)) => {
                metrics::histogram!("mtgp_training_duration_seconds").record(seconds);
                let jittered = fits[0]
                    .report
                    .restarts
                    .iter()
                    .filter(|r| r.jitter > 0.0)
                    .count();
                metrics::counter!("mtgp_cholesky_jitter_retries_total").increment(jittered as u64);
                let outputs = names
                    .into_iter()
                    .zip(&fits)
                    .map(|(output, fit)| {
                        Ok(ModelOutput {
                            output,
                            fitted: serde_json::to_string(&fit.model)?,
                            report: output_report(&fit.model, &fit.report, seconds).to_string(),
                        })
                    })
                    .collect::<Result<Vec<_>, serde_json::Error>>()?;
                let completion = self.write_result(|| self.store.complete_job(job, &outputs))?;
                tracing::info!(seconds, ?completion, "fitted");
                Ok(match completion {
                    Completion::Dropped => Outcome::Cancelled { model_id },
                    Completion::Lost => {
                        tracing::warn!(
                            "the claim was lost meanwhile (its lease ran out); the result is dropped"
                        );
                        Outcome::Lost { model_id }
                    }
                    c => Outcome::Succeeded {
                        model_id,
                        output: job.output.clone(),
                        ready: c == Completion::Ready,
                    },
                })
            }
            Ok(Err(GpError::Cancelled)) if !running.stopped_by_user.load(Ordering::SeqCst) => {
                self.write_result(|| self.store.release_job(job))?;
                tracing::info!("handed back to the queue");
                Ok(Outcome::Released { model_id })
            }
            Ok(Err(GpError::Cancelled)) => {
                self.write_result(|| self.store.cancel_job(job))?;
                tracing::info!("cancelled");
                Ok(Outcome::Cancelled { model_id })
            }
            Ok(Err(e)) => {
                let error = e.to_string();
                tracing::warn!(error, "fit failed");
                self.write_result(|| self.store.fail_job(job, &error))?;
                Ok(Outcome::Failed { model_id, error })
            }
            Err(_) => {
                let error = "internal error in the fit".to_string();
                tracing::error!("the fit panicked");
                self.write_result(|| self.store.fail_job(job, &error))?;
                Ok(Outcome::Failed { model_id, error })
            }
        }
    }
}

/// Whether an error of a job's step came from the database being out of reach.
fn is_unavailable(e: &anyhow::Error) -> bool {
    e.chain().any(|cause| {
        matches!(
            cause.downcast_ref::<StoreError>(),
            Some(StoreError::Unavailable(_))
        )
    })
}

/// Every `settings.heartbeat`: extend the lease and write the latest progress; raise `cancel` when
/// the model was cancelled (`stopped_by_user`) or the process shuts down.
async fn heartbeat(worker: Worker, job: ClaimedJob, running: Arc<Running>) {
    let settings = &worker.settings;
    let mut tick = tokio::time::interval(settings.heartbeat);
    loop {
        tick.tick().await;
        if worker.shutdown.load(Ordering::SeqCst) {
            running.cancel.store(true, Ordering::SeqCst);
        }
        let latest = running.progress.lock().ok().and_then(|p| {
            p.as_ref()
                .map(|p| serde_json::to_string(p).unwrap_or_default())
        });
        let lease_until = now_millis() + settings.lease.as_millis() as i64;
        match worker
            .store
            .heartbeat(&job, lease_until, latest.as_deref())
            .await
        {
            Ok(true) => {}
            Ok(false) => {
                running.stopped_by_user.store(true, Ordering::SeqCst);
                running.cancel.store(true, Ordering::SeqCst);
            }
            Err(e) => tracing::warn!(error = %e, "heartbeat failed"),
        }
    }
}
