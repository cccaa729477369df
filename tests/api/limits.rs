//! Every configured limit, hit with a small value: its status, a problem naming the field or the
//! limit, `Retry-After` on a shed prediction, and nothing written by a rejected request.

use std::time::Duration;

use mtgp::config::Config;
use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::helpers::*;

/// An app with 0 workers whose config `tune` adjusts.
async fn app_with(tune: impl FnOnce(&mut Config)) -> (tempfile::TempDir, TestApp) {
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

/// Sends a chunked (no `Content-Length`) CSV upload of `body` over a raw connection; returns the
/// status and the response body.
async fn chunked_upload(app: &TestApp, path: &str, body: &[u8]) -> (u16, String) {
    let addr = app.base.trim_start_matches("http://");
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut request = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: text/csv\r\n\
         Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
    )
    .into_bytes();
    for chunk in body.chunks(256) {
        request.extend_from_slice(format!("{:x}\r\n", chunk.len()).as_bytes());
        request.extend_from_slice(chunk);
        request.extend_from_slice(b"\r\n");
    }
    request.extend_from_slice(b"0\r\n\r\n");
    // The server may answer (and close) before reading everything; the answer is what counts.
    let _ = stream.write_all(&request).await;
    let mut response = Vec::new();
    let _ = stream.read_to_end(&mut response).await;
    let text = String::from_utf8_lossy(&response).into_owned();
    let status = text
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map_or(String::new(), |(_, b)| b.to_owned());
    (status, body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bodies_over_the_limit_are_413_problems_for_json_csv_and_chunked_bodies() {
    let (_dir, app) = app_with(|c| c.http.body_limit = 2048).await;
    small_dataset(&app, "d").await;
    let before = counts(&app, "d").await;
    let up = "/v1/datasets/d/observations?create_tasks=true";

    let rows: Vec<Value> = (0..100)
        .map(|i| json!({"task": "new", "values": {"x": i, "y": i}}))
        .collect();
    let body = problem(
        app.post(up, &json!({ "observations": rows })).await,
        413,
        "body",
    )
    .await;
    assert!(body["detail"].as_str().unwrap().contains("2048 bytes"));

    let csv: String = std::iter::once("task,x,y\n".to_owned())
        .chain((0..200).map(|i| format!("new,{i},{i}\n")))
        .collect();
    problem(app.post_csv(up, csv.clone()).await, 413, "body").await;

    let (status, body) = chunked_upload(&app, up, csv.as_bytes()).await;
    assert_eq!(status, 413, "{body}");
    assert!(body.contains("--body-limit-mb"), "{body}");

    // A model config over the limit too (a JSON body of another endpoint).
    let mut cfg = quick("d");
    cfg["name"] = json!("n".repeat(3000));
    problem(app.post("/v1/models", &cfg).await, 413, "body").await;

    // The Open Inference Protocol answers in its own error shape.
    let infer = json!({"parameters": {"task": "a"}, "inputs": [{"name": "x", "datatype": "FP64",
                       "shape": [900, 1], "data": vec![0.5; 900]}]});
    let body = expect(app.post("/v2/models/any/infer", &infer).await, 413).await;
    assert!(
        body["error"].as_str().unwrap().contains("--body-limit-mb"),
        "{body}"
    );

    assert_eq!(counts(&app, "d").await, before);
    assert_eq!(app.get_json("/v1/models", 200).await["models"], json!([]));
    // A small chunked body still goes through.
    let (status, body) = chunked_upload(&app, up, b"task,x,y\nnew,1,2\n").await;
    assert_eq!(status, 201, "{body}");
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_over_the_row_limit_are_422_and_insert_nothing() {
    let (_dir, app) = app_with(|c| c.http.limits.max_upload_rows = 3).await;
    small_dataset_rows_allowed(&app).await;
    let before = counts(&app, "d").await;
    let up = "/v1/datasets/d/observations?create_tasks=true";
    let rows: Vec<Value> = (0..4)
        .map(|i| json!({"task": "new", "values": {"x": i, "y": i}}))
        .collect();
    let body = problem(
        app.post(up, &json!({ "observations": rows })).await,
        422,
        "observations",
    )
    .await;
    assert!(
        body["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("--max-upload-rows"),
        "{body}"
    );
    let csv = "task,x,y\nnew,0,0\nnew,1,1\nnew,2,2\nnew,3,3\n";
    problem(app.post_csv(up, csv).await, 422, "observations").await;
    assert_eq!(counts(&app, "d").await, before);
    // At the limit is fine.
    let csv3 = "task,x,y\nnew,0,0\nnew,1,1\nnew,2,2\n";
    expect(app.post_csv(up, csv3).await, 201).await;
    assert_eq!(counts(&app, "d").await, (before.0 + 3, before.1 + 1));
    app.stop().await;
}

/// Dataset `d` filled three rows at a time (the app's upload limit is 3).
async fn small_dataset_rows_allowed(app: &TestApp) {
    app.post_json(
        "/v1/datasets",
        &json!({"name": "d", "columns": ["x", "y"]}),
        201,
    )
    .await;
    for task in ["a", "b"] {
        for start in [0, 3] {
            let csv: String = std::iter::once("task,x,y\n".to_owned())
                .chain((start..start + 3).map(|i| {
                    let x = i as f64 * 0.5;
                    format!("{task},{x},{}\n", x.sin())
                }))
                .collect();
            expect(
                app.post_csv("/v1/datasets/d/observations?create_tasks=true", csv)
                    .await,
                201,
            )
            .await;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn predictions_over_the_point_limit_are_422_on_every_path() {
    let (_dir, app) = app_with(|c| c.http.limits.max_predict_points = 2).await;
    small_dataset(&app, "d").await;
    let id = ready_model(&app, "d").await;
    let predict = format!("/v1/models/{id}/predict");
    problem(
        app.post(
            &predict,
            &json!({"task": "a", "inputs": [[0.1], [0.2], [0.3]]}),
        )
        .await,
        422,
        "inputs",
    )
    .await;
    app.post_json(
        &predict,
        &json!({"task": "a", "inputs": [[0.1], [0.2]]}),
        200,
    )
    .await;

    let rows: Vec<Value> = (0..3)
        .map(|i| json!({"values": {"x": i, "y": 0.5}}))
        .collect();
    problem(
        app.post(
            &format!("/v1/models/{id}/evaluate"),
            &json!({"task": "a", "observations": rows}),
        )
        .await,
        422,
        "observations",
    )
    .await;

    let infer = |n: usize| {
        json!({"parameters": {"task": "a"}, "inputs": [{"name": "x", "datatype": "FP64",
               "shape": [n, 1], "data": vec![0.25; n]}]})
    };
    let body = expect(
        app.post(&format!("/v2/models/{id}/infer"), &infer(3)).await,
        422,
    )
    .await;
    assert!(
        body["error"]
            .as_str()
            .unwrap()
            .contains("--max-predict-points"),
        "{body}"
    );
    app.post_json(&format!("/v2/models/{id}/infer"), &infer(2), 200)
        .await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn restarts_and_iterations_over_their_limits_are_422_and_queue_nothing() {
    let (_dir, app) = app_with(|c| {
        c.http.limits.max_restarts = 2;
        c.http.limits.max_iterations = 50;
    })
    .await;
    small_dataset(&app, "d").await;
    let mut cfg = quick("d");
    cfg["restarts"] = json!(3);
    cfg["max_iterations"] = json!(51);
    let body = problem(app.post("/v1/models", &cfg).await, 422, "restarts").await;
    let fields: Vec<&str> = body["errors"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["field"].as_str())
        .collect();
    assert!(fields.contains(&"max_iterations"), "{body}");
    assert!(body.to_string().contains("--max-restarts"), "{body}");
    assert_eq!(app.get_json("/v1/models", 200).await["models"], json!([]));

    cfg["restarts"] = json!(2);
    cfg["max_iterations"] = json!(50);
    app.post_json("/v1/models", &cfg, 202).await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dataset_at_its_training_cap_refuses_a_new_model_with_409() {
    let (_dir, app) = app_with(|c| c.http.limits.max_training_per_dataset = 1).await;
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
    while app.service.batcher.queued(id) < n {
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
    let gate = app.service.batcher.pause();
    let held = tokio::spawn({
        let (client, url, body) = (app.client.clone(), app.url(&predict), one.clone());
        async move { client.post(url).json(&body).send().await.unwrap() }
    });
    until_queued(&app, &id, 1).await;

    let resp = app.post(&predict, &one).await;
    assert_eq!(resp.headers()["retry-after"], "3");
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
    assert_eq!(held.await.unwrap().status(), 200);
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
    let gate = app.service.batcher.pause();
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
    let (_dir, app) = app_with(|c| c.http.limits.max_training_per_dataset = 1).await;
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
