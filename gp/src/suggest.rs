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

use faer::Mat;

use crate::error::GpError;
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
    /// Latent covariance, normalized units, `N × N`: its lower triangle (the rest is not read).
    covariance: Mat<f64>,
    /// The task's noise variance, normalized units.
    noise: f64,
    /// Normalized variance to original units.
    scale: f64,
}

impl CandidatePosterior {
    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.covariance.nrows()
    }

    /// Whether there are no candidates.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The latent covariance at the candidates, normalized units.
    pub fn covariance(&self) -> Mat<f64> {
        let n = self.len();
        Mat::from_fn(n, n, |i, j| self.covariance[(i.max(j), i.min(j))])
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
        let (gp, c, c_self, noise) = match task {
            SuggestTask::Known(t) => {
                let (part, local) = self.locate(t);
                let gp = &self.parts()[part];
                let (c, c_self) = gp.task_row(local);
                (gp, c, c_self, gp.noise(local))
            }
            SuggestTask::Unseen(attributes) => {
                let (gp, c, c_self) = self.unseen_task(attributes)?;
                (gp, c, c_self, gp.h.noise_variance)
            }
        };
        let covariance = gp.candidate_covariance(&c, c_self, &x, parallelism.for_rows(n));
        Ok(CandidatePosterior {
            covariance,
            noise,
            scale: self.model().normalization().variance_to_original(1.0),
        })
    }
}

/// Picks `count` of the candidates greedily on `criterion`, over every output of `outputs` (all
/// of the same candidates). Each step is one pass over every output's lower triangle, on the
/// calling thread.
///
/// Errors: no outputs, outputs of different candidates, `count` zero or above the candidates
/// ([`GpError::InvalidSpec`]).
pub fn suggest(
    mut outputs: Vec<CandidatePosterior>,
    count: usize,
    criterion: Criterion,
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
    let before = standing(&outputs, criterion);
    let mut taken = vec![false; n];
    let mut picks = Vec::with_capacity(count);
    let integrated = criterion == Criterion::IntegratedVariance;
    // ‖S e_j‖² of every column (integrated variance only), from the lower triangle.
    let mut norms: Vec<Vec<f64>> = if integrated {
        outputs
            .iter()
            .map(|o| column_norms(&o.covariance))
            .collect()
    } else {
        Vec::new()
    };
    let mut column = vec![0.0; n];
    for _ in 0..count {
        let score = |j: usize| -> f64 {
            outputs
                .iter()
                .enumerate()
                .map(|(k, o)| {
                    let s = o.covariance[(j, j)].max(0.0);
                    if integrated {
                        norms[k][j] / (s + o.noise)
                    } else {
                        s
                    }
                })
                .sum()
        };
        let scores: Vec<f64> = (0..n).map(score).collect();
        let j = (0..n)
            .filter(|&j| !taken[j])
            .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
            .expect("count ≤ candidates leaves one untaken");
        taken[j] = true;
        for (k, o) in outputs.iter_mut().enumerate() {
            let denominator = o.covariance[(j, j)] + o.noise;
            // Column j of the symmetric matrix: row j left of the diagonal, column j below.
            for (i, v) in column.iter_mut().enumerate() {
                *v = if i < j {
                    o.covariance[(j, i)]
                } else {
                    o.covariance[(i, j)]
                };
            }
            rank_one_update(&mut o.covariance, &column, denominator, norms.get_mut(k));
        }
        picks.push(Pick {
            candidate: j,
            after: standing(&outputs, criterion),
        });
    }
    Ok(Suggestion { before, picks })
}

/// `S ← S − s sᵀ / δ` on the lower triangle, one pass over it (the matrix does not stay in cache
/// for several outputs, so passes are what a step costs), with `norms` (when given) recomputed
/// from the updated columns.
fn rank_one_update(
    s: &mut Mat<f64>,
    column: &[f64],
    denominator: f64,
    norms: Option<&mut Vec<f64>>,
) {
    let n = column.len();
    let mut norms = norms;
    if let Some(norms) = norms.as_deref_mut() {
        norms.iter_mut().for_each(|x| *x = 0.0);
    }
    for c in 0..n {
        let f = column[c] / denominator;
        let col = &mut s.col_as_slice_mut(c)[c..];
        for (v, &si) in col.iter_mut().zip(&column[c..]) {
            *v -= si * f;
        }
        if let Some(norms) = norms.as_deref_mut() {
            add_column(norms, c, col);
        }
    }
}

/// Adds the lower part `col` (rows `c..`) of column `c` of a symmetric matrix to the squared
/// column norms: to column `c`'s all of it, to column `i`'s its entry `i` (row `i` left of the
/// diagonal).
fn add_column(norms: &mut [f64], c: usize, col: &[f64]) {
    norms[c] += faer::ColRef::from_slice(col).squared_norm_l2();
    for (x, v) in norms[c + 1..].iter_mut().zip(&col[1..]) {
        *x += v * v;
    }
}

/// `‖S e_j‖²` of every column of the symmetric matrix whose lower triangle `s` holds.
fn column_norms(s: &Mat<f64>) -> Vec<f64> {
    let n = s.nrows();
    let mut norms = vec![0.0; n];
    for c in 0..n {
        add_column(&mut norms, c, &s.col_as_slice(c)[c..]);
    }
    norms
}

fn standing(outputs: &[CandidatePosterior], criterion: Criterion) -> Standing {
    let n = outputs[0].len();
    let variance = |o: &CandidatePosterior, i: usize| o.covariance[(i, i)].max(0.0);
    let summed: Vec<f64> = (0..n)
        .map(|i| outputs.iter().map(|o| variance(o, i)).sum())
        .collect();
    let criterion = match criterion {
        Criterion::IntegratedVariance => summed.iter().sum::<f64>() / n as f64,
        Criterion::MaxVariance => summed.iter().copied().fold(0.0, f64::max),
    };
    Standing {
        criterion,
        mean_variance: outputs
            .iter()
            .map(|o| o.scale * (0..n).map(|i| variance(o, i)).sum::<f64>() / n as f64)
            .collect(),
        max_variance: outputs
            .iter()
            .map(|o| o.scale * (0..n).map(|i| variance(o, i)).fold(0.0, f64::max))
            .collect(),
    }
}
