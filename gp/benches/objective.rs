//! Objective + gradient for each objective and each task similarity, beside one faer Cholesky of
//! the same size, on two synthetic sets: 6 tasks × 51 rows in 1-D (n = 306) and 6 × 216 rows in
//! 3-D (n = 1296).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};
use mtgp_gp::covariance::train_covariance;
use mtgp_gp::objective::{Workspace, evaluate, evaluate_in};
use mtgp_gp::params::Layout;
use mtgp_gp::spec::{FreeFormParametrization, ModelKind, Objective, TaskSimilarity};
use mtgp_gp::{ModelSpec, TrainingData};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

const TASKS: usize = 6;

fn synthetic(rows: usize, dim: usize) -> TrainingData {
    let mut rng = StdRng::seed_from_u64(7);
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for task in 0..TASKS {
        for _ in 0..rows {
            let p: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.5..1.5)).collect();
            let v = (2.0 * p[0] + 0.4 * task as f64).sin()
                + 0.2 * p.iter().sum::<f64>()
                + 0.05 * rng.random_range(-1.0..1.0);
            x.extend(p);
            t.push(task);
            y.push(v);
        }
    }
    let names = (0..TASKS).map(|i| format!("{}g", 100 * i)).collect();
    let attrs = (0..TASKS).map(|i| vec![100.0 * i as f64]).collect();
    TrainingData::new(x, dim, t, y, names, attrs).expect("valid data")
}

fn similarities() -> Vec<(&'static str, ModelKind, TaskSimilarity)> {
    let fixed = (0..TASKS).map(|p| vec![0.3 * p as f64, 0.1]).collect();
    vec![
        (
            "features",
            ModelKind::Multitask,
            TaskSimilarity::Features { dim: 2 },
        ),
        (
            "cholesky",
            ModelKind::Multitask,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::Cholesky { rank: None },
            },
        ),
        (
            "nearest_spd",
            ModelKind::Multitask,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::NearestSpd,
            },
        ),
        (
            "descriptors",
            ModelKind::Multitask,
            TaskSimilarity::Descriptors { extra_features: 1 },
        ),
        (
            "fixed_features",
            ModelKind::Multitask,
            TaskSimilarity::FixedFeatures { features: fixed },
        ),
        (
            "pooled",
            ModelKind::Pooled,
            TaskSimilarity::Features { dim: 2 },
        ),
    ]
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
            let mut workspace = Workspace::default();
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
                        black_box(evaluate(&spec, &layout, data, None, &theta, true).unwrap())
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

fn objectives(c: &mut Criterion) {
    bench_set(c, "1d", &synthetic(51, 1));
    bench_set(c, "3d", &synthetic(216, 3));
}

criterion_group!(benches, objectives);
criterion_main!(benches);
