//! Prediction against a naive dense GP (an explicit inverse of the formulas of docs/design.md
//! §1.3), the model kinds against each other, normalization, serialization and input errors.

use mtgp_gp::InverseSplit;
use mtgp_gp::spec::ModelKind;
use mtgp_gp::testkit::dense::{Dense, max_diff, rows};
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec as spec};
use mtgp_gp::testkit::{helper_split, task_id, two_cores};
use mtgp_gp::{
    FittedModel, GpError, HelperThread, Hyperparameters, ModelHyperparameters, PredictOptions,
    TrainingData,
};

const FULL: PredictOptions = PredictOptions {
    full_covariance: true,
    split: InverseSplit::Sequential,
};

fn points(dim: usize) -> Vec<f64> {
    (0..4 * dim).map(|i| 0.37 * i as f64 % 3.1).collect()
}

#[test]
fn multitask_prediction_equals_the_dense_formulas_in_original_units() {
    for normalize in [true, false] {
        let d = data(3, 12, 2, 1);
        let h = hyper(3, 2);
        let model = FittedModel::new(
            spec(ModelKind::Multitask, normalize),
            d.clone(),
            ModelHyperparameters::Shared(h.clone()),
        )
        .unwrap();
        let post = model.posterior().unwrap();
        // Normalizing fits a zero-mean GP to standardized outputs: in original units, prior
        // mean μ_y and the same kernel (hyperparameters are given in original units).
        let mean = if normalize {
            model.normalization().output_mean
        } else {
            0.0
        };
        let dense = Dense::new(&d, &h, mean);
        let x = points(2);
        for task in 0..3 {
            let p = post.predict(task_id(&post, task), &x, FULL).unwrap();
            let (m, v, c) = dense.predict(task, &rows(&x, 2));
            assert!(max_diff(&p.mean, &m) < 1e-8, "{normalize} {task}");
            assert!(max_diff(&p.latent_variance, &v) < 1e-8);
            let noisy: Vec<f64> = v.iter().map(|v| v + h.noise_variance).collect();
            assert!(max_diff(&p.noisy_variance, &noisy) < 1e-8);
            let cov = p.covariance.unwrap();
            let dense_cov: Vec<f64> = (0..16).map(|k| c[(k / 4, k % 4)]).collect();
            assert!(max_diff(&cov, &dense_cov) < 1e-8);
        }
        let lml = post.log_marginal_likelihood();
        assert!(
            (lml - dense.log_marginal_likelihood()).abs() < 1e-7,
            "{normalize}"
        );
    }
}

#[test]
fn one_task_with_features_equals_the_single_gp() {
    let d = data(1, 20, 2, 2);
    let mut h = hyper(1, 2);
    h.task_features = Some(vec![vec![0.7, -1.1]]);
    let model = FittedModel::new(
        spec(ModelKind::Multitask, false),
        d.clone(),
        ModelHyperparameters::Shared(h.clone()),
    )
    .unwrap();
    h.task_features = None;
    let dense = Dense::new(&d, &h, 0.0);
    let x = points(2);
    let post = model.posterior().unwrap();
    let p = post.predict(task_id(&post, 0), &x, FULL).unwrap();
    let (m, v, _) = dense.predict(0, &rows(&x, 2));
    assert!(max_diff(&p.mean, &m) < 1e-8);
    assert!(max_diff(&p.latent_variance, &v) < 1e-8);
}

#[test]
fn identical_features_for_all_tasks_equal_the_pooled_gp() {
    let d = data(3, 10, 1, 3);
    let mut h = hyper(3, 1);
    h.task_features = Some(vec![vec![0.2, 0.4]; 3]);
    let multitask = FittedModel::new(
        spec(ModelKind::Multitask, true),
        d.clone(),
        ModelHyperparameters::Shared(h.clone()),
    )
    .unwrap()
    .posterior()
    .unwrap();
    h.task_features = None;
    let pooled = FittedModel::new(
        spec(ModelKind::Pooled, true),
        d,
        ModelHyperparameters::Shared(h),
    )
    .unwrap()
    .posterior()
    .unwrap();
    let x = points(1);
    for task in 0..3 {
        let a = multitask
            .predict(task_id(&multitask, task), &x, FULL)
            .unwrap();
        let b = pooled.predict(task_id(&pooled, task), &x, FULL).unwrap();
        assert!(max_diff(&a.mean, &b.mean) < 1e-9);
        assert!(max_diff(&a.noisy_variance, &b.noisy_variance) < 1e-9);
        assert!(
            max_diff(
                a.covariance.as_ref().unwrap(),
                b.covariance.as_ref().unwrap()
            ) < 1e-9
        );
    }
    assert!((multitask.log_marginal_likelihood() - pooled.log_marginal_likelihood()).abs() < 1e-8);
}

/// The rows of task `t` alone, as a one-task data set.
fn task_rows(d: &TrainingData, t: usize) -> TrainingData {
    let idx: Vec<usize> = (0..d.len()).filter(|&i| d.tasks()[i] == t).collect();
    TrainingData::new(
        idx.iter().flat_map(|&i| d.input(i).to_vec()).collect(),
        d.dim(),
        vec![0; idx.len()],
        idx.iter().map(|&i| d.outputs()[i]).collect(),
        vec![d.task_names()[t].clone()],
        vec![],
    )
    .unwrap()
}

#[test]
fn independent_equals_separate_single_task_gps() {
    let d = data(3, 9, 2, 4);
    let per_task: Vec<Hyperparameters> = (0..3)
        .map(|t| Hyperparameters {
            signal_variance: 1.0 + t as f64,
            lengthscales: vec![0.5 + 0.2 * t as f64, 1.3],
            noise_variance: 0.01 * (t + 1) as f64,
            ..Hyperparameters::default()
        })
        .collect();
    let post = FittedModel::new(
        spec(ModelKind::Independent, false),
        d.clone(),
        ModelHyperparameters::PerTask(per_task.clone()),
    )
    .unwrap()
    .posterior()
    .unwrap();
    let x = points(2);
    let mut lml = 0.0;
    for (t, h) in per_task.iter().enumerate() {
        let dense = Dense::new(&task_rows(&d, t), h, 0.0);
        lml += dense.log_marginal_likelihood();
        let p = post.predict(task_id(&post, t), &x, FULL).unwrap();
        let (m, v, _) = dense.predict(0, &rows(&x, 2));
        assert!(max_diff(&p.mean, &m) < 1e-8);
        assert!(max_diff(&p.latent_variance, &v) < 1e-8);
        let noisy: Vec<f64> = v.iter().map(|v| v + h.noise_variance).collect();
        assert!(max_diff(&p.noisy_variance, &noisy) < 1e-8);
    }
    assert!((post.log_marginal_likelihood() - lml).abs() < 1e-7);
    // The task similarity of an independent model is the identity.
    let s = post.model().task_similarity();
    assert_eq!(s[0], vec![1.0, 0.0, 0.0]);
}

#[test]
fn normalize_false_is_the_raw_zero_mean_gp_with_the_given_hyperparameters() {
    let d = data(2, 15, 1, 5);
    let h = hyper(2, 1);
    let model = FittedModel::new(
        spec(ModelKind::Multitask, false),
        d.clone(),
        ModelHyperparameters::Shared(h.clone()),
    )
    .unwrap();
    assert_eq!(
        model.hyperparameters(),
        &ModelHyperparameters::Shared(h.clone())
    );
    assert_eq!(model.normalization().output_mean, 0.0);
    assert_eq!(model.normalization().input_scale, vec![1.0]);
    let dense = Dense::new(&d, &h, 0.0);
    let x = points(1);
    let post = model.posterior().unwrap();
    let p = post.predict(task_id(&post, 1), &x, FULL).unwrap();
    let (m, _, _) = dense.predict(1, &rows(&x, 1));
    assert!(max_diff(&p.mean, &m) < 1e-8);
    // Far from the data the zero-mean GP reverts to 0, not to the data's mean (5).
    let far = post.predict(task_id(&post, 0), &[1e3], FULL).unwrap();
    assert!(far.mean[0].abs() < 1e-9);
}

#[test]
fn serialized_models_rebuild_the_same_factor_and_predictions() {
    let d = data(3, 10, 2, 6);
    let model = FittedModel::new(
        spec(ModelKind::Multitask, true),
        d,
        ModelHyperparameters::Shared(hyper(3, 2)),
    )
    .unwrap();
    let json = serde_json::to_string(&model).unwrap();
    let back: FittedModel = serde_json::from_str(&json).unwrap();
    assert_eq!(back, model);
    let (a, b) = (model.posterior().unwrap(), back.posterior().unwrap());
    let (fa, fb) = (a.factors()[0], b.factors()[0]);
    for j in 0..fa.ncols() {
        for i in 0..fa.nrows() {
            assert_eq!(fa[(i, j)].to_bits(), fb[(i, j)].to_bits());
        }
    }
    let x = points(2);
    assert_eq!(
        a.predict(task_id(&a, 2), &x, FULL).unwrap(),
        b.predict(task_id(&b, 2), &x, FULL).unwrap()
    );
    assert!(a.memory_bytes() >= 30 * 30 * 8);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let d = data(2, 6, 2, 7);
    let post = FittedModel::new(
        spec(ModelKind::Multitask, true),
        d,
        ModelHyperparameters::Shared(hyper(2, 2)),
    )
    .unwrap()
    .posterior()
    .unwrap();
    let opts = PredictOptions::default();
    // A task the model does not know has no id to predict.
    assert!(post.task("load2").is_none());
    assert!(matches!(
        post.predict(task_id(&post, 0), &[0.0, 0.0, 1.0], opts),
        Err(GpError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        post.predict(task_id(&post, 0), &[0.0, f64::NAN], opts),
        Err(GpError::NonFinite { .. })
    ));
    assert!(matches!(
        post.predict_attributes(&[1.0], &[0.0, 0.0], opts),
        Err(GpError::InvalidSpec { .. })
    ));
    let empty = post.predict(task_id(&post, 0), &[], opts).unwrap();
    assert!(empty.mean.is_empty());
    // Hyperparameters of the wrong shape or value.
    let d = data(2, 6, 2, 7);
    let mut h = hyper(2, 2);
    h.noise_variance = f64::NAN;
    assert!(matches!(
        FittedModel::new(
            spec(ModelKind::Multitask, true),
            d.clone(),
            ModelHyperparameters::Shared(h)
        ),
        Err(GpError::NonFinite { .. })
    ));
    assert!(
        FittedModel::new(
            spec(ModelKind::Independent, true),
            d,
            ModelHyperparameters::Shared(hyper(2, 2))
        )
        .is_err()
    );
}

/// At n = 1302 the kept `L⁻¹` spans many row blocks and is read by two threads (this one and a
/// helper); a small noise
/// makes `K` ill-conditioned. One-point predictions (through `L⁻¹`) equal the dense formulas and a
/// 40-point prediction of the same points (a triangular solve, no inverse).
#[test]
fn large_ill_conditioned_one_point_predictions_equal_the_dense_formulas() {
    let d = data(6, 217, 3, 5);
    let mut h = hyper(6, 3);
    h.noise_variance = 1e-6;
    let model = FittedModel::new(
        spec(ModelKind::Multitask, false),
        d.clone(),
        ModelHyperparameters::Shared(h.clone()),
    )
    .unwrap();
    let post = model.posterior_with(two_cores()).unwrap();
    let dense = Dense::new(&d, &h, 0.0);
    let x: Vec<f64> = (0..40 * 3).map(|i| (0.37 * i as f64 + 0.1) % 3.0).collect();
    let helper = HelperThread::start().unwrap();
    let opts = PredictOptions {
        split: helper_split(&helper),
        ..PredictOptions::default()
    };
    for task in [0, 4] {
        let batch = post.predict(task_id(&post, task), &x, opts).unwrap();
        let (m, v, _) = dense.predict(task, &rows(&x[..5 * 3], 3));
        for j in 0..5 {
            let one = post
                .predict(task_id(&post, task), &x[3 * j..3 * j + 3], opts)
                .unwrap();
            // The dense LU inverse carries the conditioning's error (~1e-7 here); the two factored
            // paths agree far more closely with each other.
            assert!((one.mean[0] - m[j]).abs() < 1e-6, "{task} {j}");
            assert!((one.latent_variance[0] - v[j]).abs() < 1e-7, "{task} {j}");
            assert!((one.mean[0] - batch.mean[j]).abs() < 1e-10);
            assert!((one.latent_variance[0] - batch.latent_variance[j]).abs() < 1e-11);
        }
    }
}

#[test]
fn a_prepared_posterior_predicts_exactly_what_an_unprepared_one_does() {
    let d = data(3, 12, 2, 1);
    let h = hyper(3, 2);
    let model = FittedModel::new(
        spec(ModelKind::Multitask, true),
        d,
        ModelHyperparameters::Shared(h),
    )
    .unwrap();
    let lazy = model.posterior().unwrap();
    let prepared = model.posterior().unwrap();
    assert!(!prepared.prepared(), "the kept inverse is made on demand");
    prepared.prepare();
    assert!(prepared.prepared());
    let one = PredictOptions {
        full_covariance: false,
        split: InverseSplit::Sequential,
    };
    let x = points(2);
    for task in 0..3 {
        // One point at a time: the path that uses the kept inverse.
        for point in x.chunks(2) {
            let a = lazy.predict(task_id(&lazy, task), point, one).unwrap();
            let b = prepared
                .predict(task_id(&prepared, task), point, one)
                .unwrap();
            assert_eq!((a.mean, a.latent_variance), (b.mean, b.latent_variance));
        }
    }
    assert!(lazy.prepared(), "a prediction of a few points makes it too");
}
