//! Model benchmarks: a full fit (10 restarts) at n = 306, adaptation with k = 2 and 8 new rows
//! against n_old = 1080, and prediction of 1 and 1,000 points at n = 1296 and 1 point at n = 306;
//! the same prediction and adaptation with the tasks on a full factorial grid (as the simulator's
//! `big`), whose posterior keeps the grid's structure (docs/design.md §1.10).
//!
//! `MTGP_BENCH_BIG_FIT=1` also times one full fit at n = 1296 (printed, not sampled). Everything
//! runs with the thread settings tuned for two cores; a single caller's few-point predictions
//! split with a helper thread.

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use mtgp_gp::testkit::synthetic::{
    Lcg, bench_data as synthetic, bench_hyperparameters, bench_spec as spec, factorial_problem,
    grid_problem,
};
use mtgp_gp::testkit::{helper_split, task_id, two_cores};
use mtgp_gp::{
    AdaptOptions, FittedModel, HelperThread, ModelHyperparameters, NewTask, Objective, Posterior,
    PredictOptions, TrainingData, fit,
};

/// A model at given hyperparameters, factored as a fit would.
fn posterior(data: TrainingData, tasks: usize) -> Posterior {
    let dim = data.dim();
    FittedModel::new(
        spec(Objective::MarginalLikelihood),
        data,
        ModelHyperparameters::Shared(bench_hyperparameters(tasks, dim)),
    )
    .unwrap()
    .posterior_with(two_cores())
    .unwrap()
}

/// A prediction at one point of task 0, which makes the kept `L⁻¹`.
fn warm_up(post: &Posterior, helper: &HelperThread) {
    let options = PredictOptions {
        split: helper_split(helper),
        ..PredictOptions::default()
    };
    post.predict(task_id(post, 0), &[1.0, 1.0, 1.0], options)
        .unwrap();
}

fn bench_fit(c: &mut Criterion) {
    let data = synthetic(6, 51, 1);
    let mut group = c.benchmark_group("fit_n306_10_restarts");
    group.sample_size(10);
    for (name, objective) in [
        ("marginal_likelihood", Objective::MarginalLikelihood),
        ("cross_validation", Objective::CrossValidation { folds: 4 }),
    ] {
        let s = spec(objective);
        group.bench_function(name, |b| {
            b.iter(|| {
                let cancel = AtomicBool::new(false);
                fit(data.clone(), &s, two_cores(), &mut |_| {}, &cancel).unwrap()
            })
        });
    }
    group.finish();
    if std::env::var_os("MTGP_BENCH_BIG_FIT").is_some() {
        let data = synthetic(6, 216, 3);
        let s = spec(Objective::MarginalLikelihood);
        let start = Instant::now();
        let f = fit(data, &s, two_cores(), &mut |_| {}, &AtomicBool::new(false)).unwrap();
        let iterations: usize = f.report.restarts.iter().map(|r| r.iterations).sum();
        println!(
            "fit_n1296_10_restarts (marginal_likelihood): {:.2} s, {iterations} iterations",
            start.elapsed().as_secs_f64()
        );
    }
}

fn bench_adapt(c: &mut Criterion) {
    let all = synthetic(6, 216, 3);
    let old: Vec<usize> = (0..all.len()).filter(|&i| all.tasks()[i] < 5).collect();
    let parent = TrainingData::new(
        old.iter().flat_map(|&i| all.input(i).to_vec()).collect(),
        3,
        old.iter().map(|&i| all.tasks()[i]).collect(),
        old.iter().map(|&i| all.outputs()[i]).collect(),
        all.task_names()[..5].to_vec(),
        vec![],
    )
    .unwrap();
    let posterior = posterior(parent, 5);
    let helper = HelperThread::start().unwrap();
    let mut group = c.benchmark_group("adapt_n_old1080");
    for k in [2, 8] {
        let rows: Vec<usize> = (0..all.len())
            .filter(|&i| all.tasks()[i] == 5)
            .take(k)
            .collect();
        let task = NewTask {
            name: "new".into(),
            attributes: vec![],
            inputs: rows.iter().flat_map(|&i| all.input(i).to_vec()).collect(),
            outputs: rows.iter().map(|&i| all.outputs()[i]).collect(),
        };
        group.bench_function(format!("k{k}"), |b| {
            b.iter(|| {
                posterior
                    .adapt(task.clone(), AdaptOptions::default())
                    .unwrap()
            })
        });
        // A parent that has predicted: the child also extends the parent's `L⁻¹`.
        let warm = posterior.clone();
        warm_up(&warm, &helper);
        group.bench_function(format!("k{k}_parent_inverse"), |b| {
            b.iter(|| warm.adapt(task.clone(), AdaptOptions::default()).unwrap())
        });
    }
    group.finish();
}

/// Six outputs of 6 × 216 rows (as a model of the big preset with all six cables as outputs)
/// adapted to a new task by 8 rows, the parents having predicted once (their `L⁻¹` exists): one
/// output after the other, and split over two threads as the service does.
fn bench_adapt_outputs(c: &mut Criterion) {
    let all = synthetic(6, 216, 3);
    let helper = HelperThread::start().unwrap();
    let outputs: Vec<_> = (0..6)
        .map(|o| {
            let y: Vec<f64> = all
                .outputs()
                .iter()
                .map(|y| y * (1.0 + 0.1 * o as f64))
                .collect();
            let data = TrainingData::new(
                all.inputs().to_vec(),
                3,
                all.tasks().to_vec(),
                y,
                all.task_names().to_vec(),
                vec![],
            )
            .unwrap();
            let post = posterior(data, 6);
            warm_up(&post, &helper);
            post
        })
        .collect();
    let mut rng = Lcg(11);
    let inputs: Vec<f64> = (0..24).map(|_| 3.0 * rng.unit()).collect();
    let task = |o: usize| NewTask {
        name: "new".into(),
        attributes: vec![],
        inputs: inputs.clone(),
        outputs: (0..8).map(|j| (inputs[3 * j] + o as f64).sin()).collect(),
    };
    let run = |range: std::ops::Range<usize>| {
        range
            .map(|o| outputs[o].adapt(task(o), AdaptOptions::default()).unwrap())
            .collect::<Vec<_>>()
    };
    let mut group = c.benchmark_group("adapt_6_outputs_n1296_k8");
    group.sample_size(10);
    group.bench_function("one_by_one", |b| b.iter(|| run(0..6)));
    group.bench_function("two_threads", |b| {
        b.iter(|| {
            std::thread::scope(|scope| {
                let other = scope.spawn(|| run(0..3));
                let mine = run(3..6);
                (other.join().unwrap(), mine)
            })
        })
    });
    group.finish();
}

fn bench_predict(c: &mut Criterion) {
    let big = posterior(synthetic(6, 216, 3), 6);
    let small = posterior(synthetic(6, 51, 1), 6);
    let one3 = [1.1, 0.4, 2.0];
    let many: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.37) % 3.0).collect();
    // One caller predicting alone: its few-point predictions split with a kept helper.
    let helper = HelperThread::start().unwrap();
    let opts = PredictOptions {
        split: helper_split(&helper),
        ..PredictOptions::default()
    };
    let (big_task, small_task) = (task_id(&big, 2), task_id(&small, 2));
    let mut group = c.benchmark_group("predict");
    group.bench_function("n1296_1_point", |b| {
        b.iter(|| big.predict(big_task, black_box(&one3), opts).unwrap())
    });
    group.bench_function("n1296_1000_points", |b| {
        b.iter(|| big.predict(big_task, black_box(&many), opts).unwrap())
    });
    // The floor: one triangular solve against the cached n = 1296 factor (a faer trsv).
    let l = big.factors()[0];
    let src = faer::Mat::<f64>::from_fn(l.nrows(), 1, |i, _| (i as f64).sin());
    let mut rhs = src.clone();
    group.bench_function("n1296_trsv_only", |b| {
        b.iter(|| {
            rhs.copy_from(&src);
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l,
                rhs.as_mut(),
                faer::Par::Seq,
            );
        })
    });
    // The 1,000-point solve alone, on one and on two threads.
    let src = faer::Mat::<f64>::from_fn(l.nrows(), 1000, |i, j| ((i + j) as f64).sin());
    let mut rhs = src.clone();
    for (name, par) in [("seq", faer::Par::Seq), ("rayon2", faer::Par::rayon(2))] {
        group.bench_function(format!("n1296_trsm_1000_{name}"), |b| {
            b.iter(|| {
                rhs.copy_from(&src);
                faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                    l,
                    rhs.as_mut(),
                    par,
                );
            })
        });
    }
    group.bench_function("n306_1_point", |b| {
        b.iter(|| small.predict(small_task, black_box(&[1.1]), opts).unwrap())
    });
    group.finish();
}

/// Prediction and adaptation when the model's rows are one full factorial grid (n = 1296).
fn bench_grid(c: &mut Criterion) {
    let grid = posterior(factorial_problem((6, 6, 3), 0, 0, 7), 6);
    assert_eq!(
        grid.structured(),
        vec![true],
        "the grid's posterior keeps its structure"
    );
    let one3 = [1.1, 0.4, 2.0];
    let many: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.37) % 2.0).collect();
    let task = task_id(&grid, 2);
    let opts = PredictOptions::default();
    let mut group = c.benchmark_group("grid_n1296");
    group.bench_function("factor", |b| {
        b.iter(|| black_box(grid.model().posterior_with(two_cores()).unwrap()))
    });
    group.bench_function("predict_1_point", |b| {
        b.iter(|| grid.predict(task, black_box(&one3), opts).unwrap())
    });
    group.bench_function("predict_1000_points", |b| {
        b.iter(|| grid.predict(task, black_box(&many), opts).unwrap())
    });
    for k in [2, 8] {
        let mut rng = Lcg(5);
        let inputs: Vec<f64> = (0..3 * k).map(|_| 2.0 * rng.unit()).collect();
        let new = NewTask {
            name: "new".into(),
            attributes: vec![150.0],
            inputs,
            outputs: (0..k).map(|i| (i as f64).sin()).collect(),
        };
        group.bench_function(format!("adapt_k{k}"), |b| {
            b.iter(|| grid.adapt(new.clone(), AdaptOptions::default()).unwrap())
        });
    }
    group.finish();

    // The load test's model (a) in shape: 6 tasks on one grid of 51 inputs in 1-D, whose
    // eigenbasis is dense (the vectors are drawn, not a factorial grid).
    let small = posterior(grid_problem((6, 51, 1), 0, 0, 7), 6);
    assert_eq!(small.structured(), vec![true], "the grid's structure pays");
    let small_task = task_id(&small, 2);
    let mut group = c.benchmark_group("grid_n306");
    group.bench_function("predict_1_point", |b| {
        b.iter(|| small.predict(small_task, black_box(&[1.1]), opts).unwrap())
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_predict,
    bench_grid,
    bench_adapt,
    bench_adapt_outputs,
    bench_fit
);
criterion_main!(benches);
