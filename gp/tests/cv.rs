//! Closed-form block cross-validation against explicit refits, the marginal likelihood against a
//! dense computation, and the folds.

use std::f64::consts::PI;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use mtgp_gp::TrainingData;
use mtgp_gp::spec::{DataKernel, ModelKind, NoiseModel, Objective, TaskSimilarity};
use mtgp_gp::testkit::Layout;
use mtgp_gp::testkit::covariance::train_covariance;
use mtgp_gp::testkit::gradients::test_theta;
use mtgp_gp::testkit::synthetic::{NOISES, battery_spec as spec, problem, similarities};
use mtgp_gp::testkit::{folds, objective};

fn sub(k: &Mat<f64>, rows: &[usize], cols: &[usize]) -> Mat<f64> {
    Mat::from_fn(rows.len(), cols.len(), |i, j| k[(rows[i], cols[j])])
}

/// Σ over folds of the held-out log predictive densities, each fold conditioned explicitly on
/// the other rows: `μ_I = K_IR K_RR⁻¹ y_R`, `Σ_I = K_II − K_IR K_RR⁻¹ K_RI`.
fn explicit_refits(k: &Mat<f64>, y: &[f64], fold: &[usize], folds: usize) -> f64 {
    let mut total = 0.0;
    for f in 0..folds {
        let held: Vec<usize> = (0..y.len()).filter(|&i| fold[i] == f).collect();
        let rest: Vec<usize> = (0..y.len()).filter(|&i| fold[i] != f).collect();
        let krr = sub(k, &rest, &rest);
        let kir = sub(k, &held, &rest);
        let llt = krr.llt(Side::Lower).unwrap();
        let yr = Mat::from_fn(rest.len(), 1, |i, _| y[rest[i]]);
        let mean = &kir * llt.solve(&yr);
        let cov = sub(k, &held, &held) - &kir * llt.solve(kir.transpose().to_owned());
        for (a, &i) in held.iter().enumerate() {
            let v = cov[(a, a)];
            let r = y[i] - mean[(a, 0)];
            total += -0.5 * v.ln() - r * r / (2.0 * v) - 0.5 * (2.0 * PI).ln();
        }
    }
    total
}

#[test]
fn closed_form_cv_equals_explicit_refits() {
    let data = problem(3, 15, 2, 21);
    for (name, kind, similarity) in similarities(3) {
        for noise in NOISES {
            for j in [2, 4, 5] {
                let objective = Objective::CrossValidation { folds: j };
                let spec = spec(
                    kind,
                    DataKernel::SeArd,
                    similarity.clone(),
                    noise,
                    objective,
                );
                let layout = Layout::new(&spec, &data).unwrap();
                let theta = test_theta(&layout, 2);
                let f = folds::assign(data.tasks(), data.task_count(), j, 99);
                let e =
                    objective::evaluate(&spec, &layout, &data, Some(&f), &theta, false).unwrap();
                let k = train_covariance(&spec, &data, &layout.from_theta(&theta));
                let expected = explicit_refits(&k, data.outputs(), &f, j);
                let err = (e.value - expected).abs() / expected.abs();
                assert!(
                    err <= 1e-8,
                    "{name}/{noise:?}/J={j}: {} vs {expected} ({err:e})",
                    e.value
                );
            }
        }
    }
}

#[test]
fn cv_without_folds_uses_the_seeded_assignment() {
    let data = problem(3, 10, 1, 4);
    let mut spec = spec(
        ModelKind::Multitask,
        DataKernel::Se,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::CrossValidation { folds: 4 },
    );
    spec.options.seed = 17;
    let layout = Layout::new(&spec, &data).unwrap();
    let theta = test_theta(&layout, 1);
    let f = folds::assign(data.tasks(), 3, 4, 17);
    let given = objective::evaluate(&spec, &layout, &data, Some(&f), &theta, true).unwrap();
    let implied = objective::evaluate(&spec, &layout, &data, None, &theta, true).unwrap();
    assert_eq!(given, implied);
}

#[test]
fn marginal_likelihood_equals_dense_computation() {
    let data = problem(3, 12, 2, 8);
    // One data subset of a single task (how `independent` fits) under `pooled`, and the MTGPs.
    let rows: Vec<usize> = (0..data.len()).filter(|&i| data.tasks()[i] == 1).collect();
    let single = TrainingData::new(
        rows.iter().flat_map(|&i| data.input(i).to_vec()).collect(),
        2,
        rows.iter().map(|&i| data.tasks()[i]).collect(),
        rows.iter().map(|&i| data.outputs()[i]).collect(),
        data.task_names().to_vec(),
        vec![],
    )
    .unwrap();
    let mut cases = vec![(
        "pooled single task".to_string(),
        spec(
            ModelKind::Pooled,
            DataKernel::Matern52,
            TaskSimilarity::Features { dim: 2 },
            NoiseModel::PerTask,
            Objective::MarginalLikelihood,
        ),
        single,
    )];
    for (name, kind, similarity) in similarities(3) {
        let s = spec(
            kind,
            DataKernel::SeArd,
            similarity,
            NoiseModel::PerTask,
            Objective::MarginalLikelihood,
        );
        cases.push((name.to_string(), s, data.clone()));
    }
    for (name, spec, d) in cases {
        let layout = Layout::new(&spec, &d).unwrap();
        let theta = test_theta(&layout, 6);
        let e = objective::evaluate(&spec, &layout, &d, None, &theta, true).unwrap();
        let k = train_covariance(&spec, &d, &layout.from_theta(&theta));
        let llt = k.llt(Side::Lower).unwrap();
        let y = Mat::from_fn(d.len(), 1, |i, _| d.outputs()[i]);
        let alpha = llt.solve(&y);
        let fit = (y.transpose() * &alpha)[(0, 0)];
        let log_det = k.determinant().ln();
        let expected = -0.5 * fit - 0.5 * log_det - 0.5 * d.len() as f64 * (2.0 * PI).ln();
        assert!(
            (e.value - expected).abs() <= 1e-9 * expected.abs(),
            "{name}: {} vs {expected}",
            e.value
        );
        assert_eq!(e.jitter, 0.0);
    }
}

#[test]
fn folds_are_deterministic_and_stratified_by_task() {
    let tasks: Vec<usize> = (0..50).map(|i| [0, 0, 1, 2, 2, 2, 3][i % 7]).collect();
    for j in [2, 3, 4, 7] {
        let a = folds::assign(&tasks, 5, j, 42);
        assert_eq!(a, folds::assign(&tasks, 5, j, 42), "same seed, same folds");
        assert_ne!(
            a,
            folds::assign(&tasks, 5, j, 43),
            "another seed, other folds"
        );
        assert!(a.iter().all(|&f| f < j));
        let sizes: Vec<usize> = (0..j)
            .map(|f| a.iter().filter(|&&x| x == f).count())
            .collect();
        assert!(
            sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1,
            "{sizes:?}"
        );
        for t in 0..4 {
            let per: Vec<usize> = (0..j)
                .map(|f| {
                    (0..tasks.len())
                        .filter(|&i| tasks[i] == t && a[i] == f)
                        .count()
                })
                .collect();
            let (lo, hi) = (per.iter().min().unwrap(), per.iter().max().unwrap());
            assert!(hi - lo <= 1, "task {t} with J={j}: {per:?}");
        }
    }
    // The rows of a task are shuffled, not dealt in order.
    let one = vec![0; 40];
    let a = folds::assign(&one, 1, 4, 3);
    assert_ne!(a, (0..40).map(|i| i % 4).collect::<Vec<_>>());
}
