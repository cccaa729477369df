//! Durable training: the queue lives in the database (`store::jobs`); worker OS threads claim jobs,
//! run `mtgp_gp::fit` outside the async runtime, write progress with each heartbeat, stop when
//! their model is cancelled, and hand their job back on shutdown. A job whose holder is gone (lease
//! expired, or its process exited) goes back to the queue (`recovery`).

pub mod owner;
pub mod recovery;
pub mod report;
pub mod snapshot;
pub mod worker;

pub use snapshot::TrainingSnapshot;
pub use worker::{Outcome, Worker, WorkerPool, WorkerSettings};
