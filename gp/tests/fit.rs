//! `fit` end to end: hyperparameter recovery on data sampled from a known GP, determinism,
//! progress, cancellation, failures, validation, and the reported log marginal likelihood.

use std::sync::atomic::{AtomicBool, Ordering};

use faer::{Mat, Side};
use mtgp_gp::Parallelism;
use mtgp_gp::spec::{ModelKind, TaskSimilarity};
use mtgp_gp::testkit::dense::{Dense, se_ard, task_kernel};
use mtgp_gp::testkit::quiet_fit as quiet;
use mtgp_gp::testkit::synthetic::{data, hyper, loads, model_spec as spec};
use mtgp_gp::{
    Fit, GpError, Hyperparameters, ModelHyperparameters, ModelSpec, Progress, TrainingData, fit,
};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// `tasks × rows` rows in `dim` inputs on [0, 4] with outputs drawn from the MTGP with `h`
/// (task features in `h`, or one task), plus a constant offset of 10.
fn sample(h: &Hyperparameters, tasks: usize, rows: usize, dim: usize, seed: u64) -> TrainingData {
    let mut rng = StdRng::seed_from_u64(seed);
    let n = tasks * rows;
    let x: Vec<f64> = (0..n * dim).map(|_| rng.random_range(0.0..4.0)).collect();
    let t: Vec<usize> = (0..n).map(|i| i / rows).collect();
    let pt = |i: usize| &x[i * dim..(i + 1) * dim];
    let k = Mat::from_fn(n, n, |i, j| {
        task_kernel(h, t[i], t[j]) * se_ard(h, pt(i), pt(j))
            + if i == j { h.noise_variance } else { 0.0 }
    });
    let l = k.llt(Side::Lower).unwrap();
    // Box–Muller standard normals.
    let z: Vec<f64> = (0..n)
        .map(|_| {
            let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        })
        .collect();
    let y: Vec<f64> = (0..n)
        .map(|i| 10.0 + (0..=i).map(|j| l.L()[(i, j)] * z[j]).sum::<f64>())
        .collect();
    let names = (0..tasks).map(|i| format!("t{i}")).collect();
    TrainingData::new(x, dim, t, y, names, vec![]).unwrap()
}

fn shared(fit: &Fit) -> &Hyperparameters {
    match fit.model.hyperparameters() {
        ModelHyperparameters::Shared(h) => h,
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_optimizer_recovers_the_hyperparameters_of_a_sampled_gp() {
    // One task, two inputs, 300 rows. Tolerances: length scales within 20 %, noise within 30 %,
    // signal variance within a factor 2 (the least identified of the three).
    let truth = Hyperparameters {
        signal_variance: 1.5,
        lengthscales: vec![0.7, 2.0],
        noise_variance: 0.04,
        ..Hyperparameters::default()
    };
    let d = sample(&truth, 1, 300, 2, 5);
    let mut s = spec(ModelKind::Pooled, true);
    s.options.restarts = 3;
    s.options.max_iterations = 200;
    let f = quiet(d, &s).unwrap();
    let h = shared(&f);
    for (got, want) in h.lengthscales.iter().zip(&truth.lengthscales) {
        assert!((got / want - 1.0).abs() < 0.2, "{h:?}");
    }
    assert!(
        (h.noise_variance / truth.noise_variance - 1.0).abs() < 0.3,
        "{h:?}"
    );
    let r = h.signal_variance / truth.signal_variance;
    assert!((0.5..2.0).contains(&r), "{h:?}");
    assert!(
        f.report.restarts.iter().any(|r| r.converged),
        "{:?}",
        f.report.restarts
    );
}

#[test]
fn the_task_similarity_of_a_sampled_mtgp_is_recovered() {
    // Three tasks with K_t[0,1] = 0.88, K_t[0,2] = 0.14, K_t[1,2] = 0.32; 80 rows each, 1-D.
    // Features are identified only up to rotation and translation, K_t is: within 0.15.
    let truth = Hyperparameters {
        signal_variance: 1.0,
        lengthscales: vec![0.8],
        noise_variance: 0.01,
        task_features: Some(vec![vec![0.0, 0.0], vec![0.5, 0.0], vec![2.0, 0.0]]),
        ..Hyperparameters::default()
    };
    let d = sample(&truth, 3, 80, 1, 9);
    let mut s = spec(ModelKind::Multitask, true);
    s.options.restarts = 4;
    s.options.max_iterations = 200;
    let f = quiet(d, &s).unwrap();
    let k = f.model.task_similarity();
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let want = task_kernel(&truth, a, b);
        assert!(
            (k[a][b] - want).abs() < 0.15,
            "{a}{b}: {} vs {want}",
            k[a][b]
        );
    }
}

#[test]
fn a_multitask_fit_with_a_curved_valley_declares_convergence_within_the_cap() {
    // Six phase-shifted, scaled sines `(1 + l)·sin(1.4x + l)` with little noise: the tasks are
    // nearly rank-2 correlated, so the features' maximum lies at the end of a long curved valley
    // in 15 parameters — the case where a short L-BFGS history crawls to the iteration cap.
    // Every restart must stop on a convergence criterion instead.
    let (tasks, rows) = (6, 51);
    let noise = |rng: &mut StdRng| 0.05 * (rng.random::<f64>() - 0.5);
    let d = loads(&mut StdRng::seed_from_u64(7), (tasks, rows, 1), noise)
        .data((0..tasks).map(|i| format!("t{i}")).collect(), vec![]);
    let mut s = spec(ModelKind::Multitask, true);
    s.options.restarts = 4;
    s.options.max_iterations = 200;
    let f = quiet(d, &s).unwrap();
    for r in &f.report.restarts {
        assert!(
            r.converged && r.iterations < s.options.max_iterations,
            "{r:?}"
        );
    }
}

#[test]
fn the_same_seed_gives_bit_identical_results_and_another_seed_other_starts() {
    let d = data(3, 15, 2, 8);
    let mut cv = spec(ModelKind::Multitask, true);
    cv.objective = mtgp_gp::Objective::CrossValidation { folds: 3 };
    let cv_a = quiet(d.clone(), &cv).unwrap();
    let cv_b = quiet(d.clone(), &cv).unwrap();
    assert_eq!(cv_a.model, cv_b.model);
    assert_eq!(cv_a.report, cv_b.report);
    let s = spec(ModelKind::Multitask, true);
    let a = quiet(d.clone(), &s).unwrap();
    let b = quiet(d.clone(), &s).unwrap();
    assert_eq!(a.model, b.model);
    assert_eq!(a.report, b.report);
    assert_ne!(a.model, cv_a.model);
    // The default start, then the one from the tasks' similarity, then random draws: only the
    // draws depend on the seed.
    let mut other = s.clone();
    other.options.seed = 4;
    other.options.restarts = 3;
    let mut three = s.clone();
    three.options.restarts = 3;
    let (a, c) = (quiet(d.clone(), &three).unwrap(), quiet(d, &other).unwrap());
    let origins: Vec<&str> = a
        .report
        .restarts
        .iter()
        .map(|r| r.origin.as_str())
        .collect();
    assert_eq!(origins, ["default", "similarity", "random"]);
    assert_eq!(a.report.restarts[0].start, c.report.restarts[0].start);
    assert_eq!(a.report.restarts[1].start, c.report.restarts[1].start);
    assert_ne!(a.report.restarts[2].start, c.report.restarts[2].start);
}

#[test]
fn every_restart_and_iteration_is_reported() {
    let d = data(2, 12, 1, 2);
    let mut s = spec(ModelKind::Independent, true);
    s.options.restarts = 3;
    let mut seen: Vec<Progress> = Vec::new();
    let f = fit(
        d,
        &s,
        Parallelism::SEQUENTIAL,
        &mut |p| seen.push(p.clone()),
        &AtomicBool::new(false),
    )
    .unwrap();
    // Independent: 3 starts for each of 2 tasks, each start screened and the best 2 polished:
    // 5 runs per task, numbered 1..=10 of 10, screening before polishing.
    assert_eq!(f.report.restarts.len(), 6);
    assert_eq!(f.report.restarts[0].task.as_deref(), Some("load0"));
    assert_eq!(f.report.restarts[5].task.as_deref(), Some("load1"));
    assert!(seen.iter().all(|p| p.restarts == 10));
    for r in 1..=10 {
        let phase = if (r - 1) % 5 < 3 {
            "screening"
        } else {
            "polishing"
        };
        assert!(
            seen.iter().any(|p| p.restart == r && p.phase == phase),
            "{r}"
        );
    }
    assert!(seen.iter().any(|p| p.iteration > 0));
    let best: Vec<f64> = seen.iter().filter_map(|p| p.best_objective).collect();
    assert!(best.windows(2).all(|w| w[1] >= w[0]));
    for task in f.report.restarts.chunks(3) {
        let phases: Vec<&str> = task.iter().map(|r| r.phase.as_str()).collect();
        assert_eq!(
            phases.iter().filter(|p| **p == "polished").count(),
            2,
            "{phases:?}"
        );
        assert_eq!(
            phases.iter().filter(|p| **p == "screened").count(),
            1,
            "{phases:?}"
        );
        for r in task {
            // Screened on all 12 rows: every objective is the fit's own.
            assert_eq!(r.screening.as_ref().map(|s| s.rows), Some(12), "{r:?}");
            assert!(r.final_objective.is_some() && r.error.is_none(), "{r:?}");
            assert!(!r.stop.is_empty(), "{r:?}");
        }
        // The polished are the two best screenings, and polishing never loses ground.
        let screened =
            |r: &mtgp_gp::RestartReport| r.screening.as_ref().unwrap().objective.unwrap();
        let left = task.iter().find(|r| r.phase == "screened").unwrap();
        for r in task.iter().filter(|r| r.phase == "polished") {
            assert!(screened(r) >= screened(left), "{task:?}");
            assert!(r.final_objective.unwrap() >= screened(r) - 1e-9, "{r:?}");
        }
    }
    assert!(matches!(f.model.hyperparameters(), ModelHyperparameters::PerTask(v) if v.len() == 2));
}

#[test]
fn cancel_during_a_fit_returns_cancelled() {
    let d = data(3, 15, 2, 8);
    let cancel = AtomicBool::new(false);
    let mut calls = 0;
    let result = fit(
        d,
        &spec(ModelKind::Multitask, true),
        Parallelism::SEQUENTIAL,
        &mut |p| {
            calls += 1;
            if p.iteration >= 2 {
                cancel.store(true, Ordering::Relaxed);
            }
        },
        &cancel,
    );
    assert_eq!(result.unwrap_err(), GpError::Cancelled);
    assert!(calls >= 3);
}

#[test]
fn when_every_restart_fails_the_error_is_typed() {
    // Outputs of 1e200 on the raw scale overflow yᵀK⁻¹y: no start can be evaluated.
    let d = data(2, 5, 1, 3);
    let y: Vec<f64> = d.outputs().iter().map(|v| v * 1e200).collect();
    let d = TrainingData::new(
        d.inputs().to_vec(),
        1,
        d.tasks().to_vec(),
        y,
        d.task_names().to_vec(),
        vec![],
    )
    .unwrap();
    let err = quiet(d, &spec(ModelKind::Multitask, false)).unwrap_err();
    assert!(
        matches!(err, GpError::AllRestartsFailed { restarts: 2, .. }),
        "{err:?}"
    );
}

#[test]
fn without_optimizing_the_given_hyperparameters_are_final() {
    let d = data(3, 10, 2, 4);
    let h = hyper(3, 2);
    let mut s = spec(ModelKind::Multitask, false);
    s.options.optimize = false;
    s.options.initial = Some(ModelHyperparameters::Shared(h.clone()));
    let f = quiet(d.clone(), &s).unwrap();
    assert_eq!(shared(&f), &h);
    assert!(f.report.restarts.is_empty());
    let dense = Dense::new(&d, &h, 0.0);
    assert!((f.report.log_marginal_likelihood - dense.log_marginal_likelihood()).abs() < 1e-8);
    assert!((f.report.objective - dense.log_marginal_likelihood()).abs() < 1e-8);
}

#[test]
fn the_reported_lml_is_of_the_raw_outputs_in_original_units() {
    let d = data(3, 10, 2, 4);
    let f = quiet(d.clone(), &spec(ModelKind::Multitask, true)).unwrap();
    let h = shared(&f);
    let mean = f.model.normalization().output_mean;
    let dense = Dense::new(&d, h, mean);
    assert!((f.report.log_marginal_likelihood - dense.log_marginal_likelihood()).abs() < 1e-7);
    // The optimized objective is the normalized one: they differ by the Jacobian n·log s_y.
    let jacobian = d.len() as f64 * f.model.normalization().output_scale.ln();
    assert!((f.report.objective - jacobian - f.report.log_marginal_likelihood).abs() < 1e-6);
}

#[test]
fn invalid_setups_are_rejected() {
    let d = data(3, 6, 1, 1);
    // A task without rows.
    let mut names = d.task_names().to_vec();
    names.push("empty".into());
    let with_empty = TrainingData::new(
        d.inputs().to_vec(),
        1,
        d.tasks().to_vec(),
        d.outputs().to_vec(),
        names,
        vec![],
    )
    .unwrap();
    assert!(matches!(
        quiet(with_empty, &spec(ModelKind::Multitask, true)),
        Err(GpError::EmptyTask { task }) if task == "empty"
    ));
    let mut s = spec(ModelKind::Multitask, true);
    s.task_similarity = TaskSimilarity::FixedFeatures {
        features: vec![vec![0.0]; 2],
    };
    assert!(matches!(
        quiet(d.clone(), &s),
        Err(GpError::DimensionMismatch { .. })
    ));
    let mut s = spec(ModelKind::Multitask, true);
    s.options.restarts = 0;
    assert!(matches!(quiet(d, &s), Err(GpError::InvalidSpec { .. })));
}

/// A fit reuses one workspace for all its evaluations: whatever an earlier evaluation (another
/// `θ`, another objective, another size) left in it, an evaluation equals a fresh one bit for bit.
#[test]
fn evaluations_in_a_reused_workspace_equal_fresh_ones() {
    use mtgp_gp::spec::Objective;
    use mtgp_gp::testkit::Layout;
    use mtgp_gp::testkit::objective::{Workspace, evaluate, evaluate_in};
    let mut workspace = Workspace::default();
    for (rows, objective) in [
        (9, Objective::CrossValidation { folds: 3 }),
        (12, Objective::MarginalLikelihood),
        (12, Objective::CrossValidation { folds: 4 }),
        (7, Objective::MarginalLikelihood),
    ] {
        let d = data(3, rows, 2, 4);
        let s = ModelSpec {
            objective,
            ..spec(ModelKind::Multitask, false)
        };
        let layout = Layout::new(&s, &d).unwrap();
        let theta = layout.to_theta(&layout.default_hyperparameters()).unwrap();
        for shift in [0.0, 0.3, -0.2] {
            let t: Vec<f64> = theta.iter().map(|v| v + shift).collect();
            let reused = evaluate_in(&mut workspace, &s, &layout, &d, None, &t, true).unwrap();
            let fresh = evaluate(&s, &layout, &d, None, &t, true).unwrap();
            assert_eq!(reused, fresh, "{rows} {objective:?} {shift}");
        }
    }
}

#[test]
fn a_polished_optimum_is_the_one_a_full_optimization_from_its_start_reaches() {
    // 450 rows: every start is screened on a subset of about 400, the best two polished on all.
    let d = data(3, 150, 1, 21);
    let mut s = spec(ModelKind::Multitask, true);
    s.options.restarts = 4;
    s.options.max_iterations = 200;
    let f = quiet(d.clone(), &s).unwrap();
    let polished: Vec<_> = f
        .report
        .restarts
        .iter()
        .filter(|r| r.phase == "polished")
        .collect();
    assert_eq!(polished.len(), 2, "{:?}", f.report.restarts);
    for r in &polished {
        let screening = r.screening.as_ref().unwrap();
        assert!(
            screening.rows < d.len() && screening.rows >= 390,
            "{screening:?}"
        );
        assert!(r.converged, "{r:?}");
        // A single start is optimized on all rows directly, from the start as given.
        let mut direct = s.clone();
        direct.options.restarts = 1;
        direct.options.initial = Some(ModelHyperparameters::Shared(r.start.clone()));
        let g = quiet(d.clone(), &direct).unwrap();
        assert_eq!(g.report.restarts[0].phase, "optimized");
        assert!(g.report.restarts[0].screening.is_none());
        let (a, b) = (
            r.final_objective.unwrap(),
            g.report.restarts[0].final_objective.unwrap(),
        );
        assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{a} vs {b}");
    }
    // Screened starts that were not polished have no objective on all rows to report.
    for r in f.report.restarts.iter().filter(|r| r.phase == "screened") {
        assert_eq!(r.final_objective, None, "{r:?}");
        assert!(r.screening.as_ref().unwrap().objective.is_some(), "{r:?}");
    }
}
