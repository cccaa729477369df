//! The optimizer on closed-form functions: it finds known maxima, respects bounds, reports
//! progress, cancels, and skips failing starts.

use std::sync::atomic::AtomicBool;

use mtgp_gp::GpError;
use mtgp_gp::testkit::objective::Evaluation;
use mtgp_gp::testkit::optimize::{
    Settings, Stop, Tolerance, Tracker, best_first, maximize, maximize_restarts, starts,
};

/// Minus the Rosenbrock function (maximum 0 at (1, 1)).
fn neg_rosenbrock(t: &[f64]) -> Result<Evaluation, GpError> {
    let (x, y) = (t[0], t[1]);
    let value = -((1.0 - x).powi(2) + 100.0 * (y - x * x).powi(2));
    let gradient = vec![
        -(-2.0 * (1.0 - x) - 400.0 * x * (y - x * x)),
        -(200.0 * (y - x * x)),
    ];
    Ok(Evaluation {
        value,
        gradient,
        jitter: 0.0,
    })
}

const SETTINGS: Settings = Settings {
    max_iterations: 500,
    scale: 1.0,
    tolerance: Tolerance::TIGHT,
};

#[test]
fn rosenbrock_maximum_is_found_inside_a_box() {
    let mut f = neg_rosenbrock;
    let bounds = [(-5.0, 5.0), (-5.0, 5.0)];
    let out = maximize(&mut f, &[-1.2, 1.0], &bounds, SETTINGS, &mut |_, _| Ok(())).unwrap();
    assert!((out.theta[0] - 1.0).abs() < 1e-4, "{:?}", out);
    assert!((out.theta[1] - 1.0).abs() < 1e-4, "{:?}", out);
    assert!(out.value > -1e-8);
    assert!(out.iterations > 5);
    assert!(out.stop.converged(), "{:?}", out.stop);
}

#[test]
fn every_run_says_why_it_stopped() {
    let bounds = [(-5.0, 5.0), (-5.0, 5.0)];
    let run = |max_iterations, tolerance| {
        let settings = Settings {
            max_iterations,
            scale: 1.0,
            tolerance,
        };
        maximize(
            &mut neg_rosenbrock,
            &[-1.2, 1.0],
            &bounds,
            settings,
            &mut |_, _| Ok(()),
        )
        .unwrap()
    };
    let capped = run(3, Tolerance::TIGHT);
    assert_eq!((capped.stop, capped.iterations), (Stop::IterationCap, 3));
    assert!(!capped.stop.converged());
    let tight = run(500, Tolerance::TIGHT);
    let loose = run(500, Tolerance::LOOSE);
    assert!(tight.stop.converged() && loose.stop.converged());
    assert!(loose.iterations < tight.iterations, "{loose:?} {tight:?}");
    // The gradient at the tight stop is below its tolerance, or the objective stopped moving.
    let g = neg_rosenbrock(&tight.theta).unwrap().gradient;
    let largest = g.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    assert!(
        largest < 1e-4 || tight.stop == Stop::RelativeChange,
        "{largest} {tight:?}"
    );
    // Nothing free: the start, evaluated once.
    let mut constant = |_: &[f64]| {
        Ok(Evaluation {
            value: 2.5,
            gradient: vec![],
            jitter: 0.0,
        })
    };
    let none = maximize(&mut constant, &[], &[], SETTINGS, &mut |_, _| Ok(())).unwrap();
    assert_eq!((none.stop, none.value), (Stop::NothingFree, 2.5));
}

#[test]
fn a_maximum_outside_the_box_ends_at_the_bound() {
    // -(x-3)² on [-1, 2] has its constrained maximum at x = 2 (value -1).
    let mut f = |t: &[f64]| {
        Ok(Evaluation {
            value: -(t[0] - 3.0).powi(2) - (t[1] + 0.5).powi(2),
            gradient: vec![-2.0 * (t[0] - 3.0), -2.0 * (t[1] + 0.5)],
            jitter: 0.0,
        })
    };
    let bounds = [(-1.0, 2.0), (-1.0, 2.0)];
    let out = maximize(&mut f, &[0.0, 0.0], &bounds, SETTINGS, &mut |_, _| Ok(())).unwrap();
    assert!(
        out.theta[0] <= 2.0 && out.theta[0] > 2.0 - 1e-3,
        "{:?}",
        out
    );
    assert!((out.theta[1] + 0.5).abs() < 1e-5, "{:?}", out);
    assert!((out.value + 1.0).abs() < 2e-3);
}

#[test]
fn restarts_are_seeded_reported_and_the_best_wins() {
    // Two maxima: f = -(x²-1)² + 0.3x has its global maximum near x = +1.
    let mut f = |t: &[f64]| {
        let x = t[0];
        Ok(Evaluation {
            value: -(x * x - 1.0).powi(2) + 0.3 * x,
            gradient: vec![-4.0 * x * (x * x - 1.0) + 0.3],
            jitter: 0.0,
        })
    };
    let bounds = [(-3.0, 3.0)];
    let s = starts(&[-1.0], &bounds, 6, 11);
    assert_eq!(s, starts(&[-1.0], &bounds, 6, 11));
    assert_ne!(s, starts(&[-1.0], &bounds, 6, 12));
    assert!(s.iter().all(|p| (-3.0..=1.0).contains(&p[0])));
    let cancel = AtomicBool::new(false);
    let mut seen = Vec::new();
    let mut progress = |p: &mtgp_gp::Progress| seen.push((p.restart, p.iteration));
    let mut tracker = Tracker {
        done: 0,
        total: 6,
        best: None,
        progress: &mut progress,
        cancel: &cancel,
        phase: "optimizing",
    };
    let runs = maximize_restarts(&mut f, &s, &bounds, SETTINGS, true, &mut tracker).unwrap();
    assert_eq!(runs.len(), 6);
    let b = best_first(&runs)[0];
    let x = runs[b].result.as_ref().unwrap().theta[0];
    // Stationary point of the global maximum: 4x(x²-1) = 0.3 near x ≈ 1.036.
    assert!(
        (4.0 * x * (x * x - 1.0) - 0.3).abs() < 1e-4 && x > 0.0,
        "{x}"
    );
    assert!(seen.iter().any(|&(r, _)| r == 6));
    assert!(seen.iter().any(|&(_, i)| i > 0));
}

#[test]
fn cancel_stops_with_the_typed_error() {
    let mut f = neg_rosenbrock;
    let cancel = AtomicBool::new(true);
    let mut progress = |_: &mtgp_gp::Progress| {};
    let mut tracker = Tracker {
        done: 0,
        total: 1,
        best: None,
        progress: &mut progress,
        cancel: &cancel,
        phase: "optimizing",
    };
    let err = maximize_restarts(
        &mut f,
        &[vec![0.0, 0.0]],
        &[(-5.0, 5.0); 2],
        SETTINGS,
        true,
        &mut tracker,
    )
    .unwrap_err();
    assert_eq!(err, GpError::Cancelled);
}

#[test]
fn failing_starts_are_skipped_with_their_error() {
    // Fails for x < 0, like a factorization that fails in part of the space.
    let mut f = |t: &[f64]| {
        if t[0] < 0.0 {
            Err(GpError::NotPositiveDefinite { jitter: 1e-2 })
        } else {
            Ok(Evaluation {
                value: -(t[0] - 1.0).powi(2),
                gradient: vec![-2.0 * (t[0] - 1.0)],
                jitter: 1e-9,
            })
        }
    };
    let cancel = AtomicBool::new(false);
    let mut progress = |_: &mtgp_gp::Progress| {};
    let mut tracker = Tracker {
        done: 0,
        total: 2,
        best: None,
        progress: &mut progress,
        cancel: &cancel,
        phase: "optimizing",
    };
    let runs = maximize_restarts(
        &mut f,
        &[vec![-1.0], vec![0.5]],
        &[(-2.0, 2.0)],
        SETTINGS,
        true,
        &mut tracker,
    )
    .unwrap();
    assert_eq!(
        runs[0].result,
        Err(GpError::NotPositiveDefinite { jitter: 1e-2 })
    );
    let ok = runs[1].result.as_ref().unwrap();
    assert!((ok.theta[0] - 1.0).abs() < 1e-5);
    assert_eq!(ok.jitter, 1e-9);
    assert_eq!(best_first(&runs), vec![1]);
}
