//! One kept thread that takes half of a large one-point prediction.
//!
//! Why not `rayon::join`: called from a thread outside rayon's pool (the service's blocking
//! threads, a bench loop), it queues both halves on the pool and sleeps on a condition variable
//! until a worker has woken, split them and finished. For a prediction at n = 1296 (about 115 µs
//! per half) that hand-over is as long as the half it saves: 205 µs median against 118 µs for a
//! caller that runs one half itself while a thread already spinning runs the other.
//!
//! So the caller runs its own half and the kept thread the other. After each job the thread spins
//! for [`SPIN`] before it parks: predictions that follow each other find it awake, and an idle
//! process costs nothing. If the thread has not picked the job up by the time the caller's half is
//! done (it was parked, or descheduled), the caller takes the job back and runs it itself, so a
//! split is never slower than running both halves on one thread. When another caller holds the
//! thread, the halves run one after the other on the calling thread.

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock, PoisonError};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long the kept thread stays awake after a job.
const SPIN: Duration = Duration::from_micros(300);

/// How long a caller whose half is done spins for the other half before it yields its core.
const WAIT_SPIN: Duration = Duration::from_micros(20);

type Job = Box<dyn FnOnce() + Send>;

struct Helper {
    /// Held by the one caller whose job the thread may take.
    in_use: AtomicBool,
    /// Set when `inbox` may hold a job: the thread polls this instead of the lock.
    posted: AtomicBool,
    inbox: Mutex<Option<Job>>,
    thread: Thread,
}

/// The kept thread, started on first use; `None` if it could not be started.
fn helper() -> Option<&'static Helper> {
    static HELPER: OnceLock<Option<&'static Helper>> = OnceLock::new();
    *HELPER.get_or_init(start)
}

fn start() -> Option<&'static Helper> {
    let (tx, rx) = std::sync::mpsc::channel::<&'static Helper>();
    let handle = thread::Builder::new()
        .name("mtgp-predict".into())
        .spawn(move || {
            // The thread learns its own record once the caller has built it around its handle.
            if let Ok(me) = rx.recv() {
                serve(me);
            }
        })
        .ok()?;
    let helper: &'static Helper = Box::leak(Box::new(Helper {
        in_use: AtomicBool::new(false),
        posted: AtomicBool::new(false),
        inbox: Mutex::new(None),
        thread: handle.thread().clone(),
    }));
    tx.send(helper).ok()?;
    Some(helper)
}

fn serve(me: &Helper) {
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
        if idle_since.elapsed() < SPIN {
            std::hint::spin_loop();
            continue;
        }
        // An unpark that came before this returns at once, so no posted job is slept through.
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

/// Runs `theirs` on the kept thread and `mine` on this one, and returns both results. A panic in
/// either is resumed here, after both have finished.
pub(crate) fn on_two_threads<T, U>(
    theirs: impl FnOnce() -> T + Send + 'static,
    mine: impl FnOnce() -> U,
) -> (T, U)
where
    T: Send + 'static,
{
    let Some(helper) = helper().filter(|h| !h.in_use.swap(true, Ordering::Acquire)) else {
        let t = theirs();
        return (t, mine());
    };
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
    helper.thread.unpark();

    let mine = catch_unwind(AssertUnwindSafe(mine));
    match take(&helper.inbox) {
        Some(job) => job(),
        None => {
            // The kept thread is running the job. It may share a core with another busy thread
            // (the service predicts outputs on two threads), so after a short spin this one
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_halves_run_and_return_their_values_many_times_over() {
        for i in 0..2000u64 {
            let (t, m) = on_two_threads(move || i * 3, || i + 1);
            assert_eq!((t, m), (i * 3, i + 1));
        }
    }

    #[test]
    fn concurrent_callers_each_get_their_own_results() {
        let callers: Vec<_> = (0..4u64)
            .map(|c| {
                thread::spawn(move || {
                    (0..500u64).all(|i| {
                        let data: Vec<u64> = (0..64).map(|j| j * c + i).collect();
                        let theirs = data.clone();
                        let (t, m) = on_two_threads(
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
    }

    #[test]
    fn a_panicking_half_is_resumed_in_the_caller_and_the_thread_stays_usable() {
        let caught = catch_unwind(|| on_two_threads(|| panic!("theirs"), || 1));
        assert!(caught.is_err());
        let caught = catch_unwind(|| on_two_threads(|| 1, || panic!("mine")));
        assert!(caught.is_err());
        assert_eq!(on_two_threads(|| 2, || 3), (2, 3));
    }
}
