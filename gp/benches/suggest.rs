//! `suggest` at the size the README quotes: 5 of 1,000 candidates for a task of the six outputs of
//! a model on `big`'s grid (6 tasks × 216 vectors, n = 1296 per output), for a known task on the
//! grid and for a new task adapted from 8 rows (the grid bordered by them). The six candidate
//! posteriors are made three per thread on two threads, as the service makes them, then the
//! greedy picks run on one; the dense path of the same posteriors beside it.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mtgp_gp::testkit::objective::Structure;
use mtgp_gp::testkit::posterior_with_structure;
use mtgp_gp::testkit::synthetic::{bench_hyperparameters, bench_spec as spec, factorial_problem};
use mtgp_gp::{
    AdaptOptions, CandidatePosterior, FittedModel, ModelHyperparameters, NewTask, Objective,
    Parallelism, Posterior, SuggestTask, TaskId, suggest,
};

/// Six outputs' candidate posteriors, three per thread on two threads.
fn candidate_posteriors(posts: &[Posterior], task: TaskId, x: &[f64]) -> Vec<CandidatePosterior> {
    let make = |part: &[Posterior]| -> Vec<CandidatePosterior> {
        part.iter()
            .map(|p| {
                p.candidate_posterior(SuggestTask::Known(task), x, Parallelism::SEQUENTIAL)
                    .unwrap()
            })
            .collect()
    };
    let (first, second) = posts.split_at(posts.len() / 2);
    let (mut a, b) = std::thread::scope(|scope| {
        let other = scope.spawn(|| make(first));
        let mine = make(second);
        (other.join().unwrap(), mine)
    });
    a.extend(b);
    a
}

fn bench(c: &mut Criterion) {
    let data = factorial_problem((6, 6, 3), 0, 0, 11);
    let model = FittedModel::new(
        spec(Objective::MarginalLikelihood),
        data,
        ModelHyperparameters::Shared(bench_hyperparameters(6, 3)),
    )
    .unwrap();
    let structured = posterior_with_structure(&model, Structure::WheneverFound).unwrap();
    let dense = posterior_with_structure(&model, Structure::Never).unwrap();
    let new = NewTask {
        name: "new".into(),
        attributes: vec![],
        inputs: (0..24).map(|i| (i as f64 * 0.37) % 2.0).collect(),
        outputs: (0..8).map(|i| (i as f64 * 0.5).sin()).collect(),
    };
    let adapt = AdaptOptions {
        restarts: 2,
        max_iterations: 30,
        ..AdaptOptions::default()
    };
    let child = structured.adapt(new, adapt).unwrap().posterior;
    let x: Vec<f64> = (0..3000).map(|i| 1.0 + (i as f64 * 0.613).sin()).collect();

    {
        let h = bench_hyperparameters(6, 3);
        let s = spec(Objective::MarginalLikelihood);
        c.bench_function("pieces/data_cross_1000", |b| {
            b.iter(|| black_box(mtgp_gp::testkit::covariance::data_cross(&s, &h, &x, &x, 3)))
        });
        let t = structured
            .task(&structured.model().data().task_names()[0])
            .unwrap();
        c.bench_function("pieces/one_candidate_posterior", |b| {
            b.iter(|| {
                black_box(
                    structured
                        .candidate_posterior(SuggestTask::Known(t), &x, Parallelism::SEQUENTIAL)
                        .unwrap(),
                )
            })
        });
        let six: Vec<Posterior> = (0..6).map(|_| structured.clone()).collect();
        c.bench_function("pieces/six_posteriors_two_threads", |b| {
            b.iter(|| black_box(candidate_posteriors(&six, t, &x)))
        });
        let made = candidate_posteriors(&six, t, &x);
        c.bench_function("pieces/greedy_six_outputs", |b| {
            b.iter(|| {
                black_box(
                    suggest(
                        made.clone(),
                        5,
                        mtgp_gp::Criterion::IntegratedVariance,
                        Parallelism::rayon(2, 0),
                    )
                    .unwrap(),
                )
            })
        });
        let one = structured
            .candidate_posterior(SuggestTask::Known(t), &x, Parallelism::SEQUENTIAL)
            .unwrap();
        c.bench_function("pieces/greedy_one_output", |b| {
            b.iter(|| {
                black_box(
                    suggest(
                        vec![one.clone()],
                        5,
                        mtgp_gp::Criterion::IntegratedVariance,
                        Parallelism::SEQUENTIAL,
                    )
                    .unwrap(),
                )
            })
        });
    }
    let mut group = c.benchmark_group("suggest");
    group.sample_size(20);
    group.measurement_time(std::time::Duration::from_secs(8));
    for (label, post) in [
        ("grid_known", &structured),
        ("grid_new_8_rows", &child),
        ("dense_known", &dense),
    ] {
        let task = if label == "grid_new_8_rows" {
            post.task("new").unwrap()
        } else {
            post.task(&post.model().data().task_names()[0]).unwrap()
        };
        let outputs: Vec<Posterior> = (0..6).map(|_| post.clone()).collect();
        group.bench_function(format!("5_of_1000_six_outputs_{label}"), |b| {
            b.iter(|| {
                let c = candidate_posteriors(&outputs, task, &x);
                black_box(
                    suggest(
                        c,
                        5,
                        mtgp_gp::Criterion::IntegratedVariance,
                        Parallelism::rayon(2, 0),
                    )
                    .unwrap(),
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
