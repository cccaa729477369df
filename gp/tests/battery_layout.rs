//! The parameter layout: names per similarity, bounds, round trips, fixing, per-task noise.

use mtgp_gp::spec::{
    DataKernel, FreeFormParametrization, ModelKind, NoiseModel, Objective, TaskSimilarity,
};
use mtgp_gp::testkit::Layout;
use mtgp_gp::testkit::covariance::{task_noise, train_covariance};
use mtgp_gp::testkit::gradients::test_theta;
use mtgp_gp::testkit::synthetic::{NOISES, battery_spec as spec, problem, similarities};
use mtgp_gp::{GpError, Hyperparameters, TrainingData};

fn mll(
    kind: ModelKind,
    kernel: DataKernel,
    s: TaskSimilarity,
    noise: NoiseModel,
) -> mtgp_gp::ModelSpec {
    spec(kind, kernel, s, noise, Objective::MarginalLikelihood)
}

fn count(names: &[String], prefix: &str) -> usize {
    names.iter().filter(|n| n.starts_with(prefix)).count()
}

#[test]
fn entries_per_similarity() {
    let data = problem(4, 5, 3, 1);
    let expect = [
        ("features", "task_feature", 8),
        ("cholesky_full", "task_factor", 16),
        ("cholesky_rank1", "task_factor", 4),
        ("nearest_spd", "task_covariance_raw", 10),
        ("descriptors", "log_descriptor_lengthscale", 1),
        ("descriptors_extra", "task_feature", 4),
        ("fixed_features", "task_feature", 0),
        ("pooled", "task_", 0),
    ];
    for ((name, kind, s), (expected_name, prefix, n)) in similarities(4).into_iter().zip(expect) {
        assert_eq!(name, expected_name);
        let layout =
            Layout::new(&mll(kind, DataKernel::SeArd, s, NoiseModel::Shared), &data).unwrap();
        let names = layout.names();
        assert_eq!(count(&names, prefix), n, "{name}: {names:?}");
        assert_eq!(count(&names, "log_lengthscale"), 3);
        assert_eq!(count(&names, "log_signal_variance"), 1);
        assert_eq!(count(&names, "log_noise_variance"), 1);
        if name.starts_with("cholesky") {
            assert_eq!(count(&names, "log_task_diagonal"), 4);
        }
    }
    let se = Layout::new(
        &mll(
            ModelKind::Pooled,
            DataKernel::Se,
            TaskSimilarity::Features { dim: 2 },
            NoiseModel::Shared,
        ),
        &data,
    )
    .unwrap();
    assert_eq!(
        se.names(),
        [
            "log_signal_variance",
            "log_lengthscale[0]",
            "log_noise_variance"
        ]
    );
}

#[test]
fn bounds_are_finite_and_contain_the_defaults() {
    let data = problem(3, 5, 2, 2);
    for (name, kind, s) in similarities(3) {
        for noise in NOISES {
            let layout =
                Layout::new(&mll(kind, DataKernel::Matern52, s.clone(), noise), &data).unwrap();
            let theta = layout.to_theta(&layout.default_hyperparameters()).unwrap();
            for ((lo, hi), (v, n)) in layout.bounds().iter().zip(theta.iter().zip(layout.names())) {
                assert!(lo.is_finite() && hi.is_finite() && lo < hi, "{name}: {n}");
                assert!(lo <= v && v <= hi, "{name}: {n} = {v} outside [{lo}, {hi}]");
            }
        }
    }
}

fn close(a: &Hyperparameters, b: &Hyperparameters, tol: f64) -> bool {
    let flat = |h: &Hyperparameters| -> Vec<f64> {
        let mut v = vec![h.signal_variance, h.noise_variance];
        v.extend(&h.lengthscales);
        v.extend(h.task_noise_variances.iter().flatten());
        v.extend(h.task_features.iter().flatten().flatten());
        v.extend(h.task_covariance.iter().flatten().flatten());
        v.extend(h.descriptor_lengthscales.iter().flatten());
        v
    };
    let (x, y) = (flat(a), flat(b));
    x.len() == y.len()
        && x.iter()
            .zip(&y)
            .all(|(p, q)| (p - q).abs() <= tol * q.abs().max(1.0))
}

#[test]
fn hyperparameters_round_trip_through_theta() {
    let data = problem(3, 6, 2, 3);
    for (name, kind, s) in similarities(3) {
        if name == "cholesky_rank1" {
            continue; // a rank-1 W cannot hold every B; checked below
        }
        for noise in NOISES {
            let layout =
                Layout::new(&mll(kind, DataKernel::SeArd, s.clone(), noise), &data).unwrap();
            let h = layout.from_theta(&test_theta(&layout, 4));
            let back = layout.from_theta(&layout.to_theta(&h).unwrap());
            assert!(
                close(&back, &h, 1e-10),
                "{name}/{noise:?}:\n{h:?}\n{back:?}"
            );
        }
    }
    // Rank 1: B = wwᵀ + diag κ survives as the nearest such matrix: same diagonal.
    let layout = Layout::new(
        &mll(
            ModelKind::Multitask,
            DataKernel::Se,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::Cholesky { rank: Some(1) },
            },
            NoiseModel::Shared,
        ),
        &data,
    )
    .unwrap();
    let mut h = layout.default_hyperparameters();
    h.task_covariance = Some(vec![
        vec![2.0, 0.3, 0.1],
        vec![0.3, 1.0, 0.2],
        vec![0.1, 0.2, 0.5],
    ]);
    let b = layout
        .from_theta(&layout.to_theta(&h).unwrap())
        .task_covariance
        .unwrap();
    let given = h.task_covariance.unwrap();
    for (p, row) in b.iter().enumerate() {
        assert!((row[p] - given[p][p]).abs() < 1e-12);
    }
}

#[test]
fn fixing_and_freeing_entries() {
    let data = problem(3, 6, 2, 5);
    let spec = mll(
        ModelKind::Multitask,
        DataKernel::SeArd,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
    );
    let mut layout = Layout::new(&spec, &data).unwrap();
    let all = layout.len();
    let mut h = layout.default_hyperparameters();
    h.lengthscales = vec![0.3, 2.0];
    layout.set_values(&h).unwrap();
    assert_eq!(layout.fix("log_lengthscale").unwrap(), 2);
    assert_eq!(layout.fix("task_feature[1]").unwrap(), 2);
    assert_eq!(layout.len(), all - 4);
    assert!(
        !layout
            .names()
            .iter()
            .any(|n| n.starts_with("log_lengthscale"))
    );
    let theta = layout.to_theta(&layout.default_hyperparameters()).unwrap();
    let got = layout.from_theta(&theta);
    assert!((got.lengthscales[0] - 0.3).abs() < 1e-14 && (got.lengthscales[1] - 2.0).abs() < 1e-14);
    assert!(matches!(
        layout.fix("no_such_thing"),
        Err(GpError::InvalidSpec { .. })
    ));
    assert_eq!(layout.free("log_lengthscale[1]").unwrap(), 1);
    assert_eq!(layout.len(), all - 3);
    // fixed_features: the given features, no free task entries.
    let features = vec![vec![0.0, 1.0], vec![0.5, -0.5], vec![2.0, 0.0]];
    let fixed = mll(
        ModelKind::Multitask,
        DataKernel::SeArd,
        TaskSimilarity::FixedFeatures {
            features: features.clone(),
        },
        NoiseModel::Shared,
    );
    let layout = Layout::new(&fixed, &data).unwrap();
    assert_eq!(layout.len(), 4);
    assert_eq!(layout.all_names().len(), 10);
    let h = layout.from_theta(&layout.to_theta(&layout.default_hyperparameters()).unwrap());
    assert_eq!(h.task_features.unwrap(), features);
}

fn with_rows(data: &TrainingData, per_task: &[usize]) -> TrainingData {
    let mut seen = vec![0; data.task_count()];
    let keep: Vec<usize> = (0..data.len())
        .filter(|&i| {
            let t = data.tasks()[i];
            seen[t] += 1;
            seen[t] <= per_task[t]
        })
        .collect();
    TrainingData::new(
        keep.iter().flat_map(|&i| data.input(i).to_vec()).collect(),
        data.dim(),
        keep.iter().map(|&i| data.tasks()[i]).collect(),
        keep.iter().map(|&i| data.outputs()[i]).collect(),
        data.task_names().to_vec(),
        data.task_attributes().to_vec(),
    )
    .unwrap()
}

#[test]
fn per_task_noise_borrows_the_shared_estimate_for_small_tasks() {
    let data = with_rows(&problem(3, 8, 1, 6), &[8, 8, 2]);
    let spec = mll(
        ModelKind::Multitask,
        DataKernel::Se,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::PerTask,
    );
    let layout = Layout::new(&spec, &data).unwrap();
    let names = layout.names();
    assert!(names.contains(&"log_noise_variance".to_string()));
    assert_eq!(count(&names, "log_task_noise_variance"), 2);
    assert!(!names.contains(&"log_task_noise_variance[2]".to_string()));
    let mut h = layout.default_hyperparameters();
    h.noise_variance = 0.3;
    h.task_noise_variances = Some(vec![0.01, 0.02, 0.9]);
    let h = layout.from_theta(&layout.to_theta(&h).unwrap());
    let noise = task_noise(&spec, &data, &h);
    for (got, want) in noise.iter().zip([0.01, 0.02, 0.3]) {
        assert!((got - want).abs() < 1e-14, "{noise:?}");
    }
    let k = train_covariance(&spec, &data, &h);
    for i in 0..data.len() {
        let expect = h.signal_variance + [0.01, 0.02, 0.3][data.tasks()[i]];
        assert!((k[(i, i)] - expect).abs() < 1e-12, "row {i}");
    }
    // No small task: no shared noise entry; the report is the geometric mean.
    let big = with_rows(&problem(2, 6, 1, 6), &[6, 6]);
    let layout = Layout::new(&spec, &big).unwrap();
    assert!(!layout.names().contains(&"log_noise_variance".to_string()));
    let mut h = layout.default_hyperparameters();
    h.task_noise_variances = Some(vec![0.01, 0.04]);
    let h = layout.from_theta(&layout.to_theta(&h).unwrap());
    assert!((h.noise_variance - 0.02).abs() < 1e-12);
}

#[test]
fn specs_the_data_cannot_support_are_errors() {
    let data = problem(3, 4, 1, 7);
    let no_attrs = TrainingData::new(
        data.inputs().to_vec(),
        1,
        data.tasks().to_vec(),
        data.outputs().to_vec(),
        data.task_names().to_vec(),
        vec![],
    )
    .unwrap();
    let d = TaskSimilarity::Descriptors { extra_features: 0 };
    let s = mll(ModelKind::Multitask, DataKernel::Se, d, NoiseModel::Shared);
    assert!(matches!(
        Layout::new(&s, &no_attrs),
        Err(GpError::InvalidSpec { .. })
    ));
    let rank = TaskSimilarity::FreeForm {
        parametrization: FreeFormParametrization::Cholesky { rank: Some(4) },
    };
    let s = mll(
        ModelKind::Multitask,
        DataKernel::Se,
        rank,
        NoiseModel::Shared,
    );
    assert!(matches!(
        Layout::new(&s, &data),
        Err(GpError::InvalidSpec { .. })
    ));
    let fixed = TaskSimilarity::FixedFeatures {
        features: vec![vec![0.0]; 2],
    };
    let s = mll(
        ModelKind::Multitask,
        DataKernel::Se,
        fixed,
        NoiseModel::Shared,
    );
    assert!(matches!(
        Layout::new(&s, &data),
        Err(GpError::DimensionMismatch { .. })
    ));
    let s = mll(
        ModelKind::Multitask,
        DataKernel::SeArd,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
    );
    let layout = Layout::new(&s, &data).unwrap();
    let mut h = layout.default_hyperparameters();
    h.signal_variance = -1.0;
    assert!(matches!(
        layout.to_theta(&h),
        Err(GpError::InvalidSpec { .. })
    ));
    h.signal_variance = 1.0;
    h.lengthscales = vec![1.0, 2.0];
    assert!(matches!(
        layout.to_theta(&h),
        Err(GpError::DimensionMismatch { .. })
    ));
    h.lengthscales = vec![1.0];
    h.task_features = Some(vec![vec![0.0, f64::NAN]; 3]);
    assert!(matches!(
        layout.to_theta(&h),
        Err(GpError::NonFinite { .. })
    ));
}
