//! One output's standing during the greedy picks: its covariance `S` as formed, and what the picks
//! so far change in it (see the parent module's docs for the updates).

use super::CandidatePosterior;
use crate::packed::dot;
use crate::parallelism::Parallelism;

/// An output's variances, column norms and picked columns after the picks so far.
pub(super) struct OutputState<'a> {
    posterior: &'a CandidatePosterior,
    /// `S_jj − Σ_l s_l,j² / δ_l`.
    variances: Vec<f64>,
    /// `‖S_k e_j‖²`, kept while picks are to come (integrated variance only).
    norms: Vec<f64>,
    /// Each pick's column `s_l` of the covariance before it and `δ_l = s_l,j + σ²`.
    picked: Vec<(Vec<f64>, f64)>,
    /// `S s`, reused.
    product: Vec<f64>,
}

impl<'a> OutputState<'a> {
    pub fn new(posterior: &'a CandidatePosterior) -> Self {
        let n = posterior.len();
        Self {
            posterior,
            variances: (0..n).map(|i| posterior.covariance.get(i, i)).collect(),
            norms: posterior.column_norms.clone(),
            picked: Vec::new(),
            product: vec![0.0; n],
        }
    }

    /// The latent variances, as computed (a rounding below zero included).
    pub fn variances(&self) -> &[f64] {
        &self.variances
    }

    /// Candidate `i`'s latent variance, at least 0.
    pub fn variance(&self, i: usize) -> f64 {
        self.variances[i].max(0.0)
    }

    pub fn scale(&self) -> f64 {
        self.posterior.scale
    }

    /// Adds every candidate's score to `scores`: the drop in the summed variance that measuring it
    /// brings, `‖S e_j‖² / (S_jj + σ²)` (integrated), or its variance (max).
    pub fn add_scores(&self, integrated: bool, scores: &mut [f64]) {
        let noise = self.posterior.noise;
        for (i, score) in scores.iter_mut().enumerate() {
            let s = self.variance(i);
            *score += if integrated {
                self.norms[i] / (s + noise)
            } else {
                s
            };
        }
    }

    /// Measures candidate `j`: updates the variances and, with `norms`, the column norms.
    pub fn pick(&mut self, j: usize, norms: bool) {
        let n = self.variances.len();
        let mut column = vec![0.0; n];
        self.posterior.covariance.full_column_into(j, &mut column);
        for (s, delta) in &self.picked {
            let f = s[j] / delta;
            column.iter_mut().zip(s).for_each(|(c, &si)| *c -= si * f);
        }
        let delta = self.variances[j] + self.posterior.noise;
        if norms {
            // S_k s = S s − Σ_l s_l (s_lᵀ s) / δ_l, with S_k the covariance before this pick.
            self.posterior
                .covariance
                .product_into(&column, &mut self.product);
            for (s, d) in &self.picked {
                let f = dot(s, &column) / d;
                self.product
                    .iter_mut()
                    .zip(s)
                    .for_each(|(p, &si)| *p -= si * f);
            }
            let squared = dot(&column, &column);
            for ((x, &si), &pi) in self.norms.iter_mut().zip(&column).zip(&self.product) {
                *x += si * (si * squared / delta - 2.0 * pi) / delta;
            }
        }
        for (v, &si) in self.variances.iter_mut().zip(&column) {
            *v -= si * si / delta;
        }
        self.picked.push((column, delta));
    }
}

/// `f` on every state; in two halves on rayon's threads when `parallelism` lends them.
pub(super) fn for_each_output(
    states: &mut [OutputState<'_>],
    parallelism: Parallelism,
    f: impl Fn(&mut OutputState<'_>) + Sync,
) {
    if parallelism.is_parallel() && states.len() > 1 {
        let (first, second) = states.split_at_mut(states.len() / 2);
        rayon::join(
            || first.iter_mut().for_each(&f),
            || second.iter_mut().for_each(&f),
        );
    } else {
        states.iter_mut().for_each(f);
    }
}
