//! Task features shared by several outputs: the joint objective is the outputs' objectives summed,
//! each with the shared features in place of its own (value and gradient, against each output
//! evaluated alone and against finite differences); one output alone is today's model; a joint fit
//! gives every output the same features and an optimum no start of it beats; a shared adaptation
//! fits the new task's features once, on the sum of the outputs' conditional likelihoods.

use std::sync::atomic::AtomicBool;

use mtgp_gp::spec::{ModelKind, Objective, TaskSimilarity};
use mtgp_gp::testkit::adapt::parent_and_new_with;
use mtgp_gp::testkit::gradients::{assert_gradient, test_theta};
use mtgp_gp::testkit::objective::{Workspace, evaluate};
use mtgp_gp::testkit::synthetic::{data, hyper, model_spec};
use mtgp_gp::testkit::{Layout, adapt_objective, quiet_fit};
use mtgp_gp::{
    AdaptOptions, Adapted, GpError, Hyperparameters, ModelHyperparameters, ModelSpec, NewTask,
    Parallelism, Posterior, SharedProblem, TrainingData, fit_shared,
};

/// Output `o` of a two-output problem on the same 4 tasks: the second output is another smooth
/// function of the same inputs.
fn output(o: usize) -> TrainingData {
    let base = data(4, 9, 2, 11);
    if o == 0 {
        return base;
    }
    let outputs: Vec<f64> = (0..base.len())
        .map(|i| {
            let x = base.input(i);
            let t = base.tasks()[i] as f64;
            -1.0 + (0.9 * x[1] - 0.5 * t).cos() + 0.2 * x[0] + 1e-3 * (i as f64).sin()
        })
        .collect();
    TrainingData::new(
        base.inputs().to_vec(),
        base.dim(),
        base.tasks().to_vec(),
        outputs,
        base.task_names().to_vec(),
        base.task_attributes().to_vec(),
    )
    .unwrap()
}

fn spec(objective: Objective) -> ModelSpec {
    ModelSpec {
        objective,
        ..model_spec(ModelKind::Multitask, false)
    }
}

fn problem(outputs: &[usize], objective: Objective) -> SharedProblem {
    SharedProblem::new(
        outputs
            .iter()
            .map(|&o| (spec(objective), output(o)))
            .collect(),
    )
    .unwrap()
}

/// A point of `ω` away from the defaults.
fn test_omega(p: &SharedProblem) -> Vec<f64> {
    let thetas: Vec<Vec<f64>> = (0..p.outputs())
        .map(|o| test_theta(p.layout(o), 5 + o as u64))
        .collect();
    p.join(&thetas)
}

#[test]
fn the_joint_objective_sums_the_outputs_with_the_shared_features_in_place() {
    for objective in [
        Objective::MarginalLikelihood,
        Objective::CrossValidation { folds: 3 },
    ] {
        let p = problem(&[0, 1], objective);
        let omega = test_omega(&p);
        let joint = p
            .evaluate_in(&mut p.workspaces(Parallelism::SEQUENTIAL), &omega, true)
            .unwrap();
        let thetas = p.split(&omega);
        assert_eq!(p.join(&thetas), omega, "split and join are inverse");
        let mut sum = 0.0;
        let mut feature_gradient = None::<Vec<f64>>;
        for (o, theta) in thetas.iter().enumerate() {
            let layout = p.layout(o);
            let alone = evaluate(&spec(objective), layout, &output(o), None, theta, true).unwrap();
            sum += alone.value;
            let names = layout.names();
            let features: Vec<f64> = names
                .iter()
                .zip(&alone.gradient)
                .filter(|(n, _)| n.starts_with("task_feature"))
                .map(|(_, g)| *g)
                .collect();
            feature_gradient = Some(match feature_gradient {
                None => features,
                Some(acc) => acc.iter().zip(&features).map(|(a, b)| a + b).collect(),
            });
            // Both outputs carry the shared features.
            let shared: Vec<f64> = names
                .iter()
                .zip(theta)
                .filter(|(n, _)| n.starts_with("task_feature"))
                .map(|(_, v)| *v)
                .collect();
            assert_eq!(shared, omega[..shared.len()]);
        }
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1.0);
        assert!(rel(joint.value, sum) < 1e-12, "{} vs {sum}", joint.value);
        let features = feature_gradient.unwrap();
        for (k, (a, b)) in joint.gradient.iter().zip(&features).enumerate() {
            assert!(rel(*a, *b) < 1e-12, "feature coordinate {k}: {a} vs {b}");
        }
    }
}

#[test]
fn outputs_evaluated_side_by_side_give_the_sequential_sum() {
    let p = problem(&[0, 1, 0], Objective::MarginalLikelihood);
    let omega = test_omega(&p);
    let sequential = p
        .evaluate_in(&mut p.workspaces(Parallelism::SEQUENTIAL), &omega, true)
        .unwrap();
    let parallel = p
        .evaluate_in(
            &mut p.workspaces(Parallelism::rayon(2, 1_000_000)),
            &omega,
            true,
        )
        .unwrap();
    assert_eq!(sequential, parallel);
}

#[test]
fn the_joint_gradient_matches_finite_differences() {
    for objective in [
        Objective::MarginalLikelihood,
        Objective::CrossValidation { folds: 3 },
    ] {
        let p = problem(&[0, 1], objective);
        let omega = test_omega(&p);
        let mut workspaces = p.workspaces(Parallelism::SEQUENTIAL);
        let analytic = p
            .evaluate_in(&mut workspaces, &omega, true)
            .unwrap()
            .gradient;
        let h = 1e-5;
        let numeric: Vec<f64> = (0..omega.len())
            .map(|j| {
                let mut at = omega.clone();
                at[j] += h;
                let up = p.evaluate_in(&mut workspaces, &at, false).unwrap().value;
                at[j] -= 2.0 * h;
                let down = p.evaluate_in(&mut workspaces, &at, false).unwrap().value;
                (up - down) / (2.0 * h)
            })
            .collect();
        let names: Vec<String> = (0..omega.len()).map(|j| format!("ω[{j}]")).collect();
        assert_gradient(&format!("{objective:?}"), &names, &analytic, &numeric, 1e-5);
    }
}

#[test]
fn one_output_alone_is_the_ordinary_model() {
    let p = problem(&[0], Objective::MarginalLikelihood);
    let layout: &Layout = p.layout(0);
    let theta = test_theta(layout, 9);
    // ω is θ reordered: the features first.
    let omega = p.join(std::slice::from_ref(&theta));
    assert_eq!(p.split(&omega), std::slice::from_ref(&theta));
    let joint = p
        .evaluate_in(&mut [Workspace::default()], &omega, true)
        .unwrap();
    let alone = evaluate(
        &spec(Objective::MarginalLikelihood),
        layout,
        &output(0),
        None,
        &theta,
        true,
    )
    .unwrap();
    assert_eq!(joint.value, alone.value);
    assert_eq!(joint.gradient, p.join(&[alone.gradient]));
    // Fitted alone and jointly, one output reaches an optimum at least as good as the ordinary
    // fit's (whose restarts are screened and reparametrized, so the paths differ).
    let ordinary = quiet_fit(output(0), &spec(Objective::MarginalLikelihood)).unwrap();
    let shared = fit_shared(
        vec![(spec(Objective::MarginalLikelihood), output(0))],
        Parallelism::SEQUENTIAL,
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let (a, b) = (shared[0].report.objective, ordinary.report.objective);
    assert!(
        a >= b - 1e-6 * b.abs().max(1.0),
        "joint {a} vs ordinary {b}"
    );
}

#[test]
fn a_joint_fit_gives_every_output_the_same_features_at_an_optimum_no_start_beats() {
    let fits = fit_shared(
        vec![
            (spec(Objective::MarginalLikelihood), output(0)),
            (spec(Objective::MarginalLikelihood), output(1)),
        ],
        Parallelism::SEQUENTIAL,
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(fits.len(), 2);
    let features = |o: usize| match &fits[o].model.hyperparameters() {
        ModelHyperparameters::Shared(h) => h.task_features.clone().unwrap(),
        other => panic!("{other:?}"),
    };
    assert_eq!(features(0), features(1));
    // Each output keeps its own kernel.
    let lengthscales = |o: usize| match &fits[o].model.hyperparameters() {
        ModelHyperparameters::Shared(h) => h.lengthscales.clone(),
        other => panic!("{other:?}"),
    };
    assert_ne!(lengthscales(0), lengthscales(1));
    let report = &fits[0].report;
    let best = report
        .restarts
        .iter()
        .filter_map(|r| r.final_objective)
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(report.objective, best);
    assert_eq!(fits[1].report.objective, best);
    // The optimum is the joint objective at the reported hyperparameters: the sum of what each
    // output's own objective gives there (normalized units, as optimized).
    let p = problem(&[0, 1], Objective::MarginalLikelihood);
    let thetas: Vec<Vec<f64>> = (0..2)
        .map(|o| {
            let h = match fits[o].model.hyperparameters() {
                ModelHyperparameters::Shared(h) => h.clone(),
                other => panic!("{other:?}"),
            };
            p.layout(o).to_theta(&h).unwrap()
        })
        .collect();
    let at = p
        .evaluate_in(
            &mut p.workspaces(Parallelism::SEQUENTIAL),
            &p.join(&thetas),
            false,
        )
        .unwrap()
        .value;
    assert!(
        (at - best).abs() <= 1e-8 * best.abs().max(1.0),
        "{at} vs {best}"
    );
}

#[test]
fn outputs_that_cannot_share_features_are_refused() {
    let pooled = ModelSpec {
        kind: ModelKind::Pooled,
        ..spec(Objective::MarginalLikelihood)
    };
    let other_dim = ModelSpec {
        task_similarity: TaskSimilarity::Features { dim: 3 },
        ..spec(Objective::MarginalLikelihood)
    };
    for second in [pooled, other_dim] {
        let refused = SharedProblem::new(vec![
            (spec(Objective::MarginalLikelihood), output(0)),
            (second, output(1)),
        ]);
        assert!(
            matches!(refused, Err(GpError::InvalidSpec { ref field, .. }) if field == "task_similarity"),
            "{refused:?}"
        );
    }
    let fewer_tasks = data(3, 9, 2, 11);
    assert!(
        SharedProblem::new(vec![
            (spec(Objective::MarginalLikelihood), output(0)),
            (spec(Objective::MarginalLikelihood), fewer_tasks),
        ])
        .is_err()
    );
}

/// Two outputs' parents on tasks 0..3 with the same task features (their own kernels), and each
/// output's rows of the new task 3.
fn shared_parents(k: usize) -> Vec<(Posterior, NewTask)> {
    let first = data(4, 14, 2, 21);
    let second = TrainingData::new(
        first.inputs().to_vec(),
        2,
        first.tasks().to_vec(),
        (0..first.len())
            .map(|i| {
                let x = first.input(i);
                1.0 + (0.8 * x[1] + 0.3 * first.tasks()[i] as f64).cos() - 0.2 * x[0]
            })
            .collect(),
        first.task_names().to_vec(),
        vec![],
    )
    .unwrap();
    let h = hyper(3, 2);
    let other = Hyperparameters {
        signal_variance: 0.6,
        lengthscales: vec![1.4, 0.5],
        noise_variance: 0.01,
        ..h.clone()
    };
    [(first, h), (second, other)]
        .into_iter()
        .map(|(all, h)| {
            let (model, task, _) = parent_and_new_with(all, true, k, h);
            (model.posterior().unwrap(), task)
        })
        .collect()
}

#[test]
fn a_shared_adaptation_fits_one_set_of_features_on_the_sum_of_the_outputs_objectives() {
    let options = AdaptOptions::default();
    let parents = shared_parents(4);
    let adapted = Posterior::adapt_shared(
        parents.iter().map(|(p, t)| (p, t.clone())).collect(),
        options,
    )
    .unwrap();
    let new_features = |a: &Adapted| match a.model.hyperparameters() {
        ModelHyperparameters::Shared(h) => h.task_features.clone().unwrap()[3].clone(),
        other => panic!("{other:?}"),
    };
    let phi = new_features(&adapted[0]);
    assert_eq!(new_features(&adapted[1]), phi);
    // Each child's objective is its output's `log p(y_new | y_old)` at the shared features.
    let joint = |phi: &[f64]| -> (f64, Vec<f64>) {
        parents
            .iter()
            .fold((0.0, vec![0.0; phi.len()]), |(v, g), (p, t)| {
                let (value, gradient) = adapt_objective(p, t, phi).unwrap();
                (
                    v + value,
                    g.iter().zip(&gradient).map(|(a, b)| a + b).collect(),
                )
            })
    };
    for ((p, t), a) in parents.iter().zip(&adapted) {
        let own = adapt_objective(p, t, &phi).unwrap().0;
        assert!((a.report.objective - own).abs() <= 1e-10 * own.abs().max(1.0));
    }
    // The features maximize the sum: stationary there, and no better than any start or than
    // either output's own adaptation.
    let (at, gradient) = joint(&phi);
    let largest = gradient.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
    assert!(largest < 1e-3, "joint gradient {gradient:?}");
    let known = match parents[0].0.model().hyperparameters() {
        ModelHyperparameters::Shared(h) => h.task_features.clone().unwrap(),
        other => panic!("{other:?}"),
    };
    for (p, t) in &parents {
        let alone = p.adapt(t.clone(), options).unwrap();
        let own_phi = new_features(&alone);
        assert!(joint(&own_phi).0 <= at + 1e-9);
    }
    for f in &known {
        assert!(joint(f).0 <= at + 1e-9);
    }
}

#[test]
fn a_shared_adaptation_of_one_output_is_the_ordinary_one() {
    let options = AdaptOptions::default();
    let (p, t) = shared_parents(3).remove(0);
    let shared = Posterior::adapt_shared(vec![(&p, t.clone())], options).unwrap();
    let alone = p.adapt(t, options).unwrap();
    assert_eq!(shared[0].report, alone.report);
    assert_eq!(
        shared[0].model.hyperparameters(),
        alone.model.hyperparameters()
    );
}

#[test]
fn given_hyperparameters_start_the_joint_fit_and_stand_without_optimizing() {
    let given = |o: usize| Hyperparameters {
        signal_variance: 1.0 + o as f64,
        lengthscales: vec![0.7 + 0.2 * o as f64, 1.1],
        noise_variance: 0.01,
        task_features: Some(
            (0..4)
                .map(|p| vec![0.3 * p as f64 + o as f64, 0.1 * p as f64])
                .collect(),
        ),
        ..Hyperparameters::default()
    };
    let with_given = |o: usize, optimize: bool| {
        let mut s = spec(Objective::MarginalLikelihood);
        s.options.initial = Some(ModelHyperparameters::Shared(given(o)));
        s.options.optimize = optimize;
        (s, output(o))
    };
    let fits = fit_shared(
        vec![with_given(0, false), with_given(1, false)],
        Parallelism::SEQUENTIAL,
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    for (o, fit) in fits.iter().enumerate() {
        let ModelHyperparameters::Shared(h) = fit.model.hyperparameters() else {
            panic!("shared hyperparameters");
        };
        let g = given(o);
        assert!(close(h.signal_variance, g.signal_variance), "{h:?}");
        assert!(
            h.lengthscales
                .iter()
                .zip(&g.lengthscales)
                .all(|(a, b)| close(*a, *b))
        );
        // Every output takes the first output's features.
        let first = given(0).task_features.unwrap();
        let features = h.task_features.as_ref().unwrap();
        for (f, e) in features.iter().zip(&first) {
            assert!(f.iter().zip(e).all(|(a, b)| close(*a, *b)), "{features:?}");
        }
        assert!(fit.report.restarts.is_empty());
    }
    // Optimizing, the given values are the first start.
    let optimized = fit_shared(
        vec![with_given(0, true), with_given(1, true)],
        Parallelism::SEQUENTIAL,
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let restarts = &optimized[1].report.restarts;
    assert_eq!(restarts[0].origin, "given");
    assert!(close(restarts[0].start.signal_variance, 2.0));
    assert!(optimized[0].report.objective >= fits[0].report.objective);
}
