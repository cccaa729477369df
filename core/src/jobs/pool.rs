//! The worker threads of a process: `n` threads looping over [`Worker::run_one`], woken when a job
//! is queued (by this process, or on PostgreSQL by any process, through its notifications),
//! sweeping abandoned jobs back into the queue as they go, and stopped on shutdown with their jobs
//! handed back. The idle poll stays as the safety net for a wake-up that was missed.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Instant;

use mtgp_gp::Parallelism;
use mtgp_store::{JobWakeups, Store, StoreError};

use super::owner;
use super::recovery::requeue_abandoned;
use super::worker::{Outcome, Worker, WorkerSettings};

/// Starts `n` worker threads on `store` for this process: a fresh owner id, then the jobs of
/// exited processes handed back (so a restart after `kill -9` resumes at once), then the threads.
pub async fn start_pool(
    store: &Store,
    settings: WorkerSettings,
    parallelism: Parallelism,
    n: usize,
) -> Result<WorkerPool, StoreError> {
    let me = owner::new_owner();
    let requeued = requeue_abandoned(store, &me).await?;
    if requeued > 0 {
        tracing::info!(jobs = requeued, "re-queued jobs of exited processes");
    }
    tracing::debug!(owner = me, "worker identity");
    let poll = settings.poll;
    let worker = Worker::new(
        store.clone(),
        tokio::runtime::Handle::current(),
        settings,
        parallelism,
        me,
    );
    let pool = WorkerPool::start(worker, n);
    if n > 0
        && let Some(wakeups) = store.job_wakeups().await?
    {
        let wakeup = pool.wakeup.clone();
        let listening = tokio::spawn(relay_wakeups(wakeups, wakeup, poll));
        *pool.listener.lock().unwrap_or_else(|p| p.into_inner()) = Some(listening);
    }
    Ok(pool)
}

/// Wakes the idle threads at every notification of a queued job. After an error (the database
/// went away) it pauses for a poll and listens again; the threads poll meanwhile.
async fn relay_wakeups(mut wakeups: JobWakeups, wakeup: Arc<Wakeup>, pause: std::time::Duration) {
    loop {
        match wakeups.next().await {
            Ok(()) => wakeup.raise(),
            Err(e) => {
                tracing::warn!(error = %e, "listening for queued jobs failed; retrying");
                tokio::time::sleep(pause).await;
            }
        }
    }
}

/// A wake-up call for idle workers.
#[derive(Default)]
struct Wakeup {
    pending: Mutex<bool>,
    signal: Condvar,
}

impl Wakeup {
    fn raise(&self) {
        if let Ok(mut pending) = self.pending.lock() {
            *pending = true;
            self.signal.notify_all();
        }
    }
}

/// Called with a model's id when a thread of the pool made it ready.
type OnReady = Box<dyn Fn(String) + Send + Sync>;

/// `n` worker threads looping over [`Worker::run_one`].
pub struct WorkerPool {
    worker: Worker,
    wakeup: Arc<Wakeup>,
    on_ready: Arc<OnceLock<OnReady>>,
    threads: Mutex<Vec<JoinHandle<()>>>,
    /// The task relaying the database's notifications to `wakeup` (PostgreSQL).
    listener: Mutex<Option<tokio::task::JoinHandle<()>>>,
    size: usize,
    alive: Arc<AtomicUsize>,
}

impl WorkerPool {
    /// Starts `n` threads (none for `n == 0`: tests then drive [`Worker::run_one`] themselves).
    pub fn start(worker: Worker, n: usize) -> Self {
        let wakeup = Arc::new(Wakeup::default());
        let on_ready: Arc<OnceLock<OnReady>> = Arc::default();
        let alive = Arc::new(AtomicUsize::new(0));
        let threads = (0..n)
            .map(|i| {
                let worker = worker.clone();
                let wakeup = wakeup.clone();
                let on_ready = on_ready.clone();
                let alive = alive.clone();
                alive.fetch_add(1, Ordering::SeqCst);
                std::thread::Builder::new()
                    .name(format!("mtgp-worker-{i}"))
                    .spawn(move || {
                        run_loop(&worker, &wakeup, &on_ready);
                        alive.fetch_sub(1, Ordering::SeqCst);
                    })
                    .expect("spawning a worker thread")
            })
            .collect();
        Self {
            worker,
            wakeup,
            on_ready,
            threads: Mutex::new(threads),
            listener: Mutex::new(None),
            size: n,
            alive,
        }
    }

    /// Tells idle workers a job was queued.
    pub fn notify(&self) {
        self.wakeup.raise();
    }

    /// Sets what is called (on the worker's thread, so it should only hand the id on) with the id
    /// of each model a thread of this pool makes ready. Set once; later calls are ignored.
    pub fn on_ready(&self, f: impl Fn(String) + Send + Sync + 'static) {
        let _ = self.on_ready.set(Box::new(f));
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
        if let Some(listening) = self
            .listener
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            listening.abort();
        }
        self.notify();
        let threads = std::mem::take(&mut *self.threads.lock().unwrap_or_else(|p| p.into_inner()));
        for t in threads {
            let _ = t.join();
        }
    }
}

fn run_loop(worker: &Worker, wakeup: &Wakeup, on_ready: &OnceLock<OnReady>) {
    // The runtime can only vanish under the loop when its owner forgot to shut the pool down
    // (a test that failed early); end the thread quietly then.
    let _ = catch_unwind(AssertUnwindSafe(|| loop_steps(worker, wakeup, on_ready)));
}

fn loop_steps(worker: &Worker, wakeup: &Wakeup, on_ready: &OnceLock<OnReady>) {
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
            Ok(Outcome::Succeeded {
                model_id,
                ready: true,
                ..
            }) => {
                if let Some(f) = on_ready.get() {
                    f(model_id);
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
