//! Finite-difference check of the marginal likelihood gradient (the first kernels).

mod common;

use common::*;
use mtgp_gp::objective;
use mtgp_gp::params::Layout;
use mtgp_gp::spec::{DataKernel, ModelKind, NoiseModel, Objective, TaskSimilarity};

#[test]
fn mll_gradient_matches_finite_differences_se_ard_features() {
    let data = problem(3, 12, 2, 1);
    let spec = spec(
        ModelKind::Multitask,
        DataKernel::SeArd,
        TaskSimilarity::Features { dim: 2 },
        NoiseModel::Shared,
        Objective::MarginalLikelihood,
    );
    let layout = Layout::new(&spec, &data).unwrap();
    let theta = test_theta(&layout, 3);
    let e = objective::evaluate(&spec, &layout, &data, None, &theta, true).unwrap();
    let fd = finite_differences(&spec, &layout, &data, None, &theta);
    assert_gradient(
        "se_ard/features/mll",
        &layout.names(),
        &e.gradient,
        &fd,
        1e-5,
    );
}
