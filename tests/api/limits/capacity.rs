//! Limits on load: training models per dataset (new models and adapt retrains alike), concurrent
//! predictions past the limit shed with 503 and `Retry-After`, and the request timeout.

use std::time::Duration;

use serde_json::json;

use super::{app_with, problem, quick, ready_model, small_dataset};
use crate::helpers::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dataset_at_its_training_cap_refuses_a_new_model_with_409() {
    let (_dir, app) = app_with(|c| c.core.limits.max_training_per_dataset = 1).await;
    small_dataset(&app, "d").await;
    small_dataset(&app, "e").await;
    let first = app.post_json("/v1/models", &quick("d"), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let resp = app.post("/v1/models", &quick("d")).await;
    assert_eq!(resp.headers()["content-type"], "application/problem+json");
    let body = expect(resp, 409).await;
    assert_eq!(body["status"], 409);
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("--max-training-per-dataset"),
        "{body}"
    );
    assert_eq!(
        app.get_json("/v1/models", 200).await["models"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    // Another dataset has its own cap.
    app.post_json("/v1/models", &quick("e"), 202).await;
    // Only queued and training models count: once the first is ready, and once a queued one is
    // cancelled, the dataset takes new models again.
    app.run_one().await;
    app.run_one().await;
    assert_eq!(
        app.get_json(&format!("/v1/models/{first}"), 200).await["status"],
        "ready"
    );
    let second = app.post_json("/v1/models", &quick("d"), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    expect(app.post("/v1/models", &quick("d")).await, 409).await;
    app.post_json(&format!("/v1/models/{second}/cancel"), &json!({}), 200)
        .await;
    app.post_json("/v1/models", &quick("d"), 202).await;

    // Concurrent requests for the last slot: exactly one gets it.
    small_dataset(&app, "f").await;
    let racing: Vec<_> = (0..4)
        .map(|_| {
            let (client, url) = (app.client.clone(), app.url("/v1/models"));
            tokio::spawn(async move {
                let resp = client.post(url).json(&quick("f")).send().await.unwrap();
                resp.status().as_u16()
            })
        })
        .collect();
    let mut statuses = Vec::new();
    for r in racing {
        statuses.push(r.await.unwrap());
    }
    statuses.sort_unstable();
    assert_eq!(statuses, vec![202, 409, 409, 409]);
    app.stop().await;
}

/// Waits until `n` predictions of model `id` are held in the (paused) batcher's queue.
async fn until_queued(app: &TestApp, id: &str, n: usize) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    while app.core.predictor().queued(id) < n {
        assert!(tokio::time::Instant::now() < deadline, "never queued");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

// Holding the batcher's gate across awaits is the point: only its leader, on the blocking pool,
// waits on it.
#[allow(clippy::await_holding_lock)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn predictions_past_the_concurrency_limit_are_shed_with_503_and_retry_after() {
    let (_dir, app) = app_with(|c| {
        c.http.max_concurrent_predictions = 1;
        c.http.retry_after_secs = 3;
    })
    .await;
    small_dataset(&app, "d").await;
    let id = ready_model(&app, "d").await;
    let predict = format!("/v1/models/{id}/predict");
    let one = json!({"task": "a", "inputs": [[0.1]]});

    // One prediction admitted and held in the batcher: the only permit is taken.
    let gate = app.core.predictor().pause();
    let held = tokio::spawn({
        let (client, url, body) = (app.client.clone(), app.url(&predict), one.clone());
        async move { client.post(url).json(&body).send().await.unwrap() }
    });
    until_queued(&app, &id, 1).await;

    let resp = app.post(&predict, &one).await;
    assert_eq!(resp.headers()["retry-after"], "3");
    // Shed before its body was read, so the connection is not kept for the client's next request.
    assert_eq!(resp.headers()["connection"], "close");
    let body = problem(resp, 503, "max_concurrent_predictions").await;
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("--max-concurrent-predictions")
    );
    let evaluate = json!({"task": "a", "observations": [{"values": {"x": 0.1, "y": 0.1}}]});
    let resp = app
        .post(&format!("/v1/models/{id}/evaluate"), &evaluate)
        .await;
    assert_eq!(resp.headers()["retry-after"], "3");
    problem(resp, 503, "max_concurrent_predictions").await;
    let infer = json!({"parameters": {"task": "a"}, "inputs": [{"name": "x", "datatype": "FP64",
                       "shape": [1, 1], "data": [0.1]}]});
    let resp = app.post(&format!("/v2/models/{id}/infer"), &infer).await;
    assert_eq!(resp.headers()["retry-after"], "3");
    assert!(expect(resp, 503).await["error"].is_string());
    // Other routes are not counted.
    app.get_json(&format!("/v1/models/{id}"), 200).await;

    drop(gate);
    let admitted = held.await.unwrap();
    assert_eq!(admitted.status(), 200);
    // A request whose body was read keeps its connection.
    assert!(admitted.headers().get("connection").is_none());
    // The permit is back.
    app.post_json(&predict, &one, 200).await;
    app.post_json(&format!("/v2/models/{id}/infer"), &infer, 200)
        .await;
    app.stop().await;
}

// Holding the batcher's gate across awaits is the point: only its leader, on the blocking pool,
// waits on it.
#[allow(clippy::await_holding_lock)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_timed_out_request_is_a_408_problem_and_training_carries_on() {
    let (dir, url) = temp_db();
    let mut config = test_config(&url, 1);
    config.http.timeout = Duration::from_secs(2);
    let app = spawn_with(config).await;
    small_dataset(&app, "d").await;
    let id = app.post_json("/v1/models", &quick("d"), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let ready = app.wait_model(&id, Duration::from_secs(60)).await;
    assert_eq!(ready["status"], "ready", "{ready}");

    // A prediction held in the batcher outlives the timeout, while a new model trains.
    let gate = app.core.predictor().pause();
    let mut cfg = quick("d");
    cfg["restarts"] = json!(2);
    let training = app.post_json("/v1/models", &cfg, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let resp = app
        .post(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "a", "inputs": [[0.1]]}),
        )
        .await;
    assert_eq!(resp.headers()["content-type"], "application/problem+json");
    let body = expect(resp, 408).await;
    assert_eq!(body["type"], "https://mtgp.dev/problems/timeout");
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("--request-timeout-secs")
    );
    drop(gate);

    let trained = app.wait_model(&training, Duration::from_secs(60)).await;
    assert_eq!(trained["status"], "ready", "{trained}");
    app.stop().await;
    drop(dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_adapt_retrain_is_held_to_the_training_cap_and_writes_nothing_when_refused() {
    let (_dir, app) = app_with(|c| c.core.limits.max_training_per_dataset = 1).await;
    small_dataset(&app, "d").await;
    let parent = ready_model(&app, "d").await;
    let adapt = format!("/v1/models/{parent}/adapt");
    let retrain = |task: &str| {
        json!({"task": task, "optimize": "all",
               "observations": [{"values": {"x": 0.2, "y": 0.9}}, {"values": {"x": 1.1, "y": 1.4}}]})
    };
    // The first retrain takes the dataset's only slot; the second is refused like a new model.
    app.post_json(&adapt, &retrain("c"), 202).await;
    let resp = app.post(&adapt, &retrain("e")).await;
    assert_eq!(resp.headers()["content-type"], "application/problem+json");
    let body = expect(resp, 409).await;
    assert!(
        body["detail"]
            .as_str()
            .unwrap()
            .contains("--max-training-per-dataset"),
        "{body}"
    );
    // Refused means nothing written: no model, no task "e".
    let models = app.get_json("/v1/models", 200).await["models"].clone();
    assert_eq!(models.as_array().unwrap().len(), 2, "{models}");
    let tasks = app.get_json("/v1/datasets/d/tasks", 200).await.to_string();
    assert!(
        tasks.contains("\"c\"") && !tasks.contains("\"e\""),
        "{tasks}"
    );
    // A ready-child adaptation trains nothing and is not held to the cap.
    let child = json!({"task": "g", "observations": [{"values": {"x": 0.4, "y": 0.2}}]});
    app.post_json(&adapt, &child, 201).await;
    app.stop().await;
}
