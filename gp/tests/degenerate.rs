//! Degenerate data: spreads near zero at any magnitude, constant columns and outputs, duplicate
//! inputs and one row per task. Normalization must standardize data in units of 1e-12 or 1e12
//! exactly as data in units of 1 (docs/design.md §1.7: a normalized fit is unit-free), and
//! a constant must stay a constant.

use mtgp_gp::spec::{DataKernel, ModelKind};
use mtgp_gp::testkit::synthetic::model_spec as spec;
use mtgp_gp::testkit::{quiet_fit as quiet, task_id};
use mtgp_gp::{Fit, Normalization, PredictOptions, TrainingData};

/// Two tasks of 10 rows on `x ∈ [0, 3]·sx`, `y = sy·(sin x + 0.4·task + 2)` with a small
/// deterministic wiggle; `extra` constant columns of value `c` after `x`.
fn scaled(sx: f64, sy: f64, extra: usize, c: f64) -> TrainingData {
    let (mut x, mut t, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for task in 0..2 {
        for i in 0..10 {
            let u = 0.3 * i as f64 + 0.05 * task as f64;
            x.push(u * sx);
            x.extend(std::iter::repeat_n(c, extra));
            t.push(task);
            let wiggle = 0.01 * ((i * 7 + task * 3) as f64 * 0.618).fract();
            y.push(sy * (u.sin() + 0.4 * task as f64 + 2.0 + wiggle));
        }
    }
    TrainingData::new(x, 1 + extra, t, y, vec!["a".into(), "b".into()], vec![]).unwrap()
}

/// Population mean and SD, computed directly.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn spreads_of_1e_minus_12_are_standardized_not_taken_for_constants() {
    for (sx, sy) in [(1e-12, 1e-12), (1e12, 1e12), (1e-12, 1e12), (1.0, 1.0)] {
        let d = scaled(sx, sy, 0, 0.0);
        let n = Normalization::from_data(&d, DataKernel::SeArd);
        let (my, sdy) = mean_sd(d.outputs());
        let (mx, sdx) = mean_sd(d.inputs());
        assert!(rel(n.output_mean, my) < 1e-12, "{sx} {sy}: {n:?}");
        assert!(rel(n.output_scale, sdy) < 1e-12, "{sx} {sy}: {n:?}");
        assert!(rel(n.input_offset[0], mx) < 1e-12, "{sx} {sy}: {n:?}");
        assert!(rel(n.input_scale[0], sdx) < 1e-12, "{sx} {sy}: {n:?}");
        // The normalized data has mean 0 and SD 1 at every magnitude.
        let (m, s) = mean_sd(&n.outputs(d.outputs()));
        assert!(m.abs() < 1e-12 && (s - 1.0).abs() < 1e-12, "{m} {s}");
    }
}

#[test]
fn a_constant_is_scaled_by_its_magnitude_and_normalizes_to_zero() {
    for c in [7.0, -3e-12, 4e12] {
        let d = scaled(1.0, 1.0, 1, c);
        let n = Normalization::from_data(&d, DataKernel::SeArd);
        assert!(rel(n.input_scale[1], c.abs()) < 1e-12, "{c}: {n:?}");
        let x = n.inputs(d.inputs()).unwrap();
        assert!(x.iter().skip(1).step_by(2).all(|v| v.abs() < 1e-12));
        // One shared length scale: the constant column does not inflate the varying one's scale.
        let se = Normalization::from_data(&d, DataKernel::Se);
        let (_, sdx) = mean_sd(&d.inputs().iter().step_by(2).copied().collect::<Vec<_>>());
        assert!(rel(se.input_scale[0], sdx) < 1e-12 && rel(se.input_scale[1], sdx) < 1e-12);
    }
    // All zeros keep the unit scale.
    let d = scaled(1.0, 1.0, 1, 0.0);
    assert_eq!(
        Normalization::from_data(&d, DataKernel::SeArd).input_scale[1],
        1.0
    );
}

/// Predictions at `points` for task 0: means and latent variances.
fn predictions(f: &Fit, points: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let post = f.model.posterior().unwrap();
    let p = post
        .predict(task_id(&post, 0), points, PredictOptions::default())
        .unwrap();
    (p.mean, p.latent_variance)
}

#[test]
fn a_normalized_fit_does_not_depend_on_the_units() {
    let s = spec(ModelKind::Multitask, true);
    let base = quiet(scaled(1.0, 1.0, 0, 0.0), &s).unwrap();
    let grid: Vec<f64> = (0..7).map(|i| 0.45 * i as f64).collect();
    let (mb, vb) = predictions(&base, &grid);
    for (sx, sy) in [(1e-12, 1.0), (1.0, 1e-12), (1e12, 1e-12), (1e-12, 1e12)] {
        let f = quiet(scaled(sx, sy, 0, 0.0), &s).unwrap();
        let points: Vec<f64> = grid.iter().map(|x| x * sx).collect();
        let (m, v) = predictions(&f, &points);
        for i in 0..grid.len() {
            assert!(rel(m[i] / sy, mb[i]) < 1e-6, "{sx} {sy}: {m:?} vs {mb:?}");
            // The optimizer's path differs by rounding only; variances are the more sensitive.
            assert!(
                rel(v[i] / (sy * sy), vb[i]) < 1e-4,
                "{sx} {sy}: {v:?} vs {vb:?}"
            );
        }
    }
}

#[test]
fn constant_outputs_predict_the_constant_with_finite_variances() {
    for value in [3.5, -2e-12, 6e12] {
        let mut d = scaled(1.0, 1.0, 0, 0.0);
        d = TrainingData::new(
            d.inputs().to_vec(),
            1,
            d.tasks().to_vec(),
            vec![value; d.len()],
            d.task_names().to_vec(),
            vec![],
        )
        .unwrap();
        let f = quiet(d, &spec(ModelKind::Multitask, true)).unwrap();
        let (m, v) = predictions(&f, &[0.0, 1.3, 50.0]);
        assert!(m.iter().all(|m| rel(*m, value) < 1e-9), "{value}: {m:?}");
        assert!(
            v.iter().all(|v| v.is_finite() && *v >= 0.0),
            "{value}: {v:?}"
        );
        assert!(f.report.log_marginal_likelihood.is_finite());
    }
}

#[test]
fn duplicate_inputs_and_one_row_per_task_fit_to_finite_answers() {
    // Every row of both tasks at two inputs, exact duplicates included: the mean at an input is
    // near the average of its rows.
    let x: Vec<f64> = (0..16).map(|i| if i % 4 < 2 { 0.5 } else { 1.5 }).collect();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, x)| 2.0 * x + if i % 8 < 4 { 0.0 } else { 0.01 })
        .collect();
    let t: Vec<usize> = (0..16).map(|i| i % 2).collect();
    let d = TrainingData::new(x, 1, t, y, vec!["a".into(), "b".into()], vec![]).unwrap();
    let f = quiet(d, &spec(ModelKind::Multitask, true)).unwrap();
    let (m, v) = predictions(&f, &[0.5, 1.5]);
    assert!(
        (m[0] - 1.005).abs() < 0.01 && (m[1] - 3.005).abs() < 0.01,
        "{m:?}"
    );
    assert!(v.iter().all(|v| v.is_finite() && *v >= 0.0));

    let d = TrainingData::new(
        vec![0.0, 0.5, 1.0, 1.5],
        1,
        vec![0, 1, 2, 3],
        vec![0.0, 0.48, 0.84, 1.0],
        (0..4).map(|i| format!("t{i}")).collect(),
        vec![],
    )
    .unwrap();
    let f = quiet(d, &spec(ModelKind::Multitask, true)).unwrap();
    let (m, v) = predictions(&f, &[0.0, 0.7, 10.0]);
    assert!(m.iter().chain(&v).all(|x| x.is_finite()), "{m:?} {v:?}");
    assert!(v.iter().all(|v| *v >= 0.0));
}

#[test]
fn constant_outputs_keep_the_start_and_stay_adaptable() {
    // Six rows at two inputs (three tasks each), all outputs equal: optimizing would run the
    // signal and noise variances into their bounds and leave K singular to rounding, so the
    // start stands and an adaptation at a duplicate input still factors.
    let x: Vec<f64> = (0..6).map(|i| 1.0 + (i / 3) as f64).collect();
    let t: Vec<usize> = (0..6).map(|i| i % 3).collect();
    let names = (0..3).map(|i| format!("t{i}")).collect();
    let d = TrainingData::new(x, 1, t, vec![1e12; 6], names, vec![]).unwrap();
    for kind in [ModelKind::Pooled, ModelKind::Multitask] {
        let mut s = spec(kind, true);
        s.objective = mtgp_gp::Objective::CrossValidation { folds: 3 };
        let f = quiet(d.clone(), &s).unwrap();
        let restarts = &f.report.restarts;
        assert_eq!(restarts.len(), 1, "{restarts:?}");
        assert!(restarts[0].error.as_deref().unwrap().contains("constant"));
        // The defaults (σ_f² = 1, σ_n² = 0.01 in normalized units), in original units.
        let h = match f.model.hyperparameters() {
            mtgp_gp::ModelHyperparameters::Shared(h) => h.clone(),
            other => panic!("{other:?}"),
        };
        assert!(rel(h.signal_variance, 1e24) < 1e-12, "{h:?}");
        assert!(rel(h.noise_variance, 1e22) < 1e-12, "{h:?}");
        let adapted = f
            .model
            .posterior()
            .unwrap()
            .adapt(
                mtgp_gp::NewTask {
                    name: "new".into(),
                    attributes: vec![],
                    inputs: vec![1.0, 1.0],
                    outputs: vec![1e12, 1e12],
                },
                mtgp_gp::AdaptOptions::default(),
            )
            .unwrap();
        let p = adapted
            .posterior
            .predict(
                task_id(&adapted.posterior, 3),
                &[1.0, 1.5, 9.0],
                PredictOptions::default(),
            )
            .unwrap();
        assert!(p.mean.iter().all(|m| rel(*m, 1e12) < 1e-9), "{:?}", p.mean);
        assert!(p.latent_variance.iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}
