//! The marginal likelihood on a grid's structure against the dense path: value and gradient to
//! 1e-8 relative for every task similarity, data kernel and noise model, with a full grid, a
//! partial task, rows off the grid and a repeated row; its gradient against finite differences;
//! which path the edge cases take; and structured posteriors (predictions, adaptation,
//! conditioning, rebuilding) against dense ones.

use mtgp_gp::testkit::gradients::{assert_gradient, finite_differences, test_theta};
use mtgp_gp::testkit::objective::{Evaluation, Structure, Workspace, evaluate_in};
use mtgp_gp::testkit::synthetic::{
    KERNELS, NOISES, battery_spec, factorial_problem, grid_problem, similarities,
};
use mtgp_gp::testkit::{Layout, posterior_with_structure, quiet_fit};
use mtgp_gp::{
    AdaptOptions, FittedModel, ModelSpec, NewTask, NoiseModel, Objective, Parallelism, Posterior,
    PredictOptions, Prediction, TrainingData,
};

/// Evaluates on the structured path (asserting it was taken) and on the dense one.
fn both(spec: &ModelSpec, data: &TrainingData, theta: &[f64]) -> (Evaluation, Evaluation) {
    let layout = Layout::new(spec, data).unwrap();
    let mut structured =
        Workspace::new(Parallelism::SEQUENTIAL).with_structure(Structure::WheneverFound);
    let s = evaluate_in(&mut structured, spec, &layout, data, None, theta, true).unwrap();
    assert_eq!(structured.paths().kronecker, 1, "the structured path ran");
    let mut dense = Workspace::new(Parallelism::SEQUENTIAL).with_structure(Structure::Never);
    let d = evaluate_in(&mut dense, spec, &layout, data, None, theta, true).unwrap();
    assert_eq!(dense.paths().dense, 1);
    (s, d)
}

fn assert_equal(label: &str, s: &Evaluation, d: &Evaluation) {
    assert_eq!(
        d.jitter, 0.0,
        "{label}: the dense reference needed no jitter"
    );
    let rel = (s.value - d.value).abs() / d.value.abs().max(1.0);
    assert!(
        rel < 1e-8,
        "{label}: value {} vs {} ({rel:e})",
        s.value,
        d.value
    );
    let scale = d.gradient.iter().fold(1e-3_f64, |m, g| m.max(g.abs()));
    for (j, (a, b)) in s.gradient.iter().zip(&d.gradient).enumerate() {
        let rel = (a - b).abs() / scale;
        assert!(rel < 1e-8, "{label}: ∂{j} {a} vs {b} ({rel:e})");
    }
}

#[test]
fn every_kernel_and_noise_equals_the_dense_path_on_grids_with_rows_off_them() {
    // A full grid; a partial last task with two rows of task 0 off the grid and one repeat.
    // Factorial grids (3 × 3 levels) too: under `se` and `se_ard` their eigenbasis is a product.
    let cases = [
        ("full", grid_problem((4, 9, 2), 0, 0, 3)),
        ("partial_and_off", grid_problem((4, 9, 2), 2, 3, 4)),
        ("factorial", factorial_problem((4, 3, 2), 0, 0, 5)),
        (
            "factorial_partial_and_off",
            factorial_problem((4, 3, 2), 2, 3, 6),
        ),
    ];
    for (case, data) in &cases {
        for kernel in KERNELS {
            for noise in NOISES {
                for (name, kind, similarity) in similarities(4) {
                    let spec = battery_spec(
                        kind,
                        kernel,
                        similarity,
                        noise,
                        Objective::MarginalLikelihood,
                    );
                    let layout = Layout::new(&spec, data).unwrap();
                    let theta = test_theta(&layout, 11);
                    let (s, d) = both(&spec, data, &theta);
                    assert_equal(&format!("{case}/{kernel:?}/{noise:?}/{name}"), &s, &d);
                }
            }
        }
    }
}

#[test]
fn the_structured_gradient_matches_finite_differences() {
    let data = grid_problem((3, 8, 2), 2, 2, 9);
    for (name, kind, similarity) in similarities(3).into_iter().take(2) {
        let spec = battery_spec(
            kind,
            mtgp_gp::DataKernel::SeArd,
            similarity,
            NoiseModel::PerTask,
            Objective::MarginalLikelihood,
        );
        let layout = Layout::new(&spec, &data).unwrap();
        let theta = test_theta(&layout, 2);
        let mut w =
            Workspace::new(Parallelism::SEQUENTIAL).with_structure(Structure::WheneverFound);
        let e = evaluate_in(&mut w, &spec, &layout, &data, None, &theta, true).unwrap();
        assert_eq!(w.paths().kronecker, 1);
        let numeric =
            finite_differences(&spec, &layout, &data, None, &theta, Parallelism::SEQUENTIAL);
        assert_gradient(name, &layout.names(), &e.gradient, &numeric, 1e-5);
    }
}

/// Grid vectors in the path tests (six tasks): enough for the structure to pay.
const GRID: usize = 20;

#[test]
fn edge_cases_take_the_path_they_should() {
    let spec = battery_spec(
        mtgp_gp::ModelKind::Multitask,
        mtgp_gp::DataKernel::SeArd,
        mtgp_gp::TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::MarginalLikelihood,
    );
    let path = |data: &TrainingData| {
        let layout = Layout::new(&spec, data).unwrap();
        let theta = test_theta(&layout, 1);
        let mut w = Workspace::new(Parallelism::SEQUENTIAL);
        evaluate_in(&mut w, &spec, &layout, data, None, &theta, true).unwrap();
        let p = w.paths();
        assert_eq!(p.kronecker + p.dense, 1);
        if p.kronecker == 1 {
            "kronecker"
        } else {
            "dense"
        }
    };
    // A grid large enough to pay.
    assert_eq!(path(&grid_problem((6, GRID, 2), 0, 0, 1)), "kronecker");
    // A task missing some grid points, and repeated rows: still the grid, exactly (above).
    assert_eq!(path(&grid_problem((6, GRID, 2), 1, 4, 1)), "kronecker");
    // Near-identical (not bit-identical) inputs: each task's a rounding step above the one
    // before; nothing is shared, so dense.
    let d = grid_problem((6, GRID, 2), 0, 0, 1);
    let nudged: Vec<f64> = d
        .inputs()
        .iter()
        .enumerate()
        .map(|(i, x)| (0..i / (2 * GRID)).fold(*x, |v, _| v.next_up()))
        .collect();
    let near = TrainingData::new(
        nudged,
        2,
        d.tasks().to_vec(),
        d.outputs().to_vec(),
        d.task_names().to_vec(),
        d.task_attributes().to_vec(),
    )
    .unwrap();
    assert_eq!(path(&near), "dense");
    // One task: nothing shared across tasks, dense.
    let one = grid_problem((1, GRID, 2), 0, 0, 1);
    let single = battery_spec(
        mtgp_gp::ModelKind::Pooled,
        mtgp_gp::DataKernel::SeArd,
        mtgp_gp::TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::MarginalLikelihood,
    );
    let layout = Layout::new(&single, &one).unwrap();
    let mut w = Workspace::new(Parallelism::SEQUENTIAL);
    let theta = test_theta(&layout, 1);
    evaluate_in(&mut w, &single, &layout, &one, None, &theta, false).unwrap();
    assert_eq!(w.paths().dense, 1);
    // A grid of one point (three tasks at one vector) is no grid.
    let point = grid_problem((6, 1, 2), 0, 0, 1);
    assert_eq!(path(&point), "dense");
    // Cross-validation takes the dense path on a grid.
    let mut cv = spec.clone();
    cv.objective = Objective::CrossValidation { folds: 3 };
    let g = grid_problem((6, GRID, 2), 0, 0, 1);
    let layout = Layout::new(&cv, &g).unwrap();
    let mut w = Workspace::new(Parallelism::SEQUENTIAL);
    let theta = test_theta(&layout, 1);
    evaluate_in(&mut w, &cv, &layout, &g, None, &theta, true).unwrap();
    assert_eq!(w.paths().dense, 1);
}

/// A model of `data` at hyperparameters a short fit found (so that they are not the defaults).
fn model(
    data: &TrainingData,
    kind: mtgp_gp::ModelKind,
    similarity: mtgp_gp::TaskSimilarity,
    noise: NoiseModel,
) -> FittedModel {
    let mut spec = battery_spec(
        kind,
        mtgp_gp::DataKernel::SeArd,
        similarity,
        noise,
        Objective::MarginalLikelihood,
    );
    spec.options.restarts = 1;
    spec.options.max_iterations = 8;
    quiet_fit(data.clone(), &spec).unwrap().model
}

/// Predictions of every task at a few points from a posterior: with the full covariance, then
/// without it (a structured posterior predicts those in the grid's structure, the others through
/// `F⁻¹` of every row).
fn predictions(post: &Posterior, dim: usize) -> Vec<Prediction> {
    let x: Vec<f64> = (0..5 * dim)
        .map(|i| 0.4 * (i as f64 * 0.7).sin() + 1.0)
        .collect();
    let full = PredictOptions {
        full_covariance: true,
        ..PredictOptions::default()
    };
    let names = post.model().data().task_names();
    [full, PredictOptions::default()]
        .into_iter()
        .flat_map(|options| {
            names
                .iter()
                .map(|name| post.predict(post.task(name).unwrap(), &x, options).unwrap())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A drawn grid and a factorial one, each with rows off it (2-D inputs).
fn grids_with_rows_off() -> [(&'static str, TrainingData); 2] {
    [
        ("drawn_partial_off", grid_problem((4, 9, 2), 2, 3, 4)),
        (
            "factorial_partial_off",
            factorial_problem((4, 3, 2), 2, 3, 6),
        ),
    ]
}

/// Every task's prediction at each of [`predictions`]' points alone (the one-point path).
fn one_point_predictions(post: &Posterior, dim: usize) -> Vec<Prediction> {
    let x: Vec<f64> = (0..5 * dim)
        .map(|i| 0.4 * (i as f64 * 0.7).sin() + 1.0)
        .collect();
    let names = post.model().data().task_names();
    names
        .iter()
        .flat_map(|name| {
            let task = post.task(name).unwrap();
            x.chunks(dim)
                .map(|point| {
                    post.predict(task, point, PredictOptions::default())
                        .unwrap()
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

fn assert_same_predictions(label: &str, a: &[Prediction], b: &[Prediction]) {
    for (p, q) in a.iter().zip(b) {
        let scale = |v: &[f64]| v.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
        assert_eq!(p.covariance.is_some(), q.covariance.is_some(), "{label}");
        let covariances = p.covariance.as_ref().zip(q.covariance.as_ref());
        for (u, v) in [
            (&p.mean[..], &q.mean[..]),
            (&p.latent_variance, &q.latent_variance),
            (&p.noisy_variance, &q.noisy_variance),
        ]
        .into_iter()
        .chain(covariances.map(|(a, b)| (&a[..], &b[..])))
        {
            let s = scale(v);
            for (x, y) in u.iter().zip(v.iter()) {
                assert!((x - y).abs() < 1e-8 * s, "{label}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn a_points_cost_is_the_grids_square_and_the_rows_off_it_against_every_row() {
    // 4 tasks on 9 shared vectors; then 3 rows off the grid (2 drawn, 1 repeating a vector).
    for (extra, off) in [(0, 0), (2, 3)] {
        let data = grid_problem((4, 9, 2), extra, 0, 5);
        let n = data.len();
        assert_eq!(n, 36 + off);
        let m = model(
            &data,
            mtgp_gp::ModelKind::Multitask,
            mtgp_gp::TaskSimilarity::Features { dim: 2 },
            NoiseModel::Shared,
        );
        let structured = posterior_with_structure(&m, Structure::WheneverFound).unwrap();
        let dense = posterior_with_structure(&m, Structure::Never).unwrap();
        assert_eq!(structured.structured(), vec![true]);
        // The kernel values (2 inputs + 20 each): the grid's 9 and the rows off it, or all n;
        // the task's terms on the grid, 4² + 3 · 9 · 4.
        assert_eq!(
            structured.point_cost(),
            81 + off * n + (9 + off) * 22 + 16 + 108
        );
        assert_eq!(dense.point_cost(), n * n / 2 + n * 22);
        assert!(structured.point_cost() < dense.point_cost());
    }
}

#[test]
fn structured_posteriors_predict_adapt_and_condition_as_the_dense_ones() {
    let cases = grids_with_rows_off();
    let similarities = [
        (
            mtgp_gp::ModelKind::Multitask,
            mtgp_gp::TaskSimilarity::Features { dim: 2 },
        ),
        (
            mtgp_gp::ModelKind::Pooled,
            mtgp_gp::TaskSimilarity::Features { dim: 2 },
        ),
    ];
    for (case, data) in &cases {
        for noise in NOISES {
            for (kind, similarity) in similarities.clone() {
                let label = format!("{case}/{noise:?}/{kind:?}");
                let m = model(data, kind, similarity, noise);
                let structured = posterior_with_structure(&m, Structure::WheneverFound).unwrap();
                let dense = posterior_with_structure(&m, Structure::Never).unwrap();
                assert_eq!(structured.structured(), vec![true], "{label}");
                assert_eq!(dense.structured(), vec![false], "{label}");
                let (a, b) = (
                    structured.log_marginal_likelihood(),
                    dense.log_marginal_likelihood(),
                );
                assert!((a - b).abs() < 1e-8 * b.abs(), "{label}: {a} vs {b}");
                assert_same_predictions(
                    &label,
                    &predictions(&structured, 2),
                    &predictions(&dense, 2),
                );
                assert_same_predictions(
                    &label,
                    &one_point_predictions(&structured, 2),
                    &one_point_predictions(&dense, 2),
                );
                // On one structured posterior, the grid's path without the covariance and the
                // solve of every row with it agree.
                let both = predictions(&structured, 2);
                let (full, plain) = both.split_at(both.len() / 2);
                let strip = |p: &Prediction| Prediction {
                    covariance: None,
                    ..p.clone()
                };
                assert_same_predictions(&label, &full.iter().map(strip).collect::<Vec<_>>(), plain);

                // A new task from three rows, then more rows of it: both chains agree, and the
                // child's description rebuilds (in the structure) to the same predictions.
                let task = NewTask {
                    name: "new".into(),
                    attributes: vec![150.0],
                    inputs: vec![0.3, 1.1, 1.2, 0.4, 1.9, 1.5],
                    outputs: vec![0.4, 0.9, 1.2],
                };
                let options = AdaptOptions {
                    restarts: 2,
                    max_iterations: 20,
                    ..AdaptOptions::default()
                };
                let s_child = structured.adapt(task.clone(), options).unwrap();
                let d_child = dense.adapt(task, options).unwrap();
                assert!(
                    (s_child.report.objective - d_child.report.objective).abs() < 1e-8,
                    "{label}"
                );
                let (sc, dc) = (&s_child.posterior, &d_child.posterior);
                assert_eq!(sc.structured(), vec![true]);
                assert_same_predictions(&label, &predictions(sc, 2), &predictions(dc, 2));
                assert_same_predictions(
                    &label,
                    &one_point_predictions(sc, 2),
                    &one_point_predictions(dc, 2),
                );
                let new = sc.task("new").unwrap();
                let more = sc
                    .condition(new, &[0.8, 0.8, 1.5, 1.7], &[0.7, 1.3])
                    .unwrap();
                let more_dense = dc
                    .condition(dc.task("new").unwrap(), &[0.8, 0.8, 1.5, 1.7], &[0.7, 1.3])
                    .unwrap();
                assert_same_predictions(
                    &label,
                    &predictions(&more.posterior, 2),
                    &predictions(&more_dense.posterior, 2),
                );
                let rebuilt =
                    posterior_with_structure(&more.model, Structure::WheneverFound).unwrap();
                assert_eq!(rebuilt.structured(), vec![true], "{label}");
                assert_same_predictions(
                    &label,
                    &predictions(&rebuilt, 2),
                    &predictions(&more.posterior, 2),
                );
            }
        }
    }
}

/// A task without rows, predicted from its attributes, reads the grid's structure with terms made
/// for it on the call; the same as the dense path, one point at a time or several, and the terms
/// kept for the known tasks do not change the model's memory count.
#[test]
fn unseen_tasks_predict_on_the_structure_as_on_the_dense_path() {
    let cases = grids_with_rows_off();
    let x: Vec<f64> = (0..10)
        .map(|i| 0.4 * (i as f64 * 0.7).sin() + 1.0)
        .collect();
    for (case, data) in &cases {
        let m = model(
            data,
            mtgp_gp::ModelKind::Multitask,
            mtgp_gp::TaskSimilarity::Descriptors { extra_features: 1 },
            NoiseModel::Shared,
        );
        let structured = posterior_with_structure(&m, Structure::WheneverFound).unwrap();
        let dense = posterior_with_structure(&m, Structure::Never).unwrap();
        assert_eq!(structured.structured(), vec![true], "{case}");
        let unseen = |post: &Posterior| {
            let mut all = vec![
                post.predict_attributes(&[150.0], &x, PredictOptions::default())
                    .unwrap(),
            ];
            all.extend(x.chunks(2).map(|point| {
                post.predict_attributes(&[150.0], point, PredictOptions::default())
                    .unwrap()
            }));
            all
        };
        let bytes = structured.memory_bytes();
        assert_same_predictions(case, &unseen(&structured), &unseen(&dense));
        assert_same_predictions(
            case,
            &one_point_predictions(&structured, 2),
            &one_point_predictions(&dense, 2),
        );
        structured.prepare();
        assert_eq!(structured.memory_bytes(), bytes, "{case}");
    }
}

/// On a factor that is the grid's alone (every task on every vector, no row off it), up to four
/// points take the per-point path (`predict_few_on_grid`): the same as those points within a
/// batch of five (the matrix path), and as the dense path, on a drawn grid and a factorial one
/// (whose projection comes from the inputs' factors under `se_ard`), under both kernels.
#[test]
fn few_points_on_a_grid_alone_predict_as_a_batch_and_as_the_dense_path() {
    let cases = [
        ("drawn_full", grid_problem((3, 9, 2), 0, 0, 5)),
        ("factorial_full", factorial_problem((3, 3, 2), 0, 0, 7)),
    ];
    let x: Vec<f64> = (0..10)
        .map(|i| 0.4 * (i as f64 * 0.7).sin() + 1.0)
        .collect();
    for (case, data) in &cases {
        for kernel in [mtgp_gp::DataKernel::SeArd, mtgp_gp::DataKernel::Matern52] {
            let label = format!("{case}/{kernel:?}");
            let mut spec = battery_spec(
                mtgp_gp::ModelKind::Multitask,
                kernel,
                mtgp_gp::TaskSimilarity::Features { dim: 2 },
                NoiseModel::PerTask,
                Objective::MarginalLikelihood,
            );
            spec.options.restarts = 1;
            spec.options.max_iterations = 8;
            let m = quiet_fit(data.clone(), &spec).unwrap().model;
            let structured = posterior_with_structure(&m, Structure::WheneverFound).unwrap();
            let dense = posterior_with_structure(&m, Structure::Never).unwrap();
            assert_eq!(structured.structured(), vec![true], "{label}");
            let options = PredictOptions::default();
            for name in m.data().task_names() {
                let (s_task, d_task) = (structured.task(name).unwrap(), dense.task(name).unwrap());
                let batch = structured.predict(s_task, &x, options).unwrap();
                let dense_batch = dense.predict(d_task, &x, options).unwrap();
                assert_same_predictions(&label, std::slice::from_ref(&batch), &[dense_batch]);
                // One point at a time, then the first four together: each against the batch.
                let mut pieces: Vec<(usize, Prediction)> = x
                    .chunks(2)
                    .enumerate()
                    .map(|(j, p)| (j, structured.predict(s_task, p, options).unwrap()))
                    .collect();
                let four = structured.predict(s_task, &x[..8], options).unwrap();
                pieces.extend((0..4).map(|j| {
                    let pick = |v: &[f64]| vec![v[j]];
                    (
                        j,
                        Prediction {
                            mean: pick(&four.mean),
                            latent_variance: pick(&four.latent_variance),
                            noisy_variance: pick(&four.noisy_variance),
                            covariance: None,
                        },
                    )
                }));
                for (j, piece) in pieces {
                    for (u, v) in [
                        (piece.mean[0], batch.mean[j]),
                        (piece.latent_variance[0], batch.latent_variance[j]),
                        (piece.noisy_variance[0], batch.noisy_variance[j]),
                    ] {
                        assert!(
                            (u - v).abs() <= 1e-12 * v.abs().max(1e-300),
                            "{label}/{name} point {j}: {u} vs {v}"
                        );
                    }
                }
            }
        }
    }
}
