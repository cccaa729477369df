//! Timings of a full fit with 10 restarts (marginal likelihood, task features of dimension 2) on
//! the sets of the model bench: 6 × 51 rows in 1-D (n = 306) and, with `MTGP_FIT_N1296=1`,
//! 6 × 216 rows in 3-D (n = 1296). Printed, not sampled (one fit at n = 1296 takes minutes).
//!
//! Besides `fit` itself, the same restarts are replayed through `optimize::maximize_restarts`
//! with a counting objective: evaluations per iteration and time per evaluation show where a
//! fit's time goes. `cargo bench -p mtgp-gp --bench fit_timing`. Both with the thread settings
//! tuned for two cores.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use mtgp_gp::testkit::objective::{Workspace, evaluate_in};
use mtgp_gp::testkit::optimize::{Settings, Tracker, maximize_restarts, starts};
use mtgp_gp::testkit::synthetic::{bench_data as synthetic, bench_spec as spec};
use mtgp_gp::testkit::{Layout, two_cores};
use mtgp_gp::{Normalization, Objective, Progress, TrainingData, fit};

fn time_fit(label: &str, data: &TrainingData) {
    let s = spec(Objective::MarginalLikelihood);
    let started = Instant::now();
    let f = fit(
        data.clone(),
        &s,
        two_cores(),
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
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
    let mut workspace = Workspace::new(two_cores());
    let mut count = 0usize;
    let mut evaluate = |theta: &[f64]| {
        count += 1;
        evaluate_in(&mut workspace, &s, &layout, &normalized, None, theta, true)
    };
    let settings = Settings {
        max_iterations: s.options.max_iterations,
        scale: normalized.len() as f64,
    };
    let mut progress = |_: &Progress| {};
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
