//! Timings of a full fit with 10 restarts (marginal likelihood, task features of dimension 2) on
//! the sets of the model bench: 6 × 51 rows in 1-D (n = 306); 6 × 216 rows in 3-D (n = 1296) on a
//! full factorial grid (as the simulator's `big`, the structured path of docs/design.md §1.10);
//! and, with `MTGP_FIT_N1296=1`, 6 × 216 rows at drawn inputs (no grid, the dense path). Printed,
//! not sampled.
//!
//! Beside the fit's time: every restart's phase (screened, polished, optimized), iterations and
//! why it stopped, and the time of one evaluation, which together show where a fit's time goes.
//! `cargo bench -p mtgp-gp --bench fit_timing`, with the thread settings tuned for two cores.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use mtgp_gp::testkit::objective::{Workspace, evaluate_in};
use mtgp_gp::testkit::synthetic::{bench_data as synthetic, bench_spec as spec, factorial_problem};
use mtgp_gp::testkit::{Layout, two_cores};
use mtgp_gp::{Normalization, Objective, TrainingData, fit};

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

    let phases: Vec<String> = r
        .iter()
        .map(|r| {
            let screening = r.screening.as_ref().map_or(String::new(), |s| {
                format!("screen {} rows {} its {} → ", s.rows, s.iterations, s.stop)
            });
            format!("{}{} {} its {}", screening, r.phase, r.iterations, r.stop)
        })
        .collect();
    println!("{label}: restarts {phases:#?}");
    println!("{label}: inference {:?}", f.report.inference);

    // The cost of one evaluation (value and gradient) at the default start, for scale.
    let normalized = Normalization::for_spec(data, s.kernel, true)
        .apply(data)
        .unwrap();
    let layout = Layout::new(&s, &normalized).unwrap();
    let theta0 = layout.to_theta(&layout.default_hyperparameters()).unwrap();
    let mut workspace = Workspace::new(two_cores());
    let repeats = 10;
    let started = Instant::now();
    for _ in 0..repeats {
        evaluate_in(
            &mut workspace,
            &s,
            &layout,
            &normalized,
            None,
            &theta0,
            true,
        )
        .unwrap();
    }
    println!(
        "{label}: {:.1} ms per evaluation",
        1e3 * started.elapsed().as_secs_f64() / f64::from(repeats)
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    time_fit("n306", &synthetic(6, 51, 1));
    time_fit("n1296_grid", &factorial_problem((6, 6, 3), 0, 0, 7));
    if std::env::var_os("MTGP_FIT_N1296").is_some() {
        time_fit("n1296", &synthetic(6, 216, 3));
    }
}
