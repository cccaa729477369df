//! Objective + gradient for each objective and each task similarity, beside one faer Cholesky of
//! the same size, on two synthetic sets: 6 tasks × 51 rows in 1-D (n = 306) and 6 × 216 rows in
//! 3-D (n = 1296); then the same sizes with the tasks on one grid (docs/design.md §1.10), drawn or
//! full factorial (6 × 6 × 6 levels, as the simulator's `big`), the marginal likelihood on the
//! structured and the dense path, with and without rows off the grid.
//! The evaluations with the thread settings tuned for two cores.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};
use mtgp_gp::testkit::covariance::train_covariance;
use mtgp_gp::testkit::objective::{Structure, Workspace, evaluate_in};
use mtgp_gp::testkit::synthetic::{
    factorial_problem, grid_problem, objective_bench_data, similarities_with,
};
use mtgp_gp::testkit::{Layout, two_cores};
use mtgp_gp::{ModelKind, ModelSpec, Objective, TaskSimilarity, TrainingData};

/// The battery's task similarities under the names these benchmarks report them by, with the
/// frozen features of `fixed_features` for six tasks.
fn similarities() -> Vec<(&'static str, ModelKind, TaskSimilarity)> {
    let fixed = (0..6).map(|p| vec![0.3 * p as f64, 0.1]).collect();
    let all = similarities_with(fixed);
    [
        ("features", "features"),
        ("cholesky", "cholesky_full"),
        ("nearest_spd", "nearest_spd"),
        ("descriptors", "descriptors_extra"),
        ("fixed_features", "fixed_features"),
        ("pooled", "pooled"),
    ]
    .into_iter()
    .map(|(label, name)| {
        let (_, kind, similarity) = all
            .iter()
            .find(|(n, ..)| *n == name)
            .expect("a battery similarity");
        (label, *kind, similarity.clone())
    })
    .collect()
}

fn bench_set(c: &mut Criterion, label: &str, data: &TrainingData) {
    let n = data.len();
    let mut group = c.benchmark_group(format!("objective_{label}_n{n}"));
    group.sample_size(10);
    for objective in [
        Objective::MarginalLikelihood,
        Objective::CrossValidation { folds: 4 },
    ] {
        let tag = match objective {
            Objective::MarginalLikelihood => "mll",
            Objective::CrossValidation { .. } => "cv",
        };
        for (name, kind, similarity) in similarities() {
            let spec = ModelSpec {
                kind,
                task_similarity: similarity,
                objective,
                ..ModelSpec::default()
            };
            let layout = Layout::new(&spec, data).expect("layout");
            let theta = layout
                .to_theta(&layout.default_hyperparameters())
                .expect("theta");
            // As a fit evaluates: one workspace for all evaluations.
            let mut workspace = Workspace::new(two_cores());
            group.bench_function(format!("{tag}_{name}"), |b| {
                b.iter(|| {
                    black_box(
                        evaluate_in(&mut workspace, &spec, &layout, data, None, &theta, true)
                            .unwrap(),
                    )
                })
            });
            if name == "features" {
                // Buffers allocated per evaluation, for comparison.
                group.bench_function(format!("{tag}_{name}_allocating"), |b| {
                    b.iter(|| {
                        let mut fresh = Workspace::new(two_cores());
                        black_box(
                            evaluate_in(&mut fresh, &spec, &layout, data, None, &theta, true)
                                .unwrap(),
                        )
                    })
                });
            }
        }
    }
    let spec = ModelSpec::default();
    let layout = Layout::new(&spec, data).expect("layout");
    let k = train_covariance(&spec, data, &layout.default_hyperparameters());
    for (par_name, par) in [("seq", Par::Seq), ("rayon2", Par::rayon(2))] {
        let mut l = Mat::<f64>::zeros(n, n);
        let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(n, par, Default::default()));
        group.bench_function(format!("cholesky_{par_name}"), |b| {
            b.iter(|| {
                l.copy_from(&k);
                cholesky_in_place(
                    l.as_mut(),
                    Default::default(),
                    par,
                    MemStack::new(&mut mem),
                    Default::default(),
                )
                .unwrap();
                black_box(&l);
            })
        });
    }
    group.finish();
}

/// The marginal likelihood with the tasks on one grid: structured and dense, for two task
/// similarities; cross-validation (dense whatever the rows) beside them.
fn bench_grid(c: &mut Criterion, label: &str, data: &TrainingData) {
    let n = data.len();
    let mut group = c.benchmark_group(format!("grid_{label}_n{n}"));
    group.sample_size(10);
    let all = similarities();
    for (name, objective, structure) in [
        (
            "mll_features",
            Objective::MarginalLikelihood,
            Structure::WhenItPays,
        ),
        (
            "mll_features_dense",
            Objective::MarginalLikelihood,
            Structure::Never,
        ),
        (
            "mll_cholesky",
            Objective::MarginalLikelihood,
            Structure::WhenItPays,
        ),
        (
            "cv_features",
            Objective::CrossValidation { folds: 4 },
            Structure::WhenItPays,
        ),
    ] {
        let similarity = if name.contains("cholesky") {
            "cholesky"
        } else {
            "features"
        };
        let (_, kind, task_similarity) = all.iter().find(|s| s.0 == similarity).expect("known");
        let spec = ModelSpec {
            kind: *kind,
            task_similarity: task_similarity.clone(),
            objective,
            ..ModelSpec::default()
        };
        let layout = Layout::new(&spec, data).expect("layout");
        let theta = layout
            .to_theta(&layout.default_hyperparameters())
            .expect("theta");
        let mut workspace = Workspace::new(two_cores()).with_structure(structure);
        group.bench_function(name, |b| {
            b.iter(|| {
                black_box(
                    evaluate_in(&mut workspace, &spec, &layout, data, None, &theta, true).unwrap(),
                )
            })
        });
    }
    group.finish();
}

fn objectives(c: &mut Criterion) {
    bench_set(c, "1d", &objective_bench_data(51, 1));
    bench_set(c, "3d", &objective_bench_data(216, 3));
    bench_grid(c, "1d", &grid_problem((6, 51, 1), 0, 0, 7));
    bench_grid(c, "3d", &grid_problem((6, 216, 3), 0, 0, 7));
    bench_grid(c, "3d_factorial", &factorial_problem((6, 6, 3), 0, 0, 7));
    bench_grid(
        c,
        "3d_factorial_8_off",
        &factorial_problem((6, 6, 3), 7, 0, 7),
    );
}

criterion_group!(benches, objectives);
criterion_main!(benches);
