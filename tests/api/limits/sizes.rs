//! Limits on how large one request may be: body bytes (JSON, CSV and chunked bodies), rows per
//! upload, points per prediction, restarts and iterations per model.

use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use super::{app_with, counts, problem, quick, ready_model, small_dataset};
use crate::helpers::*;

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
    let refused = app.post_csv(up, csv.clone()).await;
    // Unread body bytes are left on the connection, so the server closes it.
    assert_eq!(refused.headers()["connection"], "close");
    problem(refused, 413, "body").await;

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
    let refused = app.post("/v2/models/any/infer", &infer).await;
    assert_eq!(refused.headers()["connection"], "close");
    let body = expect(refused, 413).await;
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
    let (_dir, app) = app_with(|c| c.core.limits.max_upload_rows = 3).await;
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
    let (_dir, app) = app_with(|c| c.core.limits.max_predict_points = 2).await;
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
        c.core.limits.max_restarts = 2;
        c.core.limits.max_iterations = 50;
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
