//! Adaptation and conditioning against full recomputations: the Schur-complement objective, its
//! gradient, the extended factor, and the child's predictions.
//! The same checks when the known tasks are nearly identical are in
//! `adapt_nearly_identical_tasks.rs`; the parent-and-new-task fixtures in `mtgp_gp::testkit::adapt`.

use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use mtgp_gp::InverseSplit;
use mtgp_gp::spec::ModelKind;
use mtgp_gp::testkit::adapt::parent_and_new;
use mtgp_gp::testkit::dense::{max_diff, se_ard, task_kernel};
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec as spec};
use mtgp_gp::testkit::{adapt_objective, task_id};
use mtgp_gp::{
    AdaptOptions, FittedModel, GpError, Hyperparameters, ModelHyperparameters, NewTask,
    PredictOptions, TrainingData,
};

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
        let (value, grad) = adapt_objective(&post, &task, &phi).unwrap();
        assert!((value - dense_conditional(&old, &task, &h, &phi)).abs() < 1e-8);
        for d in 0..2 {
            let step = 1e-5;
            let mut a = phi;
            let mut b = phi;
            a[d] += step;
            b[d] -= step;
            let fd = (adapt_objective(&post, &task, &a).unwrap().0
                - adapt_objective(&post, &task, &b).unwrap().0)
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
            post.predict(task_id(&post, 0), &[1.0, 2.0], PredictOptions::default())
                .unwrap();
        }
        let adapted = post.adapt(task.clone(), AdaptOptions::default()).unwrap();
        assert_eq!(adapted.model.data().len(), old.len() + k);
        assert_eq!(adapted.model.data().task_names()[3], "new");
        let features = adapted.model.task_features().unwrap();
        assert_eq!(features.len(), 4);
        // The chosen features are at least as likely as every known task's.
        for f in &features[..3] {
            assert!(adapted.report.objective >= adapt_objective(&post, &task, f).unwrap().0 - 1e-9);
        }
        assert!(
            (adapted.report.objective - adapt_objective(&post, &task, &features[3]).unwrap().0)
                .abs()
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
            split: InverseSplit::Sequential,
        };
        for t in 0..4 {
            let p = adapted
                .posterior
                .predict(task_id(&adapted.posterior, t), &x, opts)
                .unwrap();
            let q = rebuilt.predict(task_id(&rebuilt, t), &x, opts).unwrap();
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
            let p = adapted
                .posterior
                .predict(task_id(&adapted.posterior, 3), &x, opts)
                .unwrap();
            let q = fresh.predict(task_id(&fresh, 3), &x, opts).unwrap();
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
        .map(|f| adapt_objective(&post, &task, f).unwrap().0)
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
        let child = post.condition(task_id(&post, 1), &x, &y).unwrap();
        assert_eq!(child.model.data().len(), 27);
        assert_eq!(child.model.hyperparameters(), model.hyperparameters());
        let rebuilt = child.model.posterior().unwrap();
        let p = child
            .posterior
            .predict(
                task_id(&child.posterior, 1),
                &[1.0, 1.0],
                PredictOptions::default(),
            )
            .unwrap();
        let q = rebuilt
            .predict(task_id(&rebuilt, 1), &[1.0, 1.0], PredictOptions::default())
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
        // A task the model does not know has no id to condition on.
        assert!(post.task("load5").is_none());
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
