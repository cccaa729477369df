//! Degenerate data over HTTP: every case either trains, and then predicts finite means and
//! variances ≥ 0 (and evaluates to finite metrics), or fails with a readable error recorded on the
//! model. Never a 500, never a hang (the worker step returns), never NaN or null for a number.

use serde_json::{Value, json};

use crate::helpers::*;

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

/// A quick config on inputs `inputs` and output `y`, with `extra` merged in.
fn config(inputs: &[&str], extra: Value) -> Value {
    let mut c = json!({"inputs": inputs, "outputs": ["y"], "restarts": 2, "max_iterations": 30,
                       "seed": 3});
    if let Value::Object(extra) = extra {
        for (k, v) in extra {
            c[k] = v;
        }
    }
    c
}

/// A deterministic pseudo-random number in [0, 1) (a Weyl sequence).
fn jitter(i: usize) -> f64 {
    (i as f64 * 0.618_033_988_749_895).fract()
}

/// Two tasks of `n` rows each, `y = scale_y · (sin(x/scale_x) + 0.3·task + small noise)` at
/// `x = scale_x · 3i/n`.
fn scaled(name: &'static str, n: usize, scale_x: f64, scale_y: f64) -> Case {
    let rows = (0..2)
        .flat_map(|t| {
            (0..n).map(move |i| {
                let u = 3.0 * i as f64 / n as f64;
                let y = u.sin() + 0.3 * t as f64 + 0.01 * (jitter(i + 7 * t) - 0.5);
                (format!("t{t}"), vec![u * scale_x, y * scale_y])
            })
        })
        .collect();
    Case {
        name,
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows,
        config: config(&["x"], json!({})),
        expect: Expect::Scaled(scale_y),
    }
}

fn cases() -> Vec<Case> {
    let mut cases = Vec::new();
    // All outputs equal.
    cases.push(Case {
        name: "constant-outputs",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..12)
            .map(|i| (format!("t{}", i % 2), vec![i as f64 * 0.25, 3.5]))
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Constant(3.5),
    });
    cases.push(Case {
        name: "constant-outputs-mll",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..12)
            .map(|i| (format!("t{}", i % 2), vec![i as f64 * 0.25, -2.0]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Constant(-2.0),
    });
    // Duplicate inputs: every row of a task at the same two x, exact duplicates included.
    cases.push(Case {
        name: "duplicate-inputs",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..16)
            .map(|i| {
                let x = if i % 4 < 2 { 0.5 } else { 1.5 };
                let y = x * 2.0 + if i % 8 < 4 { 0.0 } else { 0.01 };
                (format!("t{}", i % 2), vec![x, y])
            })
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Near(0.02),
    });
    // Every input identical.
    cases.push(Case {
        name: "one-input-value",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..10)
            .map(|i| (format!("t{}", i % 2), vec![1.0, jitter(i)]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Finite,
    });
    // One row per task.
    cases.push(Case {
        name: "one-row-per-task",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..4)
            .map(|t| (format!("t{t}"), vec![t as f64 * 0.5, (t as f64).sin()]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Finite,
    });
    cases.push(Case {
        name: "one-row-per-task-cv",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..4)
            .map(|t| (format!("t{t}"), vec![t as f64 * 0.5, (t as f64).cos()]))
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Finite,
    });
    for (name, extra) in [
        (
            "one-row-per-task-independent",
            json!({"kind": "independent"}),
        ),
        (
            "one-row-per-task-per-task-noise",
            json!({"noise": "per_task"}),
        ),
        (
            "one-row-per-task-free-form",
            json!({"task_similarity": {"type": "free_form", "parametrization": "cholesky", "rank": 2}}),
        ),
        (
            "one-row-per-task-nearest-spd",
            json!({"task_similarity": {"type": "free_form", "parametrization": "nearest_spd"}}),
        ),
    ] {
        cases.push(Case {
            name,
            columns: vec!["x", "y"],
            inputs: vec!["x"],
            rows: (0..3)
                .map(|t| (format!("t{t}"), vec![t as f64, 0.5 * t as f64]))
                .collect(),
            config: config(&["x"], extra),
            expect: Expect::Finite,
        });
    }
    let mut pooled = Case {
        name: "constant-outputs-pooled",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..6)
            .map(|i| (format!("t{}", i % 3), vec![1.0 + (i / 3) as f64, 1e12]))
            .collect(),
        config: config(&["x"], json!({"kind": "pooled"})),
        expect: Expect::Constant(1e12),
    };
    cases.push(Case {
        name: "constant-outputs-independent",
        rows: pooled.rows.clone(),
        config: config(&["x"], json!({"kind": "independent"})),
        columns: pooled.columns.clone(),
        inputs: pooled.inputs.clone(),
        expect: Expect::Constant(1e12),
    });
    pooled.rows.iter_mut().for_each(|(_, v)| v[1] = 1e-12);
    pooled.expect = Expect::Constant(1e-12);
    cases.push(pooled);
    // Magnitudes from 1e-12 to 1e12, in inputs and outputs, against the same data at unit scale.
    cases.push(scaled("baseline", 8, 1.0, 1.0));
    cases.push(scaled("tiny-inputs", 8, 1e-12, 1.0));
    cases.push(scaled("huge-inputs", 8, 1e12, 1.0));
    cases.push(scaled("tiny-outputs", 8, 1.0, 1e-12));
    cases.push(scaled("huge-outputs", 8, 1.0, 1e12));
    cases.push(scaled("tiny-inputs-huge-outputs", 8, 1e-12, 1e12));
    let mut raw = scaled("huge-outputs-raw", 8, 1.0, 1e12);
    raw.config = config(&["x"], json!({"normalize": false}));
    raw.expect = Expect::Finite;
    cases.push(raw);
    let mut raw = scaled("tiny-inputs-raw", 8, 1e-12, 1.0);
    raw.config = config(&["x"], json!({"normalize": false}));
    raw.expect = Expect::Finite;
    cases.push(raw);
    // One column spanning 1e-12 to 1e12, and outputs spanning the same.
    cases.push(Case {
        name: "wide-range",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..25)
            .map(|i| {
                let k = i as f64 - 12.0;
                (format!("t{}", i % 2), vec![10f64.powf(k), 10f64.powf(-k)])
            })
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Finite,
    });
    // Noise-free outputs: the noise variance runs to its lower bound.
    cases.push(Case {
        name: "noise-free",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..20)
            .map(|i| {
                let x = (i / 2) as f64 * 0.3;
                (format!("t{}", i % 2), vec![x, x.sin()])
            })
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Near(1e-3),
    });
    // A constant input column beside a varying one, with one length scale each.
    cases.push(Case {
        name: "constant-column",
        columns: vec!["x", "c", "y"],
        inputs: vec!["x", "c"],
        rows: (0..12)
            .map(|i| {
                let x = i as f64 * 0.3;
                (format!("t{}", i % 2), vec![x, 7.0, x.sin()])
            })
            .collect(),
        config: config(&["x", "c"], json!({})),
        expect: Expect::Near(0.05),
    });
    let mut se = cases.last().map(|c| c.rows.clone()).unwrap_or_default();
    se.iter_mut().for_each(|(_, v)| v[1] = 0.0);
    cases.push(Case {
        name: "constant-column-se",
        columns: vec!["x", "c", "y"],
        inputs: vec!["x", "c"],
        rows: se,
        config: config(&["x", "c"], json!({"kernel": "se"})),
        expect: Expect::Near(0.05),
    });
    cases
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
