//! Durable training: the queue lives in the database (`mtgp_store::jobs`); worker OS threads claim
//! jobs, run `mtgp_gp::fit` outside the async runtime, write progress with each heartbeat, stop
//! when their model is cancelled, and hand their job back on shutdown. A job whose holder is gone
//! (lease expired, or its process exited) goes back to the queue (`recovery`).

mod owner;
mod pool;
mod recovery;
mod snapshot;
mod worker;

pub use pool::{WorkerPool, start_pool};
pub use snapshot::{OutputSnapshot, TrainingSnapshot};
pub use worker::{Outcome, Worker, WorkerSettings};
