//! Every configured limit, hit with a small value: its status, a problem naming the field or the
//! limit, `Retry-After` on a shed prediction, and nothing written by a rejected request.
//!
//! Shared here: an app with a tuned config, a small two-task dataset, a quick model config and a
//! ready model of it, and the checks of a problem answer and of what a dataset holds.

mod capacity;
mod sizes;

use mtgp::config::Config;
use serde_json::{Value, json};

use crate::helpers::*;

/// An app with 0 workers whose config `tune` adjusts.
async fn app_with(tune: impl FnOnce(&mut Config)) -> (TestDb, TestApp) {
    let (dir, url) = temp_db();
    let mut config = test_config(&url, 0);
    tune(&mut config);
    (dir, spawn_with(config).await)
}

/// Dataset `name` (columns x, y) with tasks a and b of 6 rows each: y = sin(x) + the task's offset.
async fn small_dataset(app: &TestApp, name: &str) {
    app.post_json(
        "/v1/datasets",
        &json!({"name": name, "columns": ["x", "y"]}),
        201,
    )
    .await;
    let rows: Vec<Value> = ["a", "b"]
        .iter()
        .enumerate()
        .flat_map(|(t, task)| {
            (0..6).map(move |i| {
                let x = i as f64 * 0.5;
                json!({"task": task, "values": {"x": x, "y": x.sin() + t as f64 * 0.3}})
            })
        })
        .collect();
    app.post_json(
        &format!("/v1/datasets/{name}/observations?create_tasks=true"),
        &json!({ "observations": rows }),
        201,
    )
    .await;
}

fn quick(dataset: &str) -> Value {
    json!({"dataset": dataset, "inputs": ["x"], "outputs": ["y"], "restarts": 1,
           "max_iterations": 10, "objective": {"type": "marginal_likelihood"}})
}

/// A ready model of `dataset` (trained by one worker step).
async fn ready_model(app: &TestApp, dataset: &str) -> String {
    let id = app.post_json("/v1/models", &quick(dataset), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    app.run_one().await;
    assert_eq!(
        app.get_json(&format!("/v1/models/{id}"), 200).await["status"],
        "ready"
    );
    id
}

/// Asserts a problem+json with `status` whose `errors` name `field`; returns the body.
async fn problem(resp: reqwest::Response, status: u16, field: &str) -> Value {
    assert_eq!(
        resp.headers()
            .get("content-type")
            .map(|v| v.to_str().unwrap().to_owned()),
        Some("application/problem+json".to_owned())
    );
    let body = expect(resp, status).await;
    assert_eq!(body["status"], status, "{body}");
    let fields: Vec<&str> = body["errors"].as_array().map_or(vec![], |e| {
        e.iter().filter_map(|e| e["field"].as_str()).collect()
    });
    assert!(fields.contains(&field), "expected field {field} in {body}");
    body
}

/// Rows and tasks of a dataset.
async fn counts(app: &TestApp, dataset: &str) -> (i64, i64) {
    let d = app.get_json(&format!("/v1/datasets/{dataset}"), 200).await;
    (
        d["observation_count"].as_i64().unwrap(),
        d["task_count"].as_i64().unwrap(),
    )
}
