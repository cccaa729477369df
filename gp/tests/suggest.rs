//! Suggestions: the candidates' posterior on a grid's structure against the dense path and against
//! a prediction's full covariance; every pick's standing against conditioning the model on the
//! picks (with made-up outputs: the variances do not depend on them); the greedy pick against
//! trying every candidate; several outputs; bad input.

use mtgp_gp::testkit::objective::Structure;
use mtgp_gp::testkit::synthetic::{
    NOISES, battery_spec, data, factorial_problem, grid_problem, hyper, model_spec,
};
use mtgp_gp::testkit::{posterior_with_structure, quiet_fit, task_id};
use mtgp_gp::{
    AdaptOptions, CandidatePosterior, Criterion, FittedModel, GpError, ModelHyperparameters,
    ModelKind, NewTask, NoiseModel, Objective, Parallelism, Posterior, PredictOptions, SuggestTask,
    TaskId, TaskSimilarity, TrainingData, suggest,
};

/// `count` candidates in `dim` inputs on [0, 2].
fn candidates(count: usize, dim: usize) -> Vec<f64> {
    (0..count * dim)
        .map(|i| 1.0 + (i as f64 * 0.613).sin() * 0.95)
        .collect()
}

fn fitted(data: &TrainingData, kind: ModelKind, noise: NoiseModel) -> FittedModel {
    let mut spec = battery_spec(
        kind,
        mtgp_gp::DataKernel::SeArd,
        TaskSimilarity::Features { dim: 2 },
        noise,
        Objective::MarginalLikelihood,
    );
    spec.options.restarts = 1;
    spec.options.max_iterations = 8;
    quiet_fit(data.clone(), &spec).unwrap().model
}

fn known(post: &Posterior, task: TaskId, x: &[f64]) -> CandidatePosterior {
    post.candidate_posterior(SuggestTask::Known(task), x, Parallelism::SEQUENTIAL)
        .unwrap()
}

/// The largest entry difference, relative to the largest entry of `b`.
fn relative_difference(a: &faer::Mat<f64>, b: &faer::Mat<f64>) -> f64 {
    let (mut diff, mut scale) = (0.0_f64, 0.0_f64);
    for j in 0..b.ncols() {
        for i in 0..b.nrows() {
            diff = diff.max((a[(i, j)] - b[(i, j)]).abs());
            scale = scale.max(b[(i, j)].abs());
        }
    }
    diff / scale
}

/// The full latent covariance of a prediction, in normalized units.
fn predicted(post: &Posterior, task: TaskId, x: &[f64], scale: f64) -> faer::Mat<f64> {
    let options = PredictOptions {
        full_covariance: true,
        ..PredictOptions::default()
    };
    let p = post.predict(task, x, options).unwrap();
    let cov = p.covariance.unwrap();
    let n = p.mean.len();
    faer::Mat::from_fn(n, n, |i, j| cov[i * n + j] / scale)
}

#[test]
fn on_a_grid_the_candidates_posterior_equals_the_dense_path_and_a_full_prediction() {
    let cases = [
        ("drawn_partial_off", grid_problem((4, 9, 2), 2, 3, 4)),
        ("factorial_full", factorial_problem((3, 3, 2), 0, 0, 5)),
        (
            "factorial_partial_off",
            factorial_problem((4, 3, 2), 2, 3, 6),
        ),
    ];
    let x = candidates(40, 2);
    for (case, data) in &cases {
        for noise in NOISES {
            for kind in [ModelKind::Multitask, ModelKind::Pooled] {
                let label = format!("{case}/{noise:?}/{kind:?}");
                let m = fitted(data, kind, noise);
                let structured = posterior_with_structure(&m, Structure::WheneverFound).unwrap();
                let dense = posterior_with_structure(&m, Structure::Never).unwrap();
                assert_eq!(structured.structured(), vec![true], "{label}");
                for index in 0..data.task_count() {
                    let t = task_id(&structured, index);
                    let s = known(&structured, t, &x);
                    let d = known(&dense, t, &x);
                    let r = relative_difference(&s.covariance(), &d.covariance());
                    assert!(r < 1e-8, "{label} task {index}: {r}");
                    assert!((s.noise() - d.noise()).abs() < 1e-12 * d.noise());
                    let full = predicted(&dense, t, &x, d.scale());
                    let r = relative_difference(&d.covariance(), &full);
                    assert!(r < 1e-8, "{label} task {index} against predict: {r}");
                }

                // A child (the grid bordered by a new task's rows) and its child (bordered again).
                let task = NewTask {
                    name: "new".into(),
                    attributes: vec![150.0],
                    inputs: vec![0.3, 1.1, 1.2, 0.4, 1.9, 1.5],
                    outputs: vec![0.4, 0.9, 1.2],
                };
                let options = AdaptOptions {
                    restarts: 1,
                    max_iterations: 10,
                    ..AdaptOptions::default()
                };
                let s_child = structured.adapt(task.clone(), options).unwrap().posterior;
                let new = s_child.task("new").unwrap();
                let s_more = s_child
                    .condition(new, &[0.8, 0.8, 1.5, 1.7], &[0.7, 1.3])
                    .unwrap()
                    .posterior;
                for post in [&s_child, &s_more] {
                    assert_eq!(post.structured(), vec![true], "{label}");
                    let dense = posterior_with_structure(post.model(), Structure::Never).unwrap();
                    for t in [new, task_id(post, 0)] {
                        let s = known(post, t, &x);
                        let d = known(&dense, t, &x);
                        let r = relative_difference(&s.covariance(), &d.covariance());
                        assert!(r < 1e-8, "{label} child: {r}");
                    }
                }
            }
        }
    }
}

/// `post` conditioned on rows of `task` at the candidates `picks` (outputs made up).
fn conditioned(
    post: &Posterior,
    task: TaskId,
    x: &[f64],
    dim: usize,
    picks: &[usize],
) -> Posterior {
    if picks.is_empty() {
        return post.clone();
    }
    let inputs: Vec<f64> = picks
        .iter()
        .flat_map(|&j| x[j * dim..(j + 1) * dim].to_vec())
        .collect();
    let outputs: Vec<f64> = (0..picks.len()).map(|k| 0.3 * k as f64 - 0.1).collect();
    post.condition(task, &inputs, &outputs).unwrap().posterior
}

/// Mean and largest latent variance at the candidates, original units.
fn variances(post: &Posterior, task: TaskId, x: &[f64]) -> (f64, f64) {
    let p = post.predict(task, x, PredictOptions::default()).unwrap();
    let n = p.latent_variance.len() as f64;
    (
        p.latent_variance.iter().sum::<f64>() / n,
        p.latent_variance.iter().copied().fold(0.0, f64::max),
    )
}

fn close(a: f64, b: f64, label: &str) {
    assert!(
        (a - b).abs() <= 1e-8 * b.abs().max(1e-12),
        "{label}: {a} vs {b}"
    );
}

#[test]
fn every_pick_stands_where_conditioning_on_the_picks_puts_the_model() {
    for normalize in [true, false] {
        let d = data(3, 12, 2, 1);
        let model = FittedModel::new(
            model_spec(ModelKind::Multitask, normalize),
            d,
            ModelHyperparameters::Shared(hyper(3, 2)),
        )
        .unwrap();
        let post = model.posterior().unwrap();
        let x = candidates(25, 2);
        for criterion in [Criterion::IntegratedVariance, Criterion::MaxVariance] {
            let t = task_id(&post, 1);
            let s = suggest(
                vec![known(&post, t, &x)],
                6,
                criterion,
                Parallelism::SEQUENTIAL,
            )
            .unwrap();
            let label = format!("{normalize}/{criterion:?}");
            let mut picks = Vec::new();
            let mut steps = vec![&s.before];
            steps.extend(s.picks.iter().map(|p| &p.after));
            for (k, standing) in steps.into_iter().enumerate() {
                if k > 0 {
                    picks.push(s.picks[k - 1].candidate);
                }
                let (mean, max) = variances(&conditioned(&post, t, &x, 2, &picks), t, &x);
                close(standing.mean_variance[0], mean, &label);
                close(standing.max_variance[0], max, &label);
                let scale = model.normalization().variance_to_original(1.0);
                let expected = match criterion {
                    Criterion::IntegratedVariance => mean,
                    Criterion::MaxVariance => max,
                } / scale;
                close(standing.criterion, expected, &label);
            }
            let mut distinct = picks.clone();
            distinct.sort_unstable();
            distinct.dedup();
            assert_eq!(
                distinct.len(),
                picks.len(),
                "{label}: a candidate picked twice"
            );
        }
    }
}

#[test]
fn the_greedy_pick_is_the_best_of_every_candidate_tried_alone() {
    // Two outputs of different scales: the criterion sums their normalized variances.
    let (a, b) = (data(3, 10, 1, 3), data(3, 10, 1, 4));
    let b = TrainingData::new(
        b.inputs().to_vec(),
        1,
        b.tasks().to_vec(),
        b.outputs().iter().map(|y| 40.0 * y).collect(),
        b.task_names().to_vec(),
        b.task_attributes().to_vec(),
    )
    .unwrap();
    let posts: Vec<Posterior> = [a, b]
        .into_iter()
        .map(|d| {
            FittedModel::new(
                model_spec(ModelKind::Multitask, true),
                d,
                ModelHyperparameters::Shared(hyper(3, 1)),
            )
            .unwrap()
            .posterior()
            .unwrap()
        })
        .collect();
    let x = candidates(30, 1);
    let t = task_id(&posts[0], 2);
    for criterion in [Criterion::IntegratedVariance, Criterion::MaxVariance] {
        let outputs: Vec<CandidatePosterior> = posts.iter().map(|p| known(p, t, &x)).collect();
        let s = suggest(outputs.clone(), 4, criterion, Parallelism::SEQUENTIAL).unwrap();
        // Every step's pick against every untaken candidate tried after the picks before it.
        let mut before: Vec<usize> = Vec::new();
        for pick in &s.picks {
            let score = |j: usize| -> f64 {
                posts
                    .iter()
                    .map(|p| {
                        let scale = p.model().normalization().variance_to_original(1.0);
                        let mut with = before.clone();
                        match criterion {
                            // What measuring j leaves.
                            Criterion::IntegratedVariance => {
                                with.push(j);
                                variances(&conditioned(p, t, &x, 1, &with), t, &x).0 / scale
                            }
                            // Where the variance is now.
                            Criterion::MaxVariance => {
                                let now = conditioned(p, t, &x, 1, &with);
                                -now.predict(t, &x[j..j + 1], PredictOptions::default())
                                    .unwrap()
                                    .latent_variance[0]
                                    / scale
                            }
                        }
                    })
                    .sum()
            };
            let best = (0..30)
                .filter(|j| !before.contains(j))
                .min_by(|&i, &j| score(i).total_cmp(&score(j)))
                .unwrap();
            assert_eq!(pick.candidate, best, "{criterion:?}, pick {}", before.len());
            before.push(pick.candidate);
        }
        assert!(s.picks[0].after.criterion < s.before.criterion);
        // The outputs' products side by side on two threads: the same picks and standings.
        let threads = suggest(outputs, 4, criterion, Parallelism::rayon(2, 0)).unwrap();
        assert_eq!(threads, s, "{criterion:?}");
    }
}

#[test]
fn a_task_without_rows_is_suggested_for_from_its_attributes() {
    let d = data(3, 10, 1, 2);
    let mut spec = model_spec(ModelKind::Multitask, true);
    spec.task_similarity = TaskSimilarity::Descriptors { extra_features: 0 };
    let fit = quiet_fit(d, &spec);
    let Ok(fit) = fit else { panic!("{fit:?}") };
    let post = fit.model.posterior().unwrap();
    let x = candidates(20, 1);
    let c = post
        .candidate_posterior(SuggestTask::Unseen(&[35.0]), &x, Parallelism::SEQUENTIAL)
        .unwrap();
    let options = PredictOptions {
        full_covariance: true,
        ..PredictOptions::default()
    };
    let p = post.predict_attributes(&[35.0], &x, options).unwrap();
    let cov = p.covariance.unwrap();
    let full = faer::Mat::from_fn(20, 20, |i, j| cov[i * 20 + j] / c.scale());
    assert!(relative_difference(&c.covariance(), &full) < 1e-8);
    let s = suggest(
        vec![c],
        3,
        Criterion::IntegratedVariance,
        Parallelism::SEQUENTIAL,
    )
    .unwrap();
    assert_eq!(s.picks.len(), 3);
}

#[test]
fn bad_counts_and_mismatched_outputs_are_refused() {
    let d = data(2, 8, 1, 5);
    let post = FittedModel::new(
        model_spec(ModelKind::Multitask, true),
        d,
        ModelHyperparameters::Shared(hyper(2, 1)),
    )
    .unwrap()
    .posterior()
    .unwrap();
    let t = task_id(&post, 0);
    let field = |e: GpError| match e {
        GpError::InvalidSpec { field, .. } => field,
        other => panic!("{other:?}"),
    };
    let five = || known(&post, t, &candidates(5, 1));
    for count in [0, 6] {
        let e = suggest(
            vec![five()],
            count,
            Criterion::MaxVariance,
            Parallelism::SEQUENTIAL,
        )
        .unwrap_err();
        assert_eq!(field(e), "count");
    }
    assert_eq!(
        field(suggest(vec![], 1, Criterion::MaxVariance, Parallelism::SEQUENTIAL).unwrap_err()),
        "outputs"
    );
    let four = known(&post, t, &candidates(4, 1));
    let e = suggest(
        vec![five(), four],
        1,
        Criterion::MaxVariance,
        Parallelism::SEQUENTIAL,
    )
    .unwrap_err();
    assert_eq!(field(e), "outputs");
    assert!(
        post.candidate_posterior(
            SuggestTask::Unseen(&[1.0]),
            &candidates(3, 1),
            Parallelism::SEQUENTIAL
        )
        .is_err()
    );
}
