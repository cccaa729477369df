//! Coalesces concurrent predictions of one model into one solve per task and output.
//!
//! A small prediction is bound by memory bandwidth: each reads every output's whole Cholesky
//! factor for a handful of right-hand sides. Stacking the points of concurrent requests reads the
//! factor once per batch instead of once per request. The math is per point (one column of
//! `L⁻¹K*` each, docs/design.md §1.3), so a point's mean and variances do not depend on its batch.
//!
//! A prediction cheaper than the hand-off ([`tiny`]) skips the queue and runs on its calling task.
//!
//! Per model id, the first request finding no batch running becomes the leader: it runs on the
//! blocking pool, detached from its request (a client hanging up never stalls the queue), and
//! drains the queue batch by batch (at most [`MAX_BATCH_POINTS`] points each) until it is empty,
//! then removes the queue. Later requests only push and wait for their answer.

use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock, RwLockWriteGuard};

use mtgp_gp::{GpError, HelperThread, Posterior, PredictOptions, Prediction, TaskId};
use tokio::sync::oneshot;

use super::Predictions;
use crate::loaded::LoadedModel;
use crate::{CoreError, CoreResult};

/// Most points in one batch; a larger request is solved on its own.
pub const MAX_BATCH_POINTS: usize = 256;

type Answer = CoreResult<Predictions>;

/// Whether a prediction joins a batch: not one with the full covariance (each request has its
/// own), and not one larger than a batch.
pub(super) fn fits(model: &LoadedModel, points: &[f64], full_covariance: bool) -> bool {
    let dim = model.inputs().len().max(1);
    !full_covariance && points.len() / dim <= MAX_BATCH_POINTS
}

/// Most multiply-adds a prediction may cost to run on the calling task, without a batch: a few
/// µs, below which the hand-off to another thread and back costs more than the prediction
/// itself (docs/performance.md, "Where a single-point prediction's time goes").
const INLINE_MAX_COST: usize = 20_000;

/// Whether predicting `points` of `model` (without the full covariance) is cheap enough to run on
/// the calling task: nothing left to prepare, no more points than a batch, and within
/// [`INLINE_MAX_COST`].
pub(super) fn tiny(model: &LoadedModel, points: &[f64]) -> bool {
    let count = points.len() / model.inputs().len().max(1);
    let outputs = model.outputs();
    count <= MAX_BATCH_POINTS
        && outputs.iter().all(|(_, p)| p.prepared())
        && outputs
            .iter()
            .map(|(_, p)| p.point_cost())
            .sum::<usize>()
            .saturating_mul(count)
            <= INLINE_MAX_COST
}

/// One waiting request.
struct Job {
    model: Arc<LoadedModel>,
    task: TaskId,
    points: Vec<f64>,
    reply: oneshot::Sender<Answer>,
}

/// The batching queues of every model with a batch running, and what they did.
#[derive(Default)]
pub struct Batcher {
    /// Reads half of a one-output model's factor (see [`super::split`]).
    helper: Option<Arc<HelperThread>>,
    /// A model id is present exactly while its leader runs.
    queues: Mutex<HashMap<String, Vec<Job>>>,
    /// Held for writing, keeps leaders from draining (lets a test queue requests first).
    gate: RwLock<()>,
    /// Pauses held ([`Batcher::pause`]): read by every prediction, so a load rather than a
    /// lock's read-modify-write, which the cores would pass between them on each request.
    pauses: AtomicUsize,
    batches: AtomicUsize,
    largest: AtomicUsize,
}

impl Batcher {
    /// A batcher whose one-output batches read the factor with `helper`.
    pub(super) fn new(helper: Option<Arc<HelperThread>>) -> Self {
        Self {
            helper,
            ..Self::default()
        }
    }

    /// Predicts `points` (row-major) of task `task` for every output of `model`, batched with
    /// concurrent requests of the same model (the request must [`fits`] a batch).
    pub(super) async fn predict(
        self: &Arc<Self>,
        model: Arc<LoadedModel>,
        task: TaskId,
        points: Vec<f64>,
    ) -> Answer {
        let (reply, answer) = oneshot::channel();
        let id = model.id().to_owned();
        let job = Job {
            model,
            task,
            points,
            reply,
        };
        let leader = {
            let mut queues = self.queues.lock().unwrap_or_else(|p| p.into_inner());
            match queues.get_mut(&id) {
                Some(queue) => {
                    queue.push(job);
                    false
                }
                None => {
                    queues.insert(id.clone(), vec![job]);
                    true
                }
            }
        };
        if leader {
            let this = self.clone();
            let span = tracing::Span::current();
            tokio::task::spawn_blocking(move || span.in_scope(|| this.drain(&id)));
        }
        answer
            .await
            .map_err(|_| CoreError::Internal(anyhow::anyhow!("the prediction batch was dropped")))?
    }

    /// Solves batches of model `id` until its queue is empty, then removes the queue.
    fn drain(&self, id: &str) {
        loop {
            let batch = {
                let _open = self.gate.read().unwrap_or_else(|p| p.into_inner());
                let mut queues = self.queues.lock().unwrap_or_else(|p| p.into_inner());
                let Some(queue) = queues.get_mut(id) else {
                    return;
                };
                if queue.is_empty() {
                    queues.remove(id);
                    return;
                }
                take_batch(queue)
            };
            self.batches.fetch_add(1, Ordering::Relaxed);
            self.largest.fetch_max(batch.len(), Ordering::Relaxed);
            metrics::histogram!("mtgp_predict_batch_size").record(batch.len() as f64);
            solve(batch, self.helper.as_deref());
        }
    }

    /// Batches solved so far.
    #[cfg(test)]
    pub fn batches(&self) -> usize {
        self.batches.load(Ordering::Relaxed)
    }

    /// Most requests solved in one batch so far.
    #[cfg(test)]
    pub fn largest_batch(&self) -> usize {
        self.largest.load(Ordering::Relaxed)
    }

    /// Requests waiting for model `id` (not counting a batch being solved).
    pub fn queued(&self, id: &str) -> usize {
        let queues = self.queues.lock().unwrap_or_else(|p| p.into_inner());
        queues.get(id).map_or(0, Vec::len)
    }

    /// Whether [`Batcher::pause`] holds the leaders back (then a prediction that could run on
    /// its calling task queues instead, so that a pause holds every prediction).
    pub fn paused(&self) -> bool {
        self.pauses.load(Ordering::Acquire) > 0
    }

    /// Holds every leader back until the guard drops.
    pub fn pause(&self) -> Pause<'_> {
        self.pauses.fetch_add(1, Ordering::AcqRel);
        Pause {
            _gate: self.gate.write().unwrap_or_else(|p| p.into_inner()),
            pauses: &self.pauses,
        }
    }
}

/// A held [`Batcher::pause`].
pub struct Pause<'a> {
    _gate: RwLockWriteGuard<'a, ()>,
    pauses: &'a AtomicUsize,
}

impl Drop for Pause<'_> {
    fn drop(&mut self) {
        self.pauses.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The oldest jobs of `queue` holding at most [`MAX_BATCH_POINTS`] points (at least one job).
fn take_batch(queue: &mut Vec<Job>) -> Vec<Job> {
    let mut points = 0;
    let mut take = 0;
    for job in queue.iter() {
        let p = job.points.len() / job.model.inputs().len().max(1);
        if take > 0 && points + p > MAX_BATCH_POINTS {
            break;
        }
        points += p;
        take += 1;
    }
    queue.drain(..take).collect()
}

/// Answers every job of `batch`: one `Posterior::predict` per (model, task) group and output.
fn solve(batch: Vec<Job>, helper: Option<&HelperThread>) {
    let mut groups: Vec<Vec<Job>> = Vec::new();
    for job in batch {
        match groups
            .iter_mut()
            .find(|g| Arc::ptr_eq(&g[0].model, &job.model) && g[0].task == job.task)
        {
            Some(group) => group.push(job),
            None => groups.push(vec![job]),
        }
    }
    for group in groups {
        // A panic answers the group with errors rather than leaving it waiting forever.
        let answers =
            catch_unwind(AssertUnwindSafe(|| solve_group(&group, helper))).unwrap_or_default();
        let mut answers = answers.into_iter();
        for job in group {
            // A receiver gone means the client hung up; nothing to do.
            let _ = job.reply.send(answers.next().unwrap_or_else(|| {
                Err(CoreError::Internal(anyhow::anyhow!(
                    "a batched prediction failed"
                )))
            }));
        }
    }
}

/// The answers of a group of jobs sharing a model and task, in order.
fn solve_group(group: &[Job], helper: Option<&HelperThread>) -> Vec<Answer> {
    let model = &group[0].model;
    let stacked: Vec<f64> = group
        .iter()
        .flat_map(|j| j.points.iter().copied())
        .collect();
    let dim = model.inputs().len().max(1);
    let task = group[0].task;
    // Each output's solve reads its own factor: two threads read two factors at once.
    let (first, second) = model.outputs().split_at(model.outputs().len() / 2);
    let options = PredictOptions {
        split: super::split(helper, !first.is_empty()),
        ..PredictOptions::default()
    };
    let predict = |outputs: &[(String, Posterior)]| -> Vec<Result<Prediction, GpError>> {
        outputs
            .iter()
            .map(|(_, post)| post.predict(task, &stacked, options))
            .collect()
    };
    // A one-output model has no first half: no thread is started for nothing.
    let results = if first.is_empty() {
        predict(second)
    } else {
        std::thread::scope(|scope| {
            let other = scope.spawn(|| predict(first));
            let mine = predict(second);
            let mut all = other
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            all.extend(mine);
            all
        })
    };
    let mut answers: Vec<Vec<(String, Prediction)>> = vec![Vec::new(); group.len()];
    for ((name, _), result) in model.outputs().iter().zip(results) {
        let all = match result {
            Ok(all) => all,
            Err(e) => return group.iter().map(|_| Err(e.clone().into())).collect(),
        };
        let mut start = 0;
        for (job, answer) in group.iter().zip(&mut answers) {
            let end = start + job.points.len() / dim;
            answer.push((
                name.clone(),
                Prediction {
                    mean: all.mean[start..end].to_vec(),
                    latent_variance: all.latent_variance[start..end].to_vec(),
                    noisy_variance: all.noisy_variance[start..end].to_vec(),
                    covariance: None,
                },
            ));
            start = end;
        }
    }
    answers.into_iter().map(Ok).collect()
}

#[cfg(test)]
mod tests;
