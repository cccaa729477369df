//! Which points to measure next for a task (docs/design.md §1.11): greedy selection among
//! candidate inputs on the task's posterior, each step an exact rank-one update.
//!
//! A measurement at candidate `j` with noise variance `σ²` changes the latent covariance of every
//! output at the candidates by `S ← S − S_{·j} S_{j·} / (S_jj + σ²)`, whatever value it measures:
//! which points to pick needs no outputs. Outputs are compared in their normalized units (each
//! output's variance divided by the variance of its training outputs), so that cables in metres
//! and pressures in bar weigh alike; with `normalize: false` those are the raw units.
//!
//! * `integrated_variance`: the mean latent variance over the candidates, summed over outputs;
//!   each step picks the candidate that lowers it most, `Σ_o ‖S_o e_j‖² / (S_o,jj + σ_o²)`.
//! * `max_variance`: the largest such variance; each step picks the candidate where it is largest.
//!
//! A candidate is picked at most once.
//!
//! The posterior covariance `S` over the candidates is formed once per output (packed, `crate::packed`); the
//! picks never rewrite it. After `k` picks it is `S − Σ_l s_l s_lᵀ / δ_l`, and what a step needs
//! follows from that without touching `S` but through one product `S s` per output: the variances
//! `S_jj − Σ_l s_l,j² / δ_l`, the next pick's column `S e_j − Σ_l s_l s_l,j / δ_l`, and the column
//! norms by `‖S' e_i‖² = ‖S e_i‖² − 2 s_i (S s)_i / δ + s_i² ‖s‖² / δ²` (with `S` the covariance
//! before the pick and `S'` after it).

mod greedy;

use std::borrow::Cow;

use faer::Mat;

use crate::error::GpError;
use crate::packed::PackedLower;
use crate::parallelism::Parallelism;
use crate::predict::{Posterior, TaskId};

/// What a suggestion lowers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Criterion {
    /// The mean latent variance over the candidates.
    #[default]
    IntegratedVariance,
    /// The largest latent variance over the candidates.
    MaxVariance,
}

/// The task a suggestion is for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SuggestTask<'a> {
    /// One of the posterior's tasks.
    Known(TaskId),
    /// A task without rows, by its attributes (`descriptors` models), as
    /// [`Posterior::predict_attributes`] predicts it.
    Unseen(&'a [f64]),
}

/// One output's posterior of the task over the candidates.
#[derive(Debug, Clone)]
pub struct CandidatePosterior {
    /// Latent covariance, normalized units, `N × N`.
    covariance: PackedLower,
    /// `‖S e_j‖²` of every column.
    column_norms: Vec<f64>,
    /// The task's noise variance, normalized units.
    noise: f64,
    /// Normalized variance to original units.
    scale: f64,
}

impl CandidatePosterior {
    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.covariance.len()
    }

    /// Whether there are no candidates.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The latent covariance at the candidates, normalized units.
    pub fn covariance(&self) -> Mat<f64> {
        let n = self.len();
        Mat::from_fn(n, n, |i, j| self.covariance.get(i, j))
    }

    /// The task's noise variance, normalized units.
    pub fn noise(&self) -> f64 {
        self.noise
    }

    /// The factor from normalized variances to the output's units.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}

/// The criterion and every output's variances over the candidates at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Standing {
    /// The criterion's value (normalized units, summed over outputs).
    pub criterion: f64,
    /// Per output, the mean latent variance over the candidates (original units).
    pub mean_variance: Vec<f64>,
    /// Per output, the largest latent variance over the candidates (original units).
    pub max_variance: Vec<f64>,
}

/// One chosen candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    /// Its index among the candidates.
    pub candidate: usize,
    /// The standing once it is measured (and every pick before it).
    pub after: Standing,
}

/// The chosen candidates in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Suggestion {
    /// The standing before any pick.
    pub before: Standing,
    /// The picks, in the order to measure them.
    pub picks: Vec<Pick>,
}

impl Posterior {
    /// The task's latent posterior at the row-major `candidates`, for [`suggest`]. The products of
    /// `N²` size run on `parallelism`'s threads (a caller with several outputs may rather run the
    /// outputs side by side).
    ///
    /// Errors: those of [`Posterior::predict`] and [`Posterior::predict_attributes`].
    pub fn candidate_posterior(
        &self,
        task: SuggestTask<'_>,
        candidates: &[f64],
        parallelism: Parallelism,
    ) -> Result<CandidatePosterior, GpError> {
        let x = self.normalized_inputs(candidates)?;
        let n = x.len() / self.model().data().dim().max(1);
        let (gp, terms, noise) = match task {
            SuggestTask::Known(t) => {
                let (part, local) = self.locate(t);
                let gp = &self.parts()[part];
                (gp, Cow::Borrowed(gp.known_terms(local)), gp.noise(local))
            }
            SuggestTask::Unseen(attributes) => {
                let (gp, c, c_self) = self.unseen_task(attributes)?;
                let terms = Cow::Owned(gp.task_terms(c, c_self));
                (gp, terms, gp.h.noise_variance)
            }
        };
        let made = gp.candidate_covariance(&terms, &x, parallelism.for_rows(n));
        Ok(CandidatePosterior {
            covariance: made.covariance,
            column_norms: made.column_norms,
            noise,
            scale: self.model().normalization().variance_to_original(1.0),
        })
    }
}

/// Picks `count` of the candidates greedily on `criterion`, over every output of `outputs` (all
/// of the same candidates). A step's products, one per output, run side by side in two halves
/// when `parallelism` lends threads.
///
/// Errors: no outputs, outputs of different candidates, `count` zero or above the candidates
/// ([`GpError::InvalidSpec`]).
pub fn suggest(
    outputs: Vec<CandidatePosterior>,
    count: usize,
    criterion: Criterion,
    parallelism: Parallelism,
) -> Result<Suggestion, GpError> {
    let invalid = |field: &str, message: String| GpError::InvalidSpec {
        field: field.into(),
        message,
    };
    let Some(n) = outputs.first().map(CandidatePosterior::len) else {
        return Err(invalid("outputs", "at least one output".into()));
    };
    if outputs.iter().any(|o| o.len() != n) {
        return Err(invalid(
            "outputs",
            "every output of the same candidates".into(),
        ));
    }
    if count == 0 || count > n {
        return Err(invalid(
            "count",
            format!("between 1 and the {n} candidates"),
        ));
    }
    let integrated = criterion == Criterion::IntegratedVariance;
    let mut states: Vec<greedy::OutputState<'_>> =
        outputs.iter().map(greedy::OutputState::new).collect();
    let before = standing(&states, criterion);
    let mut taken = vec![false; n];
    let mut picks = Vec::with_capacity(count);
    let mut scores = vec![0.0; n];
    for step in 0..count {
        scores.iter_mut().for_each(|x| *x = 0.0);
        for state in &states {
            state.add_scores(integrated, &mut scores);
        }
        let j = (0..n)
            .filter(|&j| !taken[j])
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
            .expect("count ≤ candidates leaves one untaken");
        taken[j] = true;
        // The column norms matter only for a pick still to come.
        let norms = integrated && step + 1 < count;
        greedy::for_each_output(&mut states, parallelism, |s| s.pick(j, norms));
        picks.push(Pick {
            candidate: j,
            after: standing(&states, criterion),
        });
    }
    Ok(Suggestion { before, picks })
}

fn standing(outputs: &[greedy::OutputState<'_>], criterion: Criterion) -> Standing {
    let n = outputs[0].variances().len();
    let summed: Vec<f64> = (0..n)
        .map(|i| outputs.iter().map(|o| o.variance(i)).sum())
        .collect();
    let criterion = match criterion {
        Criterion::IntegratedVariance => summed.iter().sum::<f64>() / n as f64,
        Criterion::MaxVariance => summed.iter().copied().fold(0.0, f64::max),
    };
    Standing {
        criterion,
        mean_variance: outputs
            .iter()
            .map(|o| o.scale() * (0..n).map(|i| o.variance(i)).sum::<f64>() / n as f64)
            .collect(),
        max_variance: outputs
            .iter()
            .map(|o| o.scale() * (0..n).map(|i| o.variance(i)).fold(0.0, f64::max))
            .collect(),
    }
}
