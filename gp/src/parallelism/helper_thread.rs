//! A thread the caller keeps, which reads half of a large prediction of a few points.
//!
//! Why not `rayon::join`: called from a thread outside rayon's pool (a service's blocking threads,
//! a benchmark loop), it queues both halves on the pool and sleeps on a condition variable until a
//! worker has woken, split them and finished; for a half of about a hundred microseconds that
//! hand-over costs about as much as the half it saves (docs/performance.md).
//!
//! So the caller runs its own half and the kept thread the other. After each job the thread spins
//! for [`SPIN`] before it parks: predictions that follow each other find it awake, and an idle
//! process costs nothing. If the thread has not picked the job up by the time the caller's half is
//! done (it was parked, or descheduled), the caller takes the job back and runs it itself, so a
//! split is never slower than running both halves on one thread. When another caller holds the
//! thread, the halves run one after the other on the calling thread. Dropping the
//! [`HelperThread`] ends the thread.

use std::any::Any;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long the kept thread stays awake after a job.
const SPIN: Duration = Duration::from_micros(300);

/// How long a caller whose half is done spins for the other half before it yields its core.
const WAIT_SPIN: Duration = Duration::from_micros(20);

type Job = Box<dyn FnOnce() + Send>;

/// What the caller and the kept thread share.
struct Shared {
    /// Held by the one caller whose job the thread may take.
    in_use: AtomicBool,
    /// Set when `inbox` may hold a job: the thread polls this instead of the lock.
    posted: AtomicBool,
    /// Set by the drop: the thread returns.
    stop: AtomicBool,
    inbox: Mutex<Option<Job>>,
}

/// A kept thread that takes half of a large few-point prediction
/// ([`crate::InverseSplit::Helper`]). The caller starts it, lends it to predictions by reference
/// and drops it; the drop ends the thread. `Send + Sync`: callers on several threads may share
/// one (one of them at a time gets it, the others run both halves themselves).
pub struct HelperThread {
    shared: Arc<Shared>,
    thread: Thread,
    handle: Option<JoinHandle<()>>,
}

impl HelperThread {
    /// Starts the thread. Errors when the operating system cannot start one.
    pub fn start() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            in_use: AtomicBool::new(false),
            posted: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            inbox: Mutex::new(None),
        });
        let theirs = Arc::clone(&shared);
        let handle = thread::Builder::new()
            .name("mtgp-predict".into())
            .spawn(move || serve(&theirs))?;
        Ok(Self {
            shared,
            thread: handle.thread().clone(),
            handle: Some(handle),
        })
    }

    /// Runs `theirs` on the kept thread and `mine` on this one, and returns both results. A panic
    /// in either is resumed here, after both have finished.
    pub(crate) fn run<T, U>(
        &self,
        theirs: impl FnOnce() -> T + Send + 'static,
        mine: impl FnOnce() -> U,
    ) -> (T, U)
    where
        T: Send + 'static,
    {
        let helper = &*self.shared;
        if helper.in_use.swap(true, Ordering::Acquire) {
            let t = theirs();
            return (t, mine());
        }
        let handoff = Arc::new(Handoff {
            done: AtomicBool::new(false),
            value: Mutex::new(None),
        });
        let sink = Arc::clone(&handoff);
        let job: Job = Box::new(move || {
            let value = catch_unwind(AssertUnwindSafe(theirs));
            *sink.value.lock().unwrap_or_else(PoisonError::into_inner) = Some(value);
            sink.done.store(true, Ordering::Release);
        });
        *helper.inbox.lock().unwrap_or_else(PoisonError::into_inner) = Some(job);
        helper.posted.store(true, Ordering::Release);
        self.thread.unpark();

        let mine = catch_unwind(AssertUnwindSafe(mine));
        match take(&helper.inbox) {
            Some(job) => job(),
            None => {
                // The kept thread is running the job. It may share a core with another busy thread
                // (a caller predicting outputs on two threads), so after a short spin this one
                // offers its core instead of holding it.
                let waiting = Instant::now();
                while !handoff.done.load(Ordering::Acquire) {
                    if waiting.elapsed() < WAIT_SPIN {
                        std::hint::spin_loop();
                    } else {
                        thread::yield_now();
                    }
                }
            }
        }
        helper.in_use.store(false, Ordering::Release);

        let theirs = handoff
            .value
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
            .expect("the job has run: it was taken back and run here, or `done` was seen");
        match (theirs, mine) {
            (Ok(t), Ok(m)) => (t, m),
            (Err(payload), _) | (_, Err(payload)) => resume_unwind(payload),
        }
    }
}

impl Drop for HelperThread {
    fn drop(&mut self) {
        // No job is outstanding: a caller holds a borrow of `self` until its job has run.
        self.shared.stop.store(true, Ordering::Release);
        self.thread.unpark();
        if let Some(handle) = self.handle.take() {
            // Jobs catch their own panics, so the thread itself does not panic.
            let _ = handle.join();
        }
    }
}

impl fmt::Debug for HelperThread {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("HelperThread")
            .field("thread", &self.thread.id())
            .finish_non_exhaustive()
    }
}

/// The same thread.
impl PartialEq for HelperThread {
    fn eq(&self, other: &Self) -> bool {
        self.thread.id() == other.thread.id()
    }
}

impl Eq for HelperThread {}

fn serve(me: &Shared) {
    let mut idle_since = Instant::now();
    loop {
        if me.posted.swap(false, Ordering::AcqRel) {
            let job = take(&me.inbox);
            if let Some(job) = job {
                job();
                idle_since = Instant::now();
            }
            continue;
        }
        if me.stop.load(Ordering::Acquire) {
            return;
        }
        if idle_since.elapsed() < SPIN {
            std::hint::spin_loop();
            continue;
        }
        // An unpark that came before this returns at once, so no posted job or stop is slept
        // through.
        thread::park();
        idle_since = Instant::now();
    }
}

fn take(inbox: &Mutex<Option<Job>>) -> Option<Job> {
    inbox.lock().unwrap_or_else(PoisonError::into_inner).take()
}

/// What the job left: its value, or the payload of its panic.
struct Handoff<T> {
    done: AtomicBool,
    value: Mutex<Option<Result<T, Box<dyn Any + Send>>>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_halves_run_and_return_their_values_many_times_over() {
        let helper = HelperThread::start().unwrap();
        for i in 0..2000u64 {
            let (t, m) = helper.run(move || i * 3, || i + 1);
            assert_eq!((t, m), (i * 3, i + 1));
        }
    }

    #[test]
    fn concurrent_callers_each_get_their_own_results() {
        let helper = HelperThread::start().unwrap();
        thread::scope(|scope| {
            let callers: Vec<_> = (0..4u64)
                .map(|c| {
                    let helper = &helper;
                    scope.spawn(move || {
                        (0..500u64).all(|i| {
                            let data: Vec<u64> = (0..64).map(|j| j * c + i).collect();
                            let theirs = data.clone();
                            let (t, m) = helper.run(
                                move || theirs.iter().sum::<u64>(),
                                || data.iter().map(|x| x * 2).sum::<u64>(),
                            );
                            m == 2 * t && t == (0..64).map(|j| j * c + i).sum::<u64>()
                        })
                    })
                })
                .collect();
            for caller in callers {
                assert!(caller.join().unwrap());
            }
        });
    }

    #[test]
    fn a_panicking_half_is_resumed_in_the_caller_and_the_thread_stays_usable() {
        let helper = HelperThread::start().unwrap();
        let caught = catch_unwind(AssertUnwindSafe(|| helper.run(|| panic!("theirs"), || 1)));
        assert!(caught.is_err());
        let caught = catch_unwind(AssertUnwindSafe(|| helper.run(|| 1, || panic!("mine"))));
        assert!(caught.is_err());
        assert_eq!(helper.run(|| 2, || 3), (2, 3));
    }

    #[test]
    fn dropping_the_helper_ends_its_thread() {
        for parked in [false, true] {
            let helper = HelperThread::start().unwrap();
            assert_eq!(helper.run(|| 2, || 3), (2, 3));
            if parked {
                // Past its spin: the thread is parked when the drop comes.
                thread::sleep(SPIN * 20);
            }
            let shared = Arc::downgrade(&helper.shared);
            // The drop joins the thread, so its reference to the shared state is gone after it.
            drop(helper);
            assert!(shared.upgrade().is_none(), "parked: {parked}");
        }
    }
}
