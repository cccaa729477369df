//! Degenerate data over HTTP: every case either trains, and then predicts finite means and
//! variances ≥ 0 (and evaluates to finite metrics), or fails with a readable error recorded on the
//! model. Never a 500, never a hang (the worker step returns), never NaN or null for a number.
//!
//! The cases themselves are built in `numerics/cases.rs`; this file checks each of them.

mod cases;

use serde_json::{Value, json};

use crate::helpers::*;
use cases::cases;

/// One degenerate case: its columns, inputs, rows `(task, values in column order)` and config.
struct Case {
    name: &'static str,
    columns: Vec<&'static str>,
    inputs: Vec<&'static str>,
    rows: Vec<(String, Vec<f64>)>,
    config: Value,
    expect: Expect,
}

/// What a ready model's means (at the training inputs of its first task, then between them and
/// far away) must be, beyond finite.
#[derive(Clone, Copy)]
enum Expect {
    /// Finite is all that can be asked.
    Finite,
    /// Every mean is this constant.
    Constant(f64),
    /// At the training inputs, within this of the data.
    Near(f64),
    /// The baseline case's means times `sy`, variances times `sy²` (a normalized fit is
    /// unit-free): the case is the baseline with inputs times `sx` and outputs times `sy`.
    Scaled(f64),
}

/// A JSON number that must be finite.
fn finite(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: expected a number, got {v}"));
    assert!(x.is_finite(), "{what}: {x}");
    x
}

/// Every number of an array that must hold numbers.
fn finite_all(v: &Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array, got {v}"))
        .iter()
        .map(|x| finite(x, what))
        .collect()
}

/// Predicts, evaluates and infers a ready model; every number finite, variances ≥ 0. Returns the
/// means and latent variances at the training inputs (all rows, in order), their midpoint and a
/// point far away, for the first row's task.
async fn check_ready(app: &TestApp, case: &Case, id: &str, model: &Value) -> (Vec<f64>, Vec<f64>) {
    let name = case.name;
    let report = &model["training"]["outputs"]["y"];
    finite(&report["log_marginal_likelihood"], name);
    finite(&report["objective"], name);
    let h = &report["hyperparameters"];
    // One set, or one per task (`independent`).
    let sets: Vec<&Value> = match h["per_task"].as_object() {
        Some(per_task) => per_task.values().collect(),
        None => vec![h],
    };
    for h in sets {
        assert!(finite(&h["signal_variance"], name) > 0.0, "{name}: {h}");
        assert!(finite(&h["noise_variance"], name) > 0.0, "{name}: {h}");
        finite_all(&h["lengthscales"], name);
    }

    // At the training inputs, between them and far away.
    let d = case.inputs.len();
    let mut points: Vec<Vec<f64>> = case.rows.iter().map(|(_, v)| v[..d].to_vec()).collect();
    let (lo, hi) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[0]), hi.max(p[0]))
    });
    for p in [0.5 * (lo + hi), hi + (hi - lo).max(hi.abs()) * 10.0] {
        let mut row = points[0].clone();
        row[0] = p;
        points.push(row);
    }
    let task = &case.rows[0].0;
    let mut latent = (vec![], vec![]);
    for noise in [false, true] {
        let p = app
            .post_json(
                &format!("/v1/models/{id}/predict"),
                &json!({"task": task, "inputs": points, "include_noise": noise}),
                200,
            )
            .await;
        let mean = finite_all(&p["outputs"]["y"]["mean"], name);
        let var = finite_all(&p["outputs"]["y"]["variance"], name);
        assert!(var.iter().all(|v| *v >= 0.0), "{name}: {var:?}");
        if !noise {
            latent = (mean, var);
        }
    }
    let covariance = app
        .post_json(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": task, "inputs": points, "full_covariance": true}),
            200,
        )
        .await;
    for row in covariance["outputs"]["y"]["covariance"].as_array().unwrap() {
        finite_all(row, name);
    }
    let observations: Vec<Value> = case
        .rows
        .iter()
        .filter(|(t, _)| t == task)
        .map(|(_, v)| {
            let values: serde_json::Map<String, Value> = case
                .columns
                .iter()
                .zip(v)
                .filter(|(c, _)| case.inputs.contains(c) || **c == "y")
                .map(|(c, x)| (c.to_string(), json!(x)))
                .collect();
            json!({ "values": values })
        })
        .collect();
    let e = app
        .post_json(
            &format!("/v1/models/{id}/evaluate"),
            &json!({"task": task, "observations": observations}),
            200,
        )
        .await;
    finite(&e["outputs"]["y"]["nll"], name);
    finite(&e["outputs"]["y"]["rmse"], name);
    let flat: Vec<f64> = points.iter().flatten().copied().collect();
    let infer = app
        .post_json(
            &format!("/v2/models/{id}/infer"),
            &json!({"parameters": {"task": task}, "inputs": [{"name": "x", "datatype": "FP64",
                    "shape": [points.len(), d], "data": flat}]}),
            200,
        )
        .await;
    for o in infer["outputs"].as_array().unwrap() {
        finite_all(&o["data"], name);
    }
    // The task view holds numbers too.
    let tasks = app.get_json(&format!("/v1/models/{id}/tasks"), 200).await;
    for row in tasks["outputs"]["y"]["similarity"]
        .as_array()
        .into_iter()
        .flatten()
    {
        finite_all(row, name);
    }
    // Adapting to a new task from one of these rows gives a ready child with finite answers
    // (or, for a model kind that cannot adapt, a 422).
    let resp = app
        .post(
            &format!("/v1/models/{id}/adapt"),
            &json!({"task": "adapted", "observations": [observations[0], observations[0]]}),
        )
        .await;
    if resp.status() == 422 {
        return latent;
    }
    let child = expect(resp, 201).await;
    assert_eq!(child["status"], "ready", "{name}: {child}");
    let p = app
        .post_json(
            &format!("/v1/models/{}/predict", child["id"].as_str().unwrap()),
            &json!({"task": "adapted", "inputs": points}),
            200,
        )
        .await;
    finite_all(&p["outputs"]["y"]["mean"], name);
    let var = finite_all(&p["outputs"]["y"]["variance"], name);
    assert!(var.iter().all(|v| *v >= 0.0), "{name}: {var:?}");
    latent
}

/// Checks what `case.expect` asks of the means and variances at the case's points.
fn check_expectation(
    case: &Case,
    (mean, var): &(Vec<f64>, Vec<f64>),
    baseline: &(Vec<f64>, Vec<f64>),
) {
    let name = case.name;
    match case.expect {
        Expect::Finite => {}
        Expect::Constant(c) => assert!(
            mean.iter().all(|m| (m - c).abs() <= 1e-9 * c.abs()),
            "{name}: {mean:?}"
        ),
        Expect::Near(tol) => {
            for (m, (_, row)) in mean.iter().zip(&case.rows) {
                assert!((m - row[row.len() - 1]).abs() < tol, "{name}: {mean:?}");
            }
        }
        Expect::Scaled(sy) => {
            for i in 0..mean.len() {
                let (mb, vb) = (baseline.0[i], baseline.1[i]);
                assert!(
                    (mean[i] / sy - mb).abs() < 1e-6 * (1.0 + mb.abs()),
                    "{name}: {mean:?} vs {:?}",
                    baseline.0
                );
                assert!(
                    (var[i] / (sy * sy) - vb).abs() < 1e-3 * vb.max(1e-12),
                    "{name}: {var:?} vs {:?}",
                    baseline.1
                );
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn degenerate_data_trains_or_fails_clearly_and_never_answers_nan() {
    let app = spawn_app(0).await;
    let mut outcomes = Vec::new();
    let mut baseline = (vec![], vec![]);
    for case in cases() {
        let name = case.name;
        eprintln!("case {name}");
        app.post_json(
            "/v1/datasets",
            &json!({"name": name, "columns": case.columns}),
            201,
        )
        .await;
        let observations: Vec<Value> = case
            .rows
            .iter()
            .map(|(t, v)| {
                let values: serde_json::Map<String, Value> = case
                    .columns
                    .iter()
                    .zip(v)
                    .map(|(c, x)| (c.to_string(), json!(x)))
                    .collect();
                json!({"task": t, "values": values})
            })
            .collect();
        app.post_json(
            &format!("/v1/datasets/{name}/observations?create_tasks=true"),
            &json!({ "observations": observations }),
            201,
        )
        .await;
        let mut cfg = case.config.clone();
        cfg["dataset"] = json!(name);
        let id = app.post_json("/v1/models", &cfg, 202).await["id"]
            .as_str()
            .unwrap()
            .to_owned();
        app.run_one().await;
        let model = app.get_json(&format!("/v1/models/{id}"), 200).await;
        match model["status"].as_str() {
            Some("ready") => {
                let answers = check_ready(&app, &case, &id, &model).await;
                if name == "baseline" {
                    baseline = answers.clone();
                }
                check_expectation(&case, &answers, &baseline);
            }
            Some("failed") => {
                let error = model["error"].as_str().unwrap_or_default();
                assert!(
                    error.len() > 10 && !error.contains("internal"),
                    "{name}: unclear error {model}"
                );
                // A failed model answers predictions with a 409, not a 500.
                expect(
                    app.post(
                        &format!("/v1/models/{id}/predict"),
                        &json!({"task": case.rows[0].0, "inputs": [case.rows[0].1[..case.inputs.len()].to_vec()]}),
                    )
                    .await,
                    409,
                )
                .await;
            }
            other => panic!("{name}: status {other:?}: {model}"),
        }
        outcomes.push(format!("{name}: {}", model["status"]));
    }
    eprintln!("{}", outcomes.join("\n"));
    app.stop().await;
}
