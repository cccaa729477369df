//! Adaptation when the known tasks are nearly identical and the noise is small, so the old kernel
//! matrix is nearly singular: the Schur-complement objective and the child's predictions against
//! models built from scratch on all rows.

use mtgp_gp::InverseSplit;
use mtgp_gp::spec::ModelKind;
use mtgp_gp::testkit::adapt::{all_rows, parent_and_new_with};
use mtgp_gp::testkit::dense::max_diff;
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec as spec};
use mtgp_gp::testkit::{adapt_objective, task_id};
use mtgp_gp::{
    AdaptOptions, FittedModel, Hyperparameters, ModelHyperparameters, PredictOptions, TrainingData,
};

/// Four tasks of 14 rows each, all drawn from one function (task 0's of [`data`]): a new task
/// as alike to the known ones as they are to each other.
fn alike_tasks() -> TrainingData {
    let one = data(1, 56, 2, 21);
    let names = (0..4).map(|t| format!("load{t}")).collect();
    let inputs = (0..one.len()).flat_map(|i| one.input(i).to_vec()).collect();
    let tasks = (0..one.len()).map(|i| i / 14).collect();
    TrainingData::new(inputs, 2, tasks, one.outputs().to_vec(), names, vec![]).unwrap()
}

/// Hyperparameters whose three tasks are nearly identical (features within 3e-3 of each other,
/// task similarity ≥ 1 − 4e-6) and whose noise is small (1e-6): the old kernel matrix is then
/// nearly singular along the directions that tell tasks apart. (Forming the Schur complement as
/// `c_self K_x + σ² − Σ c_m c_m' Q_mm'` missed these tests by 1e-5 and more.)
fn nearly_identical_tasks() -> Hyperparameters {
    Hyperparameters {
        noise_variance: 1e-6,
        task_features: Some(vec![vec![0.2, 0.1], vec![0.2021, 0.1], vec![0.2, 0.1027]]),
        ..hyper(3, 2)
    }
}

/// `max |a − b| / max(|b|)`: a difference relative to the size of the reference values.
fn relative_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    max_diff(a, b) / scale
}

/// `max_i |a_i − b_i| / |b_i|`: each (positive) variance relative to itself.
fn elementwise_relative_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs() / b.abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_schur_objective_stays_exact_for_nearly_identical_tasks() {
    for k in [2, 5, 8] {
        let h = nearly_identical_tasks();
        let (model, task, _) = parent_and_new_with(alike_tasks(), false, k, h.clone());
        let post = model.posterior().unwrap();
        for phi in [[0.2003, 0.1004], [0.2, 0.1], [0.25, 0.05]] {
            let (value, _) = adapt_objective(&post, &task, &phi).unwrap();
            // log p(y_n | y_o) = log p(all) − log p(old), each by a Cholesky factorization.
            let mut all_h = h.clone();
            all_h.task_features.as_mut().unwrap().push(phi.to_vec());
            let all = FittedModel::new(
                spec(ModelKind::Multitask, false),
                all_rows(&model, &task),
                ModelHyperparameters::Shared(all_h),
            )
            .unwrap()
            .posterior()
            .unwrap();
            let full = all.log_marginal_likelihood() - post.log_marginal_likelihood();
            assert!(
                (value - full).abs() < 1e-6 * (1.0 + full.abs()),
                "k {k} phi {phi:?}: {value} vs {full}"
            );
        }
    }
}

#[test]
fn a_child_of_nearly_identical_tasks_predicts_as_a_model_built_with_all_rows() {
    for k in 2..=8 {
        let (model, task, _) =
            parent_and_new_with(alike_tasks(), false, k, nearly_identical_tasks());
        let post = model.posterior().unwrap();
        let adapted = post.adapt(task.clone(), AdaptOptions::default()).unwrap();
        let mut h = nearly_identical_tasks();
        h.task_features = Some(adapted.model.task_features().unwrap());
        let fresh = FittedModel::new(
            spec(ModelKind::Multitask, false),
            adapted.model.data().clone(),
            ModelHyperparameters::Shared(h),
        )
        .unwrap()
        .posterior()
        .unwrap();
        // The new task's own rows (where the variance is near the noise) and a grid.
        let mut x = task.inputs.clone();
        x.extend((0..10).map(|i| 0.3 * i as f64));
        let opts = PredictOptions {
            full_covariance: true,
            split: InverseSplit::Sequential,
        };
        for t in 0..4 {
            let p = adapted
                .posterior
                .predict(task_id(&adapted.posterior, t), &x, opts)
                .unwrap();
            let q = fresh.predict(task_id(&fresh, t), &x, opts).unwrap();
            let n = p.mean.len();
            let diagonal = |c: &Option<Vec<f64>>| -> Vec<f64> {
                let c = c.as_ref().unwrap();
                (0..n).map(|i| c[i * n + i]).collect()
            };
            let (pd, qd) = (diagonal(&p.covariance), diagonal(&q.covariance));
            assert!(qd.iter().all(|&v| v >= 0.0));
            let diffs = [
                relative_diff(&p.mean, &q.mean),
                elementwise_relative_diff(&p.latent_variance, &q.latent_variance),
                elementwise_relative_diff(&pd, &qd),
            ];
            assert!(
                diffs.iter().all(|&d| d < 1e-6),
                "k {k} task {t}: mean, variance, covariance diagonal differ by {diffs:?}"
            );
        }
    }
}
