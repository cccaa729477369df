//! Adaptation and conditioning against full recomputations: the Schur-complement objective, its
//! gradient, the extended factor, and the child's predictions.

mod support;

use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use mtgp_gp::spec::ModelKind;
use mtgp_gp::{
    AdaptOptions, FittedModel, GpError, Hyperparameters, ModelHyperparameters, NewTask,
    PredictOptions, TrainingData,
};
use support::{data, hyper, max_diff, se_ard, spec, task_kernel};

/// A parent on tasks 0..3 of a 4-task set, and the rows of task 3 as the new task.
fn parent_and_new(normalize: bool, k: usize) -> (FittedModel, NewTask, TrainingData) {
    parent_and_new_with(data(4, 14, 2, 21), normalize, k, hyper(3, 2))
}

/// [`parent_and_new`] on the rows `all` (of four tasks) with the parent's hyperparameters `h`.
fn parent_and_new_with(
    all: TrainingData,
    normalize: bool,
    k: usize,
    h: Hyperparameters,
) -> (FittedModel, NewTask, TrainingData) {
    let old: Vec<usize> = (0..all.len()).filter(|&i| all.tasks()[i] < 3).collect();
    let new: Vec<usize> = (0..all.len())
        .filter(|&i| all.tasks()[i] == 3)
        .take(k)
        .collect();
    let pick = |idx: &[usize]| -> (Vec<f64>, Vec<f64>) {
        (
            idx.iter().flat_map(|&i| all.input(i).to_vec()).collect(),
            idx.iter().map(|&i| all.outputs()[i]).collect(),
        )
    };
    let (xo, yo) = pick(&old);
    let old_data = TrainingData::new(
        xo,
        2,
        old.iter().map(|&i| all.tasks()[i]).collect(),
        yo,
        all.task_names()[..3].to_vec(),
        vec![],
    )
    .unwrap();
    let model = FittedModel::new(
        spec(ModelKind::Multitask, normalize),
        old_data.clone(),
        ModelHyperparameters::Shared(h),
    )
    .unwrap();
    let (xn, yn) = pick(&new);
    let task = NewTask {
        name: "new".into(),
        attributes: vec![],
        inputs: xn,
        outputs: yn,
    };
    (model, task, old_data)
}

/// `log N(y_n; K_no K_oo⁻¹ y_o, K_nn + σ² I − K_no K_oo⁻¹ K_on)` by explicit inverses, in the
/// units of the raw numbers (normalize: false), with the new task's features `phi`.
fn dense_conditional(old: &TrainingData, task: &NewTask, h: &Hyperparameters, phi: &[f64]) -> f64 {
    let mut h = h.clone();
    let mut f = h.task_features.clone().unwrap();
    f.push(phi.to_vec());
    h.task_features = Some(f);
    let xo: Vec<Vec<f64>> = (0..old.len()).map(|i| old.input(i).to_vec()).collect();
    let xn: Vec<Vec<f64>> = task.inputs.chunks(2).map(<[f64]>::to_vec).collect();
    let (n, k) = (xo.len(), xn.len());
    let new_t = 3;
    let k_oo = Mat::from_fn(n, n, |i, j| {
        task_kernel(&h, old.tasks()[i], old.tasks()[j]) * se_ard(&h, &xo[i], &xo[j])
            + if i == j { h.noise_variance } else { 0.0 }
    });
    let k_no = Mat::from_fn(k, n, |i, j| {
        task_kernel(&h, new_t, old.tasks()[j]) * se_ard(&h, &xn[i], &xo[j])
    });
    let k_nn = Mat::from_fn(k, k, |i, j| {
        se_ard(&h, &xn[i], &xn[j]) + if i == j { h.noise_variance } else { 0.0 }
    });
    let inv = k_oo.partial_piv_lu().inverse();
    let yo = Mat::from_fn(n, 1, |i, _| old.outputs()[i]);
    let mu = &k_no * &inv * &yo;
    let s = &k_nn - &k_no * &inv * k_no.transpose();
    let r = Mat::from_fn(k, 1, |i, _| task.outputs[i] - mu[(i, 0)]);
    let s_inv = s.partial_piv_lu().inverse();
    let quad = (r.transpose() * &s_inv * &r)[(0, 0)];
    let log_det = -s_inv.determinant().ln();
    -0.5 * quad - 0.5 * log_det - 0.5 * k as f64 * (2.0 * std::f64::consts::PI).ln()
}

#[test]
fn the_schur_objective_and_its_gradient_equal_a_full_recomputation() {
    let (model, task, old) = parent_and_new(false, 5);
    let post = model.posterior().unwrap();
    let h = hyper(3, 2);
    for phi in [[0.3, -0.2], [1.4, 0.9], [-0.5, 0.1]] {
        let (value, grad) = post.adapt_objective(&task, &phi).unwrap();
        assert!((value - dense_conditional(&old, &task, &h, &phi)).abs() < 1e-8);
        for d in 0..2 {
            let step = 1e-5;
            let mut a = phi;
            let mut b = phi;
            a[d] += step;
            b[d] -= step;
            let fd = (post.adapt_objective(&task, &a).unwrap().0
                - post.adapt_objective(&task, &b).unwrap().0)
                / (2.0 * step);
            assert!(
                (grad[d] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "{d} {} {fd}",
                grad[d]
            );
        }
    }
}

#[test]
fn the_adapted_factor_and_predictions_equal_a_model_built_with_all_rows() {
    // `warm`: the parent has predicted before, so the child extends the parent's kept `L⁻¹`
    // instead of inverting its own factor on its first prediction.
    for (normalize, k, warm) in [
        (false, 2, false),
        (false, 8, false),
        (true, 8, false),
        (false, 2, true),
        (true, 8, true),
    ] {
        let (model, task, old) = parent_and_new(normalize, k);
        let post = model.posterior().unwrap();
        if warm {
            post.predict(0, &[1.0, 2.0], PredictOptions::default())
                .unwrap();
        }
        let adapted = post.adapt(task.clone(), AdaptOptions::default()).unwrap();
        assert_eq!(adapted.model.data().len(), old.len() + k);
        assert_eq!(adapted.model.data().task_names()[3], "new");
        let features = adapted.model.task_features().unwrap();
        assert_eq!(features.len(), 4);
        // The chosen features are at least as likely as every known task's.
        for f in &features[..3] {
            assert!(adapted.report.objective >= post.adapt_objective(&task, f).unwrap().0 - 1e-9);
        }
        assert!(
            (adapted.report.objective - post.adapt_objective(&task, &features[3]).unwrap().0).abs()
                < 1e-9
        );
        if !normalize {
            let h = hyper(3, 2);
            let dense = dense_conditional(&old, &task, &h, &features[3]);
            assert!((adapted.report.objective - dense).abs() < 1e-8);
        }
        // Rebuilding from the description (through JSON) refactors to the same factor.
        let json = serde_json::to_string(&adapted.model).unwrap();
        let rebuilt: FittedModel = serde_json::from_str(&json).unwrap();
        let rebuilt = rebuilt.posterior().unwrap();
        let (a, b) = (adapted.posterior.factors()[0], rebuilt.factors()[0]);
        let mut diff: f64 = 0.0;
        for j in 0..a.ncols() {
            for i in j..a.nrows() {
                diff = diff.max((a[(i, j)] - b[(i, j)]).abs());
            }
        }
        assert!(diff < 1e-8, "factor differs by {diff}");
        let x: Vec<f64> = (0..10).map(|i| 0.3 * i as f64).collect();
        let opts = PredictOptions {
            full_covariance: true,
        };
        for t in 0..4 {
            let p = adapted.posterior.predict(t, &x, opts).unwrap();
            let q = rebuilt.predict(t, &x, opts).unwrap();
            assert!(max_diff(&p.mean, &q.mean) < 1e-8);
            assert!(max_diff(&p.noisy_variance, &q.noisy_variance) < 1e-8);
        }
        if !normalize {
            // A model built from scratch on all rows with those task features predicts the same.
            let mut h = hyper(3, 2);
            h.task_features = Some(features.clone());
            let fresh = FittedModel::new(
                spec(ModelKind::Multitask, false),
                adapted.model.data().clone(),
                ModelHyperparameters::Shared(h),
            )
            .unwrap()
            .posterior()
            .unwrap();
            let p = adapted.posterior.predict(3, &x, opts).unwrap();
            let q = fresh.predict(3, &x, opts).unwrap();
            assert!(max_diff(&p.mean, &q.mean) < 1e-8);
            assert!(max_diff(&p.latent_variance, &q.latent_variance) < 1e-8);
        }
    }
}

#[test]
fn adapt_without_optimizing_takes_the_most_likely_known_features() {
    let (model, task, _) = parent_and_new(true, 4);
    let post = model.posterior().unwrap();
    let opts = AdaptOptions {
        optimize: false,
        ..AdaptOptions::default()
    };
    let adapted = post.adapt(task.clone(), opts).unwrap();
    let features = adapted.model.task_features().unwrap();
    let known = &features[..3];
    let values: Vec<f64> = known
        .iter()
        .map(|f| post.adapt_objective(&task, f).unwrap().0)
        .collect();
    let best = (0..3)
        .max_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap();
    assert_eq!(features[3], known[best]);
    assert_eq!(adapted.report.objective, values[best]);
}

#[test]
fn conditioning_extends_the_factor_of_a_known_task() {
    for kind in [
        ModelKind::Multitask,
        ModelKind::Pooled,
        ModelKind::Independent,
    ] {
        let d = data(3, 8, 2, 31);
        let h = match kind {
            ModelKind::Independent => ModelHyperparameters::PerTask(vec![
                Hyperparameters {
                    task_features: None,
                    ..hyper(3, 2)
                };
                3
            ]),
            ModelKind::Pooled => ModelHyperparameters::Shared(Hyperparameters {
                task_features: None,
                ..hyper(3, 2)
            }),
            ModelKind::Multitask => ModelHyperparameters::Shared(hyper(3, 2)),
        };
        let model = FittedModel::new(spec(kind, true), d, h).unwrap();
        let post = model.posterior().unwrap();
        let (x, y) = (vec![0.5, 0.5, 2.0, 1.0, 2.5, 0.1], vec![6.0, 5.5, 4.0]);
        let child = post.condition(1, &x, &y).unwrap();
        assert_eq!(child.model.data().len(), 27);
        assert_eq!(child.model.hyperparameters(), model.hyperparameters());
        let rebuilt = child.model.posterior().unwrap();
        let p = child
            .posterior
            .predict(1, &[1.0, 1.0], PredictOptions::default())
            .unwrap();
        let q = rebuilt
            .predict(1, &[1.0, 1.0], PredictOptions::default())
            .unwrap();
        assert!(max_diff(&p.mean, &q.mean) < 1e-8, "{kind:?}");
        assert!(max_diff(&p.noisy_variance, &q.noisy_variance) < 1e-8);
        // log p(y_new | y_old) = log p(all) − log p(old), both in original units.
        let ratio = child.posterior.log_marginal_likelihood() - post.log_marginal_likelihood();
        let jacobian = 3.0 * model.normalization().output_scale.ln();
        assert!(
            (child.report.objective - jacobian - ratio).abs() < 1e-8,
            "{kind:?}"
        );
        assert!(matches!(
            post.condition(5, &x, &y),
            Err(GpError::UnknownTask { .. })
        ));
    }
}

#[test]
fn adapt_errors() {
    let (model, mut task, _) = parent_and_new(true, 3);
    let post = model.posterior().unwrap();
    task.name = "load1".into();
    assert!(matches!(
        post.adapt(task.clone(), AdaptOptions::default()),
        Err(GpError::InvalidSpec { .. })
    ));
    task.name = "fresh".into();
    task.inputs.pop();
    assert!(matches!(
        post.adapt(task.clone(), AdaptOptions::default()),
        Err(GpError::DimensionMismatch { .. })
    ));
    task.inputs.push(f64::INFINITY);
    assert!(matches!(
        post.adapt(task.clone(), AdaptOptions::default()),
        Err(GpError::NonFinite { .. })
    ));
    task.inputs.clear();
    task.outputs.clear();
    assert!(matches!(
        post.adapt(task, AdaptOptions::default()),
        Err(GpError::EmptyTask { .. })
    ));
}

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
            let (value, _) = post.adapt_objective(&task, &phi).unwrap();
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
        };
        for t in 0..4 {
            let p = adapted.posterior.predict(t, &x, opts).unwrap();
            let q = fresh.predict(t, &x, opts).unwrap();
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

/// The parent's rows followed by `task`'s as a new task.
fn all_rows(model: &FittedModel, task: &NewTask) -> TrainingData {
    let old = model.data();
    let dim = old.dim();
    let mut inputs: Vec<f64> = (0..old.len()).flat_map(|i| old.input(i).to_vec()).collect();
    inputs.extend(&task.inputs);
    let mut tasks = old.tasks().to_vec();
    tasks.extend(std::iter::repeat_n(old.task_count(), task.outputs.len()));
    let mut outputs = old.outputs().to_vec();
    outputs.extend(&task.outputs);
    let mut names = old.task_names().to_vec();
    names.push(task.name.clone());
    TrainingData::new(inputs, dim, tasks, outputs, names, vec![]).unwrap()
}
