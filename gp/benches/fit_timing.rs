//! Timings of a full fit with 10 restarts (marginal likelihood, task features of dimension 2) on
//! the sets of the model bench: 6 × 51 rows in 1-D (n = 306) and, with `MTGP_FIT_N1296=1`,
//! 6 × 216 rows in 3-D (n = 1296). Printed, not sampled (one fit at n = 1296 takes minutes).
//!
//! Besides `fit` itself, the same restarts are replayed through `optimize::maximize_restarts`
//! with a counting objective: evaluations per iteration and time per evaluation show where a
//! fit's time goes. `cargo bench -p mtgp-gp --bench fit_timing`.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use mtgp_gp::normalize::Normalization;
use mtgp_gp::objective::{Workspace, evaluate_in};
use mtgp_gp::optimize::{Settings, Tracker, maximize_restarts, starts};
use mtgp_gp::params::Layout;
use mtgp_gp::spec::{DataKernel, ModelKind, ModelSpec, NoiseModel, Objective, TaskSimilarity};
use mtgp_gp::{FitOptions, TrainingData, fit};

/// The model bench's generator and data.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn synthetic(tasks: usize, rows: usize, dim: usize) -> TrainingData {
    let mut rng = Lcg(7);
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for task in 0..tasks {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| 3.0 * rng.next()).collect();
            let load = task as f64 / tasks as f64;
            y.push(
                (1.4 * p[0] + load).sin() * (1.0 + load)
                    + 0.3 * p.iter().skip(1).sum::<f64>()
                    + 0.05 * (rng.next() - 0.5),
            );
            x.extend(p);
            t.push(task);
        }
    }
    let names = (0..tasks).map(|i| format!("load{i}")).collect();
    TrainingData::new(x, dim, t, y, names, vec![]).unwrap()
}

fn spec() -> ModelSpec {
    ModelSpec {
        kind: ModelKind::Multitask,
        kernel: DataKernel::SeArd,
        task_similarity: TaskSimilarity::Features { dim: 2 },
        noise: NoiseModel::Shared,
        objective: Objective::MarginalLikelihood,
        options: FitOptions::default(),
    }
}

fn time_fit(label: &str, data: &TrainingData) {
    let s = spec();
    let started = Instant::now();
    let f = fit(data.clone(), &s, &mut |_| {}, &AtomicBool::new(false)).unwrap();
    let seconds = started.elapsed().as_secs_f64();
    let r = &f.report.restarts;
    let iterations: Vec<usize> = r.iter().map(|r| r.iterations).collect();
    let converged = r.iter().filter(|r| r.converged).count();
    let best = r.iter().filter_map(|r| r.final_objective);
    let spread: Vec<String> = best.map(|v| format!("{v:.2}")).collect();
    println!(
        "{label}: fit {seconds:.2} s, converged {converged}/{}, iterations {iterations:?}, \
         objectives {spread:?}",
        r.len()
    );

    // The same restarts through the optimizer, counting evaluations.
    let normalized = Normalization::for_spec(data, s.kernel, true)
        .apply(data)
        .unwrap();
    let layout = Layout::new(&s, &normalized).unwrap();
    let theta0 = layout.to_theta(&layout.default_hyperparameters()).unwrap();
    let bounds = layout.bounds();
    let all = starts(&theta0, &bounds, s.options.restarts, s.options.seed);
    let mut workspace = Workspace::default();
    let mut count = 0usize;
    let mut evaluate = |theta: &[f64]| {
        count += 1;
        evaluate_in(&mut workspace, &s, &layout, &normalized, None, theta, true)
    };
    let settings = Settings {
        max_iterations: s.options.max_iterations,
        scale: normalized.len() as f64,
    };
    let mut progress = |_: &mtgp_gp::Progress| {};
    let cancel = AtomicBool::new(false);
    let mut tracker = Tracker {
        done: 0,
        total: all.len(),
        best: None,
        progress: &mut progress,
        cancel: &cancel,
    };
    let started = Instant::now();
    let runs = maximize_restarts(&mut evaluate, &all, &bounds, settings, &mut tracker).unwrap();
    let seconds = started.elapsed().as_secs_f64();
    let iterations: usize = runs
        .iter()
        .filter_map(|r| r.result.as_ref().ok())
        .map(|o| o.iterations)
        .sum();
    println!(
        "{label}: optimizer alone {seconds:.2} s, {count} evaluations in {iterations} iterations \
         ({:.2} per iteration), {:.1} ms per evaluation",
        count as f64 / iterations.max(1) as f64,
        1e3 * seconds / count.max(1) as f64
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    time_fit("n306", &synthetic(6, 51, 1));
    if std::env::var_os("MTGP_FIT_N1296").is_some() {
        time_fit("n1296", &synthetic(6, 216, 3));
    }
}
