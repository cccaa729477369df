//! The shared battery: every data kernel × every task similarity × both objectives × both noise
//! models. Central finite differences of the objective gradient, `K(X) == K(X, X)`,
//! `diag == diag(K)`, and `K ⪰ 0`.

use faer::{Mat, Side};
use mtgp_gp::Parallelism;
use mtgp_gp::spec::{NoiseModel, Objective};
use mtgp_gp::testkit::Layout;
use mtgp_gp::testkit::covariance::{
    data_cross, diagonal, task_matrix, task_noise, train_covariance,
};
use mtgp_gp::testkit::gradients::{assert_gradient, finite_differences, test_theta};
use mtgp_gp::testkit::objective::{self, Workspace};
use mtgp_gp::testkit::synthetic::{
    KERNELS, NOISES, OBJECTIVES, battery_spec as spec, problem, similarities,
};
use mtgp_gp::testkit::two_cores;
use mtgp_gp::{Hyperparameters, ModelSpec, TrainingData};

/// 3 tasks; under per-task noise the last has 2 rows and borrows the shared noise.
fn battery_data(noise: NoiseModel) -> TrainingData {
    let data = problem(3, 14, 2, 11);
    if noise == NoiseModel::Shared {
        return data;
    }
    // Drop all but two rows of task 2.
    let keep: Vec<usize> = (0..data.len())
        .filter(|&i| data.tasks()[i] != 2 || i % 14 < 2)
        .collect();
    let x = keep.iter().flat_map(|&i| data.input(i).to_vec()).collect();
    let t = keep.iter().map(|&i| data.tasks()[i]).collect();
    let y = keep.iter().map(|&i| data.outputs()[i]).collect();
    TrainingData::new(
        x,
        2,
        t,
        y,
        data.task_names().to_vec(),
        data.task_attributes().to_vec(),
    )
    .unwrap()
}

fn each_case(mut check: impl FnMut(&str, &ModelSpec, &Layout, &TrainingData)) {
    for kernel in KERNELS {
        for noise in NOISES {
            let data = battery_data(noise);
            for (name, kind, similarity) in similarities(3) {
                for objective in OBJECTIVES {
                    let spec = spec(kind, kernel, similarity.clone(), noise, objective);
                    let layout = Layout::new(&spec, &data).unwrap();
                    let label = format!("{kernel:?}/{name}/{noise:?}/{objective:?}");
                    check(&label, &spec, &layout, &data);
                }
            }
        }
    }
}

#[test]
fn gradients_match_central_finite_differences() {
    let mut cases = 0;
    each_case(|label, spec, layout, data| {
        let theta = test_theta(layout, 5);
        let e = objective::evaluate(spec, layout, data, None, &theta, true).unwrap();
        assert!(e.value.is_finite(), "{label}");
        let fd = finite_differences(spec, layout, data, None, &theta, Parallelism::SEQUENTIAL);
        assert_gradient(label, &layout.names(), &e.gradient, &fd, 1e-5);
        cases += 1;
    });
    assert_eq!(cases, 3 * 2 * 8 * 2);
}

fn hyper(layout: &Layout) -> Hyperparameters {
    layout.from_theta(&test_theta(layout, 9))
}

/// Noise-free `K` from the public pieces: `K_t[t_i,t_j] · σ_f² k_x(x_i, x_j)`.
fn k_from_cross(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Mat<f64> {
    let kt = task_matrix(spec, data, h);
    let kx = data_cross(spec, h, data.inputs(), data.inputs(), data.dim());
    Mat::from_fn(data.len(), data.len(), |i, j| {
        kt[(data.tasks()[i], data.tasks()[j])] * kx[(i, j)]
    })
}

fn noise_free(spec: &ModelSpec, data: &TrainingData, h: &Hyperparameters) -> Mat<f64> {
    let mut k = train_covariance(spec, data, h);
    let noise = task_noise(spec, data, h);
    for (i, &t) in data.tasks().iter().enumerate() {
        k[(i, i)] -= noise[t];
    }
    k
}

#[test]
fn train_covariance_equals_cross_covariance_of_the_training_inputs() {
    each_case(|label, spec, layout, data| {
        if spec.objective != Objective::MarginalLikelihood {
            return;
        }
        let h = hyper(layout);
        let (k, c) = (noise_free(spec, data, &h), k_from_cross(spec, data, &h));
        let err = (&k - &c).norm_max();
        assert!(err <= 1e-12, "{label}: |K(X) − K(X,X)| = {err:e}");
        for i in 0..data.len() {
            for j in 0..data.len() {
                assert_eq!(k[(i, j)], k[(j, i)], "{label}: K symmetric");
            }
        }
    });
}

#[test]
fn diagonal_equals_diagonal_of_k() {
    each_case(|label, spec, layout, data| {
        if spec.objective != Objective::MarginalLikelihood {
            return;
        }
        let h = hyper(layout);
        let k = noise_free(spec, data, &h);
        for (i, d) in diagonal(spec, data, &h).iter().enumerate() {
            assert!(
                (d - k[(i, i)]).abs() <= 1e-12 * d.abs().max(1.0),
                "{label}: row {i}"
            );
        }
    });
}

#[test]
fn noise_free_covariance_is_positive_semidefinite() {
    each_case(|label, spec, layout, data| {
        if spec.objective != Objective::MarginalLikelihood {
            return;
        }
        let h = hyper(layout);
        let k = noise_free(spec, data, &h);
        let eig = k.self_adjoint_eigenvalues(Side::Lower).unwrap();
        let scale = eig.last().copied().unwrap_or(1.0).max(1.0);
        assert!(
            eig[0] >= -1e-10 * scale,
            "{label}: min eigenvalue {:e}",
            eig[0]
        );
    });
}

/// Large enough (n ≥ 700) for the two-thread paths of the `O(n²)` passes and faer's kernels.
#[test]
fn gradients_match_finite_differences_on_the_threaded_path() {
    let data = problem(3, 240, 2, 13);
    for objective in OBJECTIVES {
        let spec = spec(
            mtgp_gp::spec::ModelKind::Multitask,
            mtgp_gp::spec::DataKernel::Matern52,
            mtgp_gp::spec::TaskSimilarity::Features { dim: 1 },
            NoiseModel::PerTask,
            objective,
        );
        let layout = Layout::new(&spec, &data).unwrap();
        let mut theta = test_theta(&layout, 5);
        // Noise ≈ 0.05 keeps K well conditioned at this density of points.
        for (v, name) in theta.iter_mut().zip(layout.names()) {
            if name.contains("noise") {
                *v = 0.05_f64.ln();
            }
        }
        let mut workspace = Workspace::new(two_cores());
        let e = objective::evaluate_in(&mut workspace, &spec, &layout, &data, None, &theta, true)
            .unwrap();
        let fd = finite_differences(&spec, &layout, &data, None, &theta, two_cores());
        assert_gradient("threaded", &layout.names(), &e.gradient, &fd, 1e-5);
    }
}
