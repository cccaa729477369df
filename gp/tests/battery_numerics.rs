//! Nearest-SPD projection, the jitter ladder and its failure, and invalid evaluations.

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Par, Side, mat};
use mtgp_gp::Parallelism;
use mtgp_gp::spec::{
    DataKernel, FreeFormParametrization, ModelKind, NoiseModel, Objective, TaskSimilarity,
};
use mtgp_gp::testkit::Layout;
use mtgp_gp::testkit::covariance::{JITTER_START, cholesky, train_covariance};
use mtgp_gp::testkit::gradients::{assert_gradient, finite_differences};
use mtgp_gp::testkit::objective;
use mtgp_gp::testkit::synthetic::{OBJECTIVES, battery_spec as spec, problem};
use mtgp_gp::testkit::{NEAREST_SPD_FLOOR, nearest_spd};
use mtgp_gp::{GpError, TrainingData};

/// Higham (1988): `X = (B + H)/2` with `H` the symmetric polar factor of `B = UH`; the
/// orthogonal factor by Newton's iteration `U ← ½(U + U⁻ᵀ)` (no eigendecomposition).
fn higham(b: &Mat<f64>) -> Mat<f64> {
    let mut u = b.clone();
    for _ in 0..100 {
        let inv_t = u.partial_piv_lu().inverse().transpose().to_owned();
        u = Mat::from_fn(b.nrows(), b.ncols(), |i, j| {
            0.5 * (u[(i, j)] + inv_t[(i, j)])
        });
    }
    let h = u.transpose() * b;
    Mat::from_fn(b.nrows(), b.ncols(), |i, j| {
        0.5 * (b[(i, j)] + 0.5 * (h[(i, j)] + h[(j, i)]))
    })
}

#[test]
fn nearest_spd_matches_higham_on_known_examples() {
    // Eigenvalues 3 and −1: the projection keeps 3·vvᵀ with v = (1, 1)/√2.
    let a = mat![[1.0, 2.0], [2.0, 1.0]];
    let x = nearest_spd(a.as_ref(), 0.0).unwrap();
    assert!((&x - mat![[1.5, 1.5], [1.5, 1.5]]).norm_max() < 1e-14);
    let b = mat![
        [2.0, -1.0, 0.5, 1.5],
        [-1.0, 0.5, 2.0, 0.0],
        [0.5, 2.0, -1.0, 0.3],
        [1.5, 0.0, 0.3, 1.0]
    ];
    let err = (nearest_spd(b.as_ref(), 0.0).unwrap() - higham(&b)).norm_max();
    assert!(err < 1e-12, "against Newton polar: {err:e}");
}

#[test]
fn nearest_spd_is_spd_and_leaves_spd_input_alone() {
    let b = mat![[1.0, 3.0, 0.0], [3.0, 1.0, -2.0], [0.0, -2.0, 0.2]];
    let x = nearest_spd(b.as_ref(), NEAREST_SPD_FLOOR).unwrap();
    let eig = x.self_adjoint_eigenvalues(Side::Lower).unwrap();
    assert!(
        eig[0] >= NEAREST_SPD_FLOOR * (1.0 - 1e-6),
        "min eigenvalue {:e}",
        eig[0]
    );
    assert!(x.llt(Side::Lower).is_ok());
    let spd = mat![[2.0, 0.5, 0.1], [0.5, 1.0, 0.2], [0.1, 0.2, 0.7]];
    let same = nearest_spd(spd.as_ref(), NEAREST_SPD_FLOOR).unwrap();
    assert!((&same - &spd).norm_max() < 1e-14);
}

#[test]
fn nearest_spd_gradient_through_an_active_projection() {
    let data = problem(3, 10, 1, 2);
    for objective in OBJECTIVES {
        let spec = spec(
            ModelKind::Multitask,
            DataKernel::Se,
            TaskSimilarity::FreeForm {
                parametrization: FreeFormParametrization::NearestSpd,
            },
            NoiseModel::Shared,
            objective,
        );
        let layout = Layout::new(&spec, &data).unwrap();
        let mut h = layout.default_hyperparameters();
        // Indefinite raw entries (eigenvalues ≈ 2.4, 0.9, −0.7): the projection clips one.
        h.task_covariance = Some(vec![
            vec![1.0, 0.9, -0.6],
            vec![0.9, 1.0, 0.8],
            vec![-0.6, 0.8, 0.6],
        ]);
        let theta = layout.to_theta(&h).unwrap();
        let b = layout.from_theta(&theta).task_covariance.unwrap();
        let b = Mat::from_fn(3, 3, |i, j| b[i][j]);
        let eig = b.self_adjoint_eigenvalues(Side::Lower).unwrap();
        assert!(
            (eig[0] - NEAREST_SPD_FLOOR).abs() < 1e-12,
            "projection is active"
        );
        let e = objective::evaluate(&spec, &layout, &data, None, &theta, true).unwrap();
        let fd = finite_differences(&spec, &layout, &data, None, &theta, Parallelism::SEQUENTIAL);
        assert_gradient(
            "active nearest_spd",
            &layout.names(),
            &e.gradient,
            &fd,
            1e-5,
        );
    }
}

fn duplicated_rows() -> TrainingData {
    let x = vec![0.1, 0.1, 0.5, 0.5, 0.9, 0.9];
    let y = vec![0.2, 0.2, 0.4, 0.4, -0.1, -0.1];
    TrainingData::new(x, 1, vec![0; 6], y, vec!["a".into()], vec![]).unwrap()
}

#[test]
fn jitter_ladder_recovers_from_a_singular_covariance() {
    let data = duplicated_rows();
    let spec = spec(
        ModelKind::Pooled,
        DataKernel::Se,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::MarginalLikelihood,
    );
    let layout = Layout::new(&spec, &data).unwrap();
    let mut h = layout.default_hyperparameters();
    h.noise_variance = 0.0; // duplicate rows and no noise: rank 3 of 6
    let k = train_covariance(&spec, &data, &h);
    assert!(k.llt(Side::Lower).is_err(), "plain Cholesky fails");
    let f = cholesky(&k, Par::Seq).unwrap();
    assert!(
        f.jitter >= JITTER_START && f.jitter <= 1e-2,
        "jitter {:e}",
        f.jitter
    );
    let mut shifted = k.clone();
    for i in 0..6 {
        shifted[(i, i)] += f.jitter;
    }
    let err = (&f.l * f.l.transpose() - &shifted).norm_max();
    assert!(err < 1e-12, "L Lᵀ = K + jitter·I: {err:e}");
    for i in 0..6 {
        for j in i + 1..6 {
            assert_eq!(f.l[(i, j)], 0.0, "upper triangle is zero");
        }
    }
    // Through the objective: noise far below the bounds (θ is not clamped), so K is as singular
    // as above; the jitter is reported and the value and gradient stay finite.
    h.noise_variance = 1e-3;
    let mut theta = layout.to_theta(&h).unwrap();
    let noise_at = layout
        .names()
        .iter()
        .position(|n| n == "log_noise_variance")
        .unwrap();
    theta[noise_at] = 1e-300_f64.ln();
    let tiny = layout.from_theta(&theta);
    assert!(
        train_covariance(&spec, &data, &tiny)
            .llt(Side::Lower)
            .is_err()
    );
    let e = objective::evaluate(&spec, &layout, &data, None, &theta, true).unwrap();
    assert!(e.jitter > 0.0 && e.value.is_finite(), "{e:?}");
    assert!(e.gradient.iter().all(|g| g.is_finite()));
}

#[test]
fn errors_when_even_the_ladder_fails() {
    let indefinite = mat![[1.0, 0.0], [0.0, -1.0]];
    assert!(
        matches!(cholesky(&indefinite, Par::Seq), Err(GpError::NotPositiveDefinite { jitter }) if jitter > 0.0)
    );
    let nan = mat![[1.0, f64::NAN], [f64::NAN, 1.0]];
    assert!(matches!(
        cholesky(&nan, Par::Seq),
        Err(GpError::NotPositiveDefinite { .. })
    ));
}

#[test]
fn evaluate_rejects_bad_theta_and_folds() {
    let data = problem(2, 6, 1, 1);
    let spec = spec(
        ModelKind::Multitask,
        DataKernel::Se,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::CrossValidation { folds: 2 },
    );
    let layout = Layout::new(&spec, &data).unwrap();
    let mut theta = layout.to_theta(&layout.default_hyperparameters()).unwrap();
    let short = &theta[1..];
    assert!(matches!(
        objective::evaluate(&spec, &layout, &data, None, short, true),
        Err(GpError::DimensionMismatch { .. })
    ));
    let folds = vec![0; 3];
    assert!(matches!(
        objective::evaluate(&spec, &layout, &data, Some(&folds), &theta, true),
        Err(GpError::DimensionMismatch { .. })
    ));
    theta[0] = f64::NAN;
    assert!(matches!(
        objective::evaluate(&spec, &layout, &data, None, &theta, true),
        Err(GpError::NonFinite { .. })
    ));
}
