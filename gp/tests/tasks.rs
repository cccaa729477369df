//! Task-level behaviour: zero-shot prediction from attributes (`descriptors`), per-task noise,
//! and the task inspection accessors.

use mtgp_gp::InverseSplit;
use mtgp_gp::spec::{ModelKind, NoiseModel, TaskSimilarity};
use mtgp_gp::testkit::dense::max_diff;
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec as spec};
use mtgp_gp::testkit::task_id;
use mtgp_gp::{
    AdaptOptions, FittedModel, Hyperparameters, ModelHyperparameters, NewTask, PredictOptions,
    TrainingData,
};

const OPTS: PredictOptions = PredictOptions {
    full_covariance: false,
    split: InverseSplit::Sequential,
};

fn descriptors_model(d: TrainingData) -> FittedModel {
    let mut s = spec(ModelKind::Multitask, true);
    s.task_similarity = TaskSimilarity::Descriptors { extra_features: 0 };
    let h = Hyperparameters {
        task_features: None,
        descriptor_lengthscales: Some(vec![150.0]),
        ..hyper(3, 2)
    };
    FittedModel::new(s, d, ModelHyperparameters::Shared(h)).unwrap()
}

#[test]
fn descriptors_predict_an_unseen_task_from_its_attributes() {
    let post = descriptors_model(data(3, 10, 2, 12)).posterior().unwrap();
    let x = [0.5, 1.0, 2.0, 2.5];
    // A task's own attributes give that task's prediction.
    let known = post.predict(task_id(&post, 1), &x, OPTS).unwrap();
    let same = post.predict_attributes(&[100.0], &x, OPTS).unwrap();
    assert!(max_diff(&known.mean, &same.mean) < 1e-12);
    assert!(max_diff(&known.noisy_variance, &same.noisy_variance) < 1e-12);
    // Far from every known attribute: the prior (mean μ_y, variance σ_f²) in original units.
    let far = post.predict_attributes(&[1e5], &x, OPTS).unwrap();
    let mean = post.model().normalization().output_mean;
    assert!(far.mean.iter().all(|m| (m - mean).abs() < 1e-9));
    assert!(far.latent_variance.iter().all(|v| (v - 1.7).abs() < 1e-9));
    // In between, the similarity is exp(−½ (Δ/ρ)²) of the attributes.
    let s = post.model().task_similarity();
    assert!((s[0][1] - (-0.5f64 * (100.0f64 / 150.0).powi(2)).exp()).abs() < 1e-12);
    assert!(
        post.predict_attributes(&[1.0, 2.0], &x, OPTS).is_err(),
        "attribute count is checked"
    );
}

#[test]
fn a_descriptors_task_without_rows_is_predicted_and_can_be_adapted_to() {
    let d = data(3, 10, 2, 13);
    let keep: Vec<usize> = (0..d.len()).filter(|&i| d.tasks()[i] != 2).collect();
    let without = TrainingData::new(
        keep.iter().flat_map(|&i| d.input(i).to_vec()).collect(),
        2,
        keep.iter().map(|&i| d.tasks()[i]).collect(),
        keep.iter().map(|&i| d.outputs()[i]).collect(),
        d.task_names().to_vec(),
        d.task_attributes().to_vec(),
    )
    .unwrap();
    let post = descriptors_model(without).posterior().unwrap();
    let x = [1.0, 1.0];
    let a = post.predict(task_id(&post, 2), &x, OPTS).unwrap();
    let b = post.predict_attributes(&[200.0], &x, OPTS).unwrap();
    assert!(max_diff(&a.mean, &b.mean) < 1e-12);
    // A new load by its attributes: nothing to optimize, the factor is extended.
    let task = NewTask {
        name: "heavy".into(),
        attributes: vec![300.0],
        inputs: vec![0.5, 0.5, 2.0, 2.0],
        outputs: vec![6.0, 4.5],
    };
    let child = post.adapt(task, AdaptOptions::default()).unwrap();
    assert_eq!(child.report.starts, 0);
    let rebuilt = child.model.posterior().unwrap();
    let p = child
        .posterior
        .predict(task_id(&child.posterior, 3), &x, OPTS)
        .unwrap();
    let q = rebuilt.predict(task_id(&rebuilt, 3), &x, OPTS).unwrap();
    assert!(max_diff(&p.mean, &q.mean) < 1e-8);
    assert!(max_diff(&p.noisy_variance, &q.noisy_variance) < 1e-8);
    assert_eq!(child.model.data().task_attributes()[3], vec![300.0]);
}

#[test]
fn per_task_noise_is_each_tasks_own_and_few_rows_borrow_the_shared_one() {
    // Task 2 has 2 rows (< 3): it uses the shared noise until conditioning brings it to 4.
    let d = data(3, 8, 1, 14);
    let keep: Vec<usize> = (0..d.len())
        .filter(|&i| d.tasks()[i] != 2 || i % 8 < 2)
        .collect();
    let d = TrainingData::new(
        keep.iter().map(|&i| d.inputs()[i]).collect(),
        1,
        keep.iter().map(|&i| d.tasks()[i]).collect(),
        keep.iter().map(|&i| d.outputs()[i]).collect(),
        d.task_names().to_vec(),
        vec![],
    )
    .unwrap();
    let mut s = spec(ModelKind::Multitask, false);
    s.noise = NoiseModel::PerTask;
    let h = Hyperparameters {
        task_noise_variances: Some(vec![0.01, 0.05, 0.2]),
        ..hyper(3, 1)
    };
    let post = FittedModel::new(s, d, ModelHyperparameters::Shared(h.clone()))
        .unwrap()
        .posterior()
        .unwrap();
    let x = [0.7, 2.2];
    for (t, noise) in [(0, 0.01), (1, 0.05), (2, h.noise_variance)] {
        let p = post.predict(task_id(&post, t), &x, OPTS).unwrap();
        for (n, l) in p.noisy_variance.iter().zip(&p.latent_variance) {
            assert!((n - l - noise).abs() < 1e-12, "{t}");
        }
    }
    let child = post
        .condition(task_id(&post, 2), &[0.1, 2.9], &[5.0, 6.5])
        .unwrap();
    let p = child
        .posterior
        .predict(task_id(&child.posterior, 2), &x, OPTS)
        .unwrap();
    assert!((p.noisy_variance[0] - p.latent_variance[0] - 0.2).abs() < 1e-12);
    let rebuilt = child.model.posterior().unwrap();
    let q = rebuilt.predict(task_id(&rebuilt, 2), &x, OPTS).unwrap();
    assert!(max_diff(&p.mean, &q.mean) < 1e-10);
}

#[test]
fn task_features_and_similarity_are_reported() {
    let model = FittedModel::new(
        spec(ModelKind::Multitask, true),
        data(3, 6, 2, 15),
        ModelHyperparameters::Shared(hyper(3, 2)),
    )
    .unwrap();
    let f = model.task_features().unwrap();
    assert_eq!(f, hyper(3, 2).task_features.unwrap());
    let s = model.task_similarity();
    for p in 0..3 {
        for q in 0..3 {
            let d2: f64 = f[p].iter().zip(&f[q]).map(|(a, b)| (a - b).powi(2)).sum();
            assert!((s[p][q] - (-0.5 * d2).exp()).abs() < 1e-14);
        }
    }
    let pooled = FittedModel::new(
        spec(ModelKind::Pooled, true),
        data(3, 6, 2, 15),
        ModelHyperparameters::Shared(Hyperparameters {
            task_features: None,
            ..hyper(3, 2)
        }),
    )
    .unwrap();
    assert!(pooled.task_features().is_none());
    assert_eq!(pooled.task_similarity(), vec![vec![1.0; 3]; 3]);
}

#[test]
fn a_model_with_frozen_features_adapts_a_new_task() {
    let d = data(3, 10, 2, 16);
    let mut s = spec(ModelKind::Multitask, true);
    let frozen = hyper(3, 2).task_features.unwrap();
    s.task_similarity = TaskSimilarity::FixedFeatures {
        features: frozen.clone(),
    };
    let h = Hyperparameters {
        task_features: None,
        ..hyper(3, 2)
    };
    let post = FittedModel::new(s, d, ModelHyperparameters::Shared(h))
        .unwrap()
        .posterior()
        .unwrap();
    let task = NewTask {
        name: "new".into(),
        attributes: vec![],
        inputs: vec![0.5, 0.5, 2.0, 2.0, 1.0, 2.5],
        outputs: vec![6.0, 4.5, 5.0],
    };
    let child = post.adapt(task, AdaptOptions::default()).unwrap();
    let features = child.model.task_features().unwrap();
    assert_eq!(features.len(), 4);
    assert_eq!(&features[..3], &frozen[..]);
    let x = [1.5, 1.5];
    let p = child
        .posterior
        .predict(task_id(&child.posterior, 3), &x, OPTS)
        .unwrap();
    let rebuilt = child.model.posterior().unwrap();
    let q = rebuilt.predict(task_id(&rebuilt, 3), &x, OPTS).unwrap();
    assert!(max_diff(&p.mean, &q.mean) < 1e-8);
    assert!(max_diff(&p.noisy_variance, &q.noisy_variance) < 1e-8);
    // The child adapts again: a fifth task.
    let again = NewTask {
        name: "newer".into(),
        attributes: vec![],
        inputs: vec![2.5, 0.5],
        outputs: vec![5.5],
    };
    let grandchild = child
        .posterior
        .adapt(again, AdaptOptions::default())
        .unwrap();
    assert_eq!(grandchild.model.task_features().unwrap().len(), 5);
}

#[test]
fn a_posterior_can_be_shared_between_threads() {
    fn shareable<T: Send + Sync>() {}
    shareable::<mtgp_gp::Posterior>();
    shareable::<FittedModel>();
}
