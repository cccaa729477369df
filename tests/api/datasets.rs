//! Datasets, tasks, JSON uploads, paging, request ids and metrics.

use serde_json::{Value, json};

use crate::helpers::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn datasets_by_id_or_name_json_uploads_and_cursor_paging() {
    let app = spawn_app(0).await;
    let d = app
        .post_json(
            "/v1/datasets",
            &json!({"name": "tiny", "columns": ["x", "y"], "description": "two columns"}),
            201,
        )
        .await;
    let id = d["id"].as_str().unwrap();
    assert_eq!(
        app.get_json(&format!("/v1/datasets/{id}"), 200).await["name"],
        "tiny"
    );
    assert_eq!(app.get_json("/v1/datasets/tiny", 200).await["id"], d["id"]);
    let t = app
        .post_json(
            "/v1/datasets/tiny/tasks",
            &json!({"name": "a", "attributes": {"load_g": 5}}),
            201,
        )
        .await;
    assert_eq!(t["observation_count"], 0);

    let rows: Vec<Value> = (0..250)
        .map(|i| json!({"task": if i % 2 == 0 { "a" } else { "b" }, "values": {"x": i, "y": 0.5 * i as f64}}))
        .collect();
    expect(
        app.post(
            "/v1/datasets/tiny/observations",
            &json!({"observations": rows.clone()}),
        )
        .await,
        422,
    )
    .await;
    let ins = app
        .post_json(
            "/v1/datasets/tiny/observations?create_tasks=true",
            &json!({"observations": rows}),
            201,
        )
        .await;
    assert_eq!(ins["inserted"], 250);
    let tasks = app.get_json("/v1/datasets/tiny/tasks", 200).await;
    let counts: Vec<(String, i64)> = tasks["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["name"].as_str().unwrap().to_owned(),
                t["observation_count"].as_i64().unwrap(),
            )
        })
        .collect();
    assert_eq!(counts, [("a".to_owned(), 125), ("b".to_owned(), 125)]);

    // Page through task b, 50 at a time: every row once, in order.
    let mut xs = Vec::new();
    let mut cursor: Option<String> = None;
    let mut pages = 0;
    loop {
        let q = cursor
            .as_ref()
            .map_or(String::new(), |c| format!("&cursor={c}"));
        let page = app
            .get_json(
                &format!("/v1/datasets/tiny/observations?task=b&limit=50{q}"),
                200,
            )
            .await;
        pages += 1;
        for o in page["observations"].as_array().unwrap() {
            assert_eq!(o["task"], "b");
            assert_eq!(
                o["values"]["y"].as_f64().unwrap(),
                0.5 * o["values"]["x"].as_f64().unwrap()
            );
            xs.push(o["values"]["x"].as_f64().unwrap() as i64);
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_owned()),
            None => break,
        }
    }
    assert_eq!(pages, 3);
    assert_eq!(xs, (0..250).filter(|i| i % 2 == 1).collect::<Vec<i64>>());
    // An unknown task is a 422 naming `task`, not an empty page.
    let unknown = expect(app.get("/v1/datasets/tiny/observations?task=c").await, 422).await;
    assert_eq!(unknown["errors"][0]["field"], "task", "{unknown}");

    let list = app.get_json("/v1/datasets", 200).await;
    assert_eq!(list["datasets"][0]["observation_count"], 250);
    let del = app
        .client
        .delete(app.url("/v1/datasets/tiny"))
        .send()
        .await
        .unwrap();
    assert_eq!(del.status(), 204);
    expect(app.get("/v1/datasets/tiny").await, 404).await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn request_ids_travel_and_metrics_use_route_templates() {
    let app = spawn_app(0).await;
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("x-request-id", "abc-123")
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["x-request-id"], "abc-123");
    let r = app.get("/readyz").await;
    assert!(r.headers().contains_key("x-request-id"));
    assert_eq!(r.status(), 200);
    expect(app.get("/v1/datasets/nope-1").await, 404).await;
    let text = app.get("/metrics").await.text().await.unwrap();
    assert!(text.contains("mtgp_http_requests_total{route=\"/v1/datasets/{dataset}\",method=\"GET\",status=\"404\"}"), "{text}");
    assert!(text.contains("mtgp_http_request_duration_seconds_bucket"));
    assert!(text.contains("mtgp_jobs{state=\"queued\"} 0"));
    assert!(!text.contains("nope-1"));
    assert_eq!(app.get_json("/v2/health/live", 200).await["live"], true);
    app.stop().await;
}
