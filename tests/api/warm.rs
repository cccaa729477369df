//! Ready models prepared before their first request: when the process's workers make them ready,
//! when another process does (found by the watcher's poll), and at start after a restart.

use std::time::Duration;

use serde_json::Value;

use crate::helpers::*;

/// Polls until model `id` is in memory and prepared, or panics after `timeout`.
async fn until_prepared(app: &TestApp, id: &str, timeout: Duration, when: &str) {
    let deadline = tokio::time::Instant::now() + timeout;
    while !app.core.loaded().prepared(id) {
        assert!(
            tokio::time::Instant::now() < deadline,
            "model {id} not prepared {when} within {timeout:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_is_prepared_when_it_becomes_ready_and_again_after_a_restart() {
    let (dir, url) = temp_db();
    let app = spawn_with(test_config(&url, 1)).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let id = queue_model(&app, &quick_config("bha", &["c4", "c1"])).await;
    assert_eq!(
        app.wait_model(&id, Duration::from_secs(120)).await["status"],
        "ready"
    );
    // No request has asked for a prediction or an adaptation yet.
    until_prepared(&app, &id, Duration::from_secs(10), "after training").await;
    app.stop().await;

    // A restart: the newest ready models are prepared at start, before any request.
    let app = spawn_with(test_config(&url, 0)).await;
    until_prepared(&app, &id, Duration::from_secs(10), "after a restart").await;
    let p: Value = app
        .post_json(
            &format!("/v1/models/{id}/predict"),
            &serde_json::json!({"task": "430g", "inputs": [[0.42]]}),
            200,
        )
        .await;
    assert!(p["outputs"]["c1"]["variance"][0].as_f64().unwrap() > 0.0);
    app.stop().await;
    drop(dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_made_ready_by_another_process_is_prepared_within_a_poll() {
    let app = spawn_app(0).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let id = queue_model(&app, &quick_config("bha", &["c4"])).await;
    // Stepped by hand, as another process's worker would: no hand-over from this process's pool.
    app.run_one().await;
    assert_eq!(
        app.get_json(&format!("/v1/models/{id}"), 200).await["status"],
        "ready"
    );
    until_prepared(&app, &id, Duration::from_secs(10), "by the poll").await;
    app.stop().await;
}
