//! The coordinates the optimizer moves learned task features in (docs/design.md §1.6).
//!
//! The features kernel `exp(−½‖φ_p − φ_q‖²)` depends only on differences of features, so every
//! objective is invariant to translating, rotating and reflecting all of them together: directions
//! along which an optimizer drifts without improving anything. And the optimum is often a tight
//! cloud (tasks whose correlations are `1 − 10⁻⁵`), whose overall scale raw coordinates express
//! badly: shrinking the cloud tenfold moves every coordinate, and the objective is a function of
//! `log` of the spread more than of the spread.
//!
//! So the features are parametrized as `φ = s·ψ`, `log s` one coordinate, and the gauge removed:
//! an anchor task `a` at the origin, a second task `b` at `(s, 0, …)` (its `ψ` fixed at the first
//! unit vector), and the `j`-th further task (in the order `a, b, …`) with `min(j, D_φ)` coordinates
//! of `ψ`, the rest zero. For `D_φ = 2` that is `2M − 3` coordinates in place of `2M`. The anchors are
//! the two tasks farthest apart in the first start, so that `s` measures the cloud's extent and the
//! `ψ` stay of order one. Every point of these coordinates is a configuration of features (mapped
//! back when reported), and every configuration is one of them up to the gauge.

use faer::Mat;

use crate::layout::{Layout, Role, TaskForm};

/// `log s` lies within these bounds.
const LOG_SCALE_BOUNDS: (f64, f64) = (-18.0, 3.0);
/// Every `ψ` coordinate lies within `±` this.
const SHAPE_BOUND: f64 = 100.0;
/// The smallest `s` a start maps to (anchors at one point).
const MIN_SCALE: f64 = 1e-8;

/// The map between `θ` (the layout's free entries) and the reduced coordinates `ω`.
#[derive(Debug, Clone)]
pub(crate) struct Gauge {
    /// `θ` index of feature `k` of task `p`.
    feature: Vec<Vec<usize>>,
    /// The `θ` indices of the other entries, copied to the front of `ω` in this order.
    other: Vec<usize>,
    /// The tasks in gauge order: the anchors, then the rest.
    order: Vec<usize>,
    dim: usize,
    theta_len: usize,
}

impl Gauge {
    /// The gauge of `layout`, when it learns free task features of at least two tasks; the anchors
    /// are chosen from `theta` (the first start).
    pub(crate) fn new(layout: &Layout, theta: &[f64]) -> Option<Self> {
        let TaskForm::Features { dim } = layout.task else {
            return None;
        };
        let m = layout.task_count;
        let free: Vec<_> = layout.entries.iter().filter(|e| e.free).collect();
        let mut feature = vec![vec![usize::MAX; dim]; m];
        let mut other = Vec::new();
        for (i, e) in free.iter().enumerate() {
            match e.role {
                Role::Feature(p, k) => feature[p][k] = i,
                _ => other.push(i),
            }
        }
        let all_free = feature.iter().flatten().all(|&i| i != usize::MAX);
        if m < 2 || !all_free {
            return None;
        }
        let mut gauge = Self {
            feature,
            other,
            order: Vec::new(),
            dim,
            theta_len: free.len(),
        };
        let (a, b) = gauge.farthest_pair(theta);
        gauge.order = [a, b]
            .into_iter()
            .chain((0..m).filter(|&p| p != a && p != b))
            .collect();
        Some(gauge)
    }

    fn phi(&self, theta: &[f64], p: usize) -> Vec<f64> {
        self.feature[p].iter().map(|&i| theta[i]).collect()
    }

    fn farthest_pair(&self, theta: &[f64]) -> (usize, usize) {
        let m = self.feature.len();
        let mut best = (0, 1, -1.0);
        for p in 0..m {
            for q in p + 1..m {
                let (fp, fq) = (self.phi(theta, p), self.phi(theta, q));
                let d: f64 = fp.iter().zip(&fq).map(|(x, y)| (x - y) * (x - y)).sum();
                if d > best.2 {
                    best = (p, q, d);
                }
            }
        }
        (best.0, best.1)
    }

    /// Coordinates of `ψ` the task at gauge position `j` has (its first ones; the rest are zero).
    fn shape_len(&self, j: usize) -> usize {
        if j < 2 { 0 } else { j.min(self.dim) }
    }

    /// The length of `ω`.
    pub(crate) fn len(&self) -> usize {
        self.other.len()
            + 1
            + (0..self.order.len())
                .map(|j| self.shape_len(j))
                .sum::<usize>()
    }

    /// `ω` of a `θ`: the features translated so that the first anchor is at the origin, rotated
    /// (a QR factorization of the other tasks' offsets in gauge order) into the triangular form,
    /// and divided by the anchors' distance.
    pub(crate) fn reduce(&self, theta: &[f64]) -> Vec<f64> {
        let mut omega: Vec<f64> = self.other.iter().map(|&i| theta[i]).collect();
        let origin = self.phi(theta, self.order[0]);
        let m = self.order.len();
        let offsets = Mat::from_fn(self.dim, m - 1, |k, j| {
            self.phi(theta, self.order[j + 1])[k] - origin[k]
        });
        let r = triangular(&offsets);
        let s = r[(0, 0)].abs().max(MIN_SCALE);
        omega.push(s.ln());
        for j in 2..m {
            for k in 0..self.shape_len(j) {
                omega.push((r[(k, j - 1)] / s).clamp(-SHAPE_BOUND, SHAPE_BOUND));
            }
        }
        omega
    }

    /// The `θ` of an `ω`.
    pub(crate) fn expand(&self, omega: &[f64]) -> Vec<f64> {
        let mut theta = vec![0.0; self.theta_len];
        for (w, &i) in omega.iter().zip(&self.other) {
            theta[i] = *w;
        }
        let mut at = self.other.len();
        let s = omega[at].exp();
        at += 1;
        for (j, &p) in self.order.iter().enumerate() {
            for k in 0..self.dim {
                theta[self.feature[p][k]] = match j {
                    1 if k == 0 => s,
                    j if j >= 2 && k < self.shape_len(j) => s * omega[at + k],
                    _ => 0.0,
                };
            }
            at += self.shape_len(j);
        }
        theta
    }

    /// `∂f/∂ω` from `∂f/∂θ` at `ω`: `∂φ/∂log s = φ` and `∂φ_p/∂ψ_p = s`.
    pub(crate) fn gradient(&self, omega: &[f64], theta_gradient: &[f64]) -> Vec<f64> {
        let mut out: Vec<f64> = self.other.iter().map(|&i| theta_gradient[i]).collect();
        let s_at = out.len();
        let s = omega[s_at].exp();
        let mut d_log_s = 0.0;
        let mut shapes = Vec::new();
        let mut at = s_at + 1;
        for (j, &p) in self.order.iter().enumerate() {
            let g: Vec<f64> = self.feature[p].iter().map(|&i| theta_gradient[i]).collect();
            match j {
                0 => {}
                1 => d_log_s += s * g[0],
                _ => {
                    for (k, gk) in g.iter().enumerate().take(self.shape_len(j)) {
                        d_log_s += s * omega[at + k] * gk;
                        shapes.push(s * gk);
                    }
                }
            }
            at += self.shape_len(j);
        }
        out.push(d_log_s);
        out.extend(shapes);
        out
    }

    /// The bounds of `ω` from those of `θ`.
    pub(crate) fn bounds(&self, theta_bounds: &[(f64, f64)]) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = self.other.iter().map(|&i| theta_bounds[i]).collect();
        out.push(LOG_SCALE_BOUNDS);
        let shapes = self.len() - out.len();
        out.extend(std::iter::repeat_n((-SHAPE_BOUND, SHAPE_BOUND), shapes));
        out
    }
}

/// The upper-trapezoidal `R` of a QR factorization of `a` (`d × c`), with a non-negative first
/// entry: the columns of `a` in an orthonormal basis whose first vector is along `a`'s first
/// column, second in the plane of the first two, and so on.
fn triangular(a: &Mat<f64>) -> Mat<f64> {
    let (d, c) = a.shape();
    let mut r = a.clone();
    // Householder reflections, column by column (`d ≤ c` in practice and `d` is 2 or 3).
    for k in 0..d.min(c) {
        let norm: f64 = (k..d).map(|i| r[(i, k)] * r[(i, k)]).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if r[(k, k)] > 0.0 { -norm } else { norm };
        let mut v: Vec<f64> = (k..d).map(|i| r[(i, k)]).collect();
        v[0] -= alpha;
        let vv: f64 = v.iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        for j in k..c {
            let dot: f64 = (k..d).map(|i| v[i - k] * r[(i, j)]).sum();
            let f = 2.0 * dot / vv;
            for i in k..d {
                r[(i, j)] -= f * v[i - k];
            }
        }
    }
    // Non-negative diagonal: the first anchor offset lands on `+e₁`, the next task in the upper
    // half-plane, and so on (a reflection of the whole cloud is a gauge too), so that reducing an
    // expanded `ω` of this form gives it back.
    for k in 0..d.min(c) {
        if r[(k, k)] < 0.0 {
            for j in 0..c {
                r[(k, j)] = -r[(k, j)];
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{ModelSpec, TaskSimilarity};
    use crate::training_data::TrainingData;

    /// `tasks` tasks of 6 rows in 2-D.
    fn synthetic_data(tasks: usize, rows: usize, dim: usize, _seed: u64) -> TrainingData {
        let n = tasks * rows;
        TrainingData::new(
            (0..n * dim).map(|i| (i as f64 * 0.37).sin()).collect(),
            dim,
            (0..n).map(|i| i / rows).collect(),
            (0..n).map(|i| (i as f64 * 0.11).cos()).collect(),
            (0..tasks).map(|t| format!("t{t}")).collect(),
            vec![],
        )
        .unwrap()
    }

    fn layout(tasks: usize, dim: usize) -> Layout {
        let data = synthetic_data(tasks, 6, 2, 7);
        let spec = ModelSpec {
            task_similarity: TaskSimilarity::Features { dim },
            ..ModelSpec::default()
        };
        Layout::new(&spec, &data).unwrap()
    }

    /// The squared distances between all pairs of tasks' features in `theta`.
    fn distances(g: &Gauge, theta: &[f64]) -> Vec<f64> {
        let m = g.feature.len();
        let mut out = Vec::new();
        for p in 0..m {
            for q in p + 1..m {
                let (a, b) = (g.phi(theta, p), g.phi(theta, q));
                out.push(a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum());
            }
        }
        out
    }

    #[test]
    fn reducing_and_expanding_keeps_every_distance_between_tasks() {
        for (tasks, dim) in [(5, 2), (6, 3), (3, 1), (2, 2), (4, 4)] {
            let l = layout(tasks, dim);
            let theta: Vec<f64> = (0..l.len())
                .map(|i| ((i * 37 + 11) % 17) as f64 / 7.0 - 1.1)
                .collect();
            let g = Gauge::new(&l, &theta).unwrap();
            let omega = g.reduce(&theta);
            assert_eq!(omega.len(), g.len());
            let back = g.expand(&omega);
            for (a, b) in distances(&g, &theta).iter().zip(distances(&g, &back)) {
                assert!(
                    (a - b).abs() < 1e-12 * (1.0 + a),
                    "{tasks}×{dim}: {a} vs {b}"
                );
            }
            // Not a feature: copied as it is.
            for &i in &g.other {
                assert_eq!(theta[i], back[i]);
            }
            // Expanding then reducing is the identity on ω.
            let again = g.reduce(&back);
            for (a, b) in omega.iter().zip(&again) {
                assert!((a - b).abs() < 1e-10, "{tasks}×{dim}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn two_dimensional_features_of_m_tasks_have_2m_minus_3_coordinates() {
        let l = layout(6, 2);
        let theta = vec![0.3; l.len()];
        let mut theta = theta;
        // Distinct features, so that the anchors are well defined.
        for (k, t) in theta.iter_mut().enumerate() {
            *t += 0.01 * k as f64;
        }
        let g = Gauge::new(&l, &theta).unwrap();
        assert_eq!(g.len() - g.other.len(), 2 * 6 - 3);
    }

    #[test]
    fn the_gradient_in_reduced_coordinates_is_the_chain_rule() {
        let l = layout(4, 2);
        let theta: Vec<f64> = (0..l.len()).map(|i| (i as f64 * 0.7).sin()).collect();
        let g = Gauge::new(&l, &theta).unwrap();
        let omega = g.reduce(&theta);
        // A smooth function of θ and its gradient.
        let f = |t: &[f64]| -> f64 {
            t.iter()
                .enumerate()
                .map(|(i, x)| (x * (i as f64 + 1.0)).cos())
                .sum()
        };
        let df = |t: &[f64]| -> Vec<f64> {
            t.iter()
                .enumerate()
                .map(|(i, x)| -(i as f64 + 1.0) * (x * (i as f64 + 1.0)).sin())
                .collect()
        };
        let analytic = g.gradient(&omega, &df(&g.expand(&omega)));
        for i in 0..omega.len() {
            let h = 1e-6;
            let (mut up, mut down) = (omega.clone(), omega.clone());
            up[i] += h;
            down[i] -= h;
            let numeric = (f(&g.expand(&up)) - f(&g.expand(&down))) / (2.0 * h);
            assert!(
                (numeric - analytic[i]).abs() < 1e-6,
                "{i}: {numeric} vs {}",
                analytic[i]
            );
        }
    }

    #[test]
    fn fixed_features_and_other_task_kernels_have_no_gauge() {
        let data = synthetic_data(4, 6, 2, 7);
        let spec = ModelSpec {
            task_similarity: TaskSimilarity::FixedFeatures {
                features: vec![vec![0.0, 1.0]; 4],
            },
            ..ModelSpec::default()
        };
        let l = Layout::new(&spec, &data).unwrap();
        assert!(Gauge::new(&l, &vec![0.0; l.len()]).is_none());
        let l = layout(1, 2);
        assert!(Gauge::new(&l, &vec![0.0; l.len()]).is_none());
    }
}
