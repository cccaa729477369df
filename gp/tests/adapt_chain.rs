//! A chain of children (adapt, then condition the child, then adapt the grandchild) predicts as
//! models built from scratch on all their rows: each child's factor borders its parent's, and
//! every path through the border (solves for many points, the log-determinant, the inverse for a
//! few points, a further adaptation) must give what a dense factor gives.

use mtgp_gp::spec::ModelKind;
use mtgp_gp::testkit::dense::max_diff;
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec as spec};
use mtgp_gp::testkit::task_id;
use mtgp_gp::{
    AdaptOptions, FittedModel, Hyperparameters, ModelHyperparameters, NewTask, Posterior,
    PredictOptions, TrainingData,
};

/// Rows of task `t` of `all`, from the `skip`-th, `take` of them: inputs and outputs.
fn rows_of(all: &TrainingData, t: usize, skip: usize, take: usize) -> (Vec<f64>, Vec<f64>) {
    let idx: Vec<usize> = (0..all.len())
        .filter(|&i| all.tasks()[i] == t)
        .skip(skip)
        .take(take)
        .collect();
    (
        idx.iter().flat_map(|&i| all.input(i).to_vec()).collect(),
        idx.iter().map(|&i| all.outputs()[i]).collect(),
    )
}

/// A model on exactly `model`'s rows and hyperparameters, factored from scratch.
fn rebuilt_from_scratch(model: &FittedModel, features: Vec<Vec<f64>>) -> Posterior {
    let mut h: Hyperparameters = hyper(features.len(), 2);
    h.task_features = Some(features);
    FittedModel::new(
        spec(ModelKind::Multitask, false),
        model.data().clone(),
        ModelHyperparameters::Shared(h),
    )
    .unwrap()
    .posterior()
    .unwrap()
}

/// Predictions of every task at 40 points (the triangular-solve path) and at 2 points (the
/// inverse path) agree with `fresh`, and so does the log marginal likelihood.
fn assert_predicts_as(post: &Posterior, fresh: &Posterior, label: &str) {
    let many: Vec<f64> = (0..80).map(|i| 0.04 * i as f64).collect();
    let few = [0.7, 1.9, 2.2, 0.4];
    let opts = PredictOptions::default();
    // Many points first: no dense factor is assembled on this path.
    for x in [&many[..], &few[..]] {
        for t in 0..post.model().data().task_count() {
            let p = post.predict(task_id(post, t), x, opts).unwrap();
            let q = fresh.predict(task_id(fresh, t), x, opts).unwrap();
            assert!(max_diff(&p.mean, &q.mean) < 1e-8, "{label}: mean, task {t}");
            assert!(
                max_diff(&p.latent_variance, &q.latent_variance) < 1e-8,
                "{label}: variance, task {t}"
            );
        }
    }
    let (a, b) = (
        post.log_marginal_likelihood(),
        fresh.log_marginal_likelihood(),
    );
    assert!(
        (a - b).abs() < 1e-8 * b.abs().max(1.0),
        "{label}: {a} vs {b}"
    );
}

#[test]
fn a_chain_of_children_predicts_as_models_built_from_scratch() {
    let all = data(5, 12, 2, 41);
    let parent_rows: Vec<usize> = (0..all.len()).filter(|&i| all.tasks()[i] < 3).collect();
    let parent_data = TrainingData::new(
        parent_rows
            .iter()
            .flat_map(|&i| all.input(i).to_vec())
            .collect(),
        2,
        parent_rows.iter().map(|&i| all.tasks()[i]).collect(),
        parent_rows.iter().map(|&i| all.outputs()[i]).collect(),
        all.task_names()[..3].to_vec(),
        vec![],
    )
    .unwrap();
    let parent = FittedModel::new(
        spec(ModelKind::Multitask, false),
        parent_data,
        ModelHyperparameters::Shared(hyper(3, 2)),
    )
    .unwrap()
    .posterior()
    .unwrap();

    let new_task = |name: &str, (inputs, outputs): (Vec<f64>, Vec<f64>)| NewTask {
        name: name.into(),
        attributes: vec![],
        inputs,
        outputs,
    };
    let child = parent
        .adapt(
            new_task("a", rows_of(&all, 3, 0, 4)),
            AdaptOptions::default(),
        )
        .unwrap();
    let features = child.model.task_features().unwrap();
    assert_predicts_as(
        &child.posterior,
        &rebuilt_from_scratch(&child.model, features.clone()),
        "child",
    );

    // Conditioning the child on more rows of its new task borders the child's factor in turn.
    let (x, y) = rows_of(&all, 3, 4, 3);
    let conditioned = child
        .posterior
        .condition(task_id(&child.posterior, 3), &x, &y)
        .unwrap();
    assert_eq!(conditioned.model.data().len(), 36 + 7);
    assert_predicts_as(
        &conditioned.posterior,
        &rebuilt_from_scratch(&conditioned.model, features),
        "conditioned child",
    );

    // Adapting the grandchild to another task reads the bordered factors as dense ones.
    let grandchild = conditioned
        .posterior
        .adapt(
            new_task("b", rows_of(&all, 4, 0, 5)),
            AdaptOptions::default(),
        )
        .unwrap();
    let features = grandchild.model.task_features().unwrap();
    assert_eq!(features.len(), 5);
    assert_predicts_as(
        &grandchild.posterior,
        &rebuilt_from_scratch(&grandchild.model, features),
        "grandchild",
    );
}
