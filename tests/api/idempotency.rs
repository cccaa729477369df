//! `Idempotency-Key`: a retried storing request stores once and gets the first answer, also
//! when the process was killed between the commit and the answer.

use std::time::Duration;

use serde_json::{Value, json};

use crate::helpers::*;
use crate::spawned::{Proc, free_port, wait_up};

/// POSTs `body` to `url` with `key`.
async fn send_keyed(
    client: &reqwest::Client,
    url: &str,
    key: &str,
    body: &Value,
) -> reqwest::Response {
    client
        .post(url)
        .header("idempotency-key", key)
        .json(body)
        .send()
        .await
        .expect("request")
}

/// POSTs `body` to `url` with `key`; the status, the replay header and the JSON answer.
async fn keyed(client: &reqwest::Client, url: &str, key: &str, body: &Value) -> (u16, bool, Value) {
    let r = send_keyed(client, url, key, body).await;
    let status = r.status().as_u16();
    let replayed = r
        .headers()
        .get("idempotent-replayed")
        .is_some_and(|v| v == "true");
    (status, replayed, r.json().await.unwrap_or(Value::Null))
}

/// The `Location` of a keyed POST's answer.
async fn location_of(client: &reqwest::Client, url: &str, key: &str, body: &Value) -> String {
    let r = send_keyed(client, url, key, body).await;
    let location = r.headers().get("location").expect("a Location header");
    location.to_str().unwrap().to_owned()
}

fn json_rows(csv: &str, task: &str, take: usize) -> Vec<Value> {
    let (_, rows) = split_task(csv, task);
    rows.iter()
        .take(take)
        .map(|r| {
            let mut row = values_row(r, &COLUMNS);
            row["task"] = json!(task);
            row
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_storing_post_stores_once_under_a_key() {
    let app = spawn_app(1).await;
    let c = &app.client;
    let csv = simulated_csv("small");

    // A dataset: the retry is the first answer, not a 409 for the name.
    let create = json!({"name": "bha", "columns": COLUMNS});
    let first = keyed(c, &app.url("/v1/datasets"), "d-1", &create).await;
    assert_eq!((first.0, first.1), (201, false));
    let again = keyed(c, &app.url("/v1/datasets"), "d-1", &create).await;
    assert_eq!(again, (201, true, first.2.clone()));
    // Once what a key made is deleted, the key is forgotten: its retry stores again.
    let gone = json!({"name": "gone", "columns": ["a"]});
    let made = keyed(c, &app.url("/v1/datasets"), "g-1", &gone).await;
    let gone_id = made.2["id"].as_str().unwrap().to_owned();
    let r = app
        .client
        .delete(app.url(&format!("/v1/datasets/{gone_id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let again = keyed(c, &app.url("/v1/datasets"), "g-1", &gone).await;
    assert_eq!((again.0, again.1), (201, false));
    assert_ne!(again.2["id"], made.2["id"]);

    // Without a key too, a created resource says where it is.
    let plain = app
        .post("/v1/datasets", &json!({"name": "other", "columns": ["a"]}))
        .await;
    let plain_location = plain.headers()["location"].to_str().unwrap().to_owned();
    let plain_id = expect(plain, 201).await["id"].as_str().unwrap().to_owned();
    assert_eq!(plain_location, format!("/v1/datasets/{plain_id}"));
    // The replay says where the resource is, as the first answer did.
    let dataset = first.2["id"].as_str().unwrap();
    assert_eq!(
        location_of(c, &app.url("/v1/datasets"), "d-1", &create).await,
        format!("/v1/datasets/{dataset}")
    );

    // Rows: stored once.
    let rows = json_rows(csv, "0g", 51);
    let upload = json!({"observations": rows});
    let url = app.url("/v1/datasets/bha/observations?create_tasks=true");
    let first = keyed(c, &url, "u-1", &upload).await;
    assert_eq!(first, (201, false, json!({"inserted": 51})));
    let again = keyed(c, &url, "u-1", &upload).await;
    assert_eq!(again, (201, true, json!({"inserted": 51})));
    assert_eq!(
        app.get_json("/v1/datasets/bha", 200).await["observation_count"],
        51
    );
    // The same key with another request: refused, nothing stored.
    let other = json!({"observations": json_rows(csv, "0g", 3)});
    let refused = keyed(c, &url, "u-1", &other).await;
    assert_eq!(refused.0, 422);
    assert_eq!(refused.2["errors"][0]["field"], "Idempotency-Key");
    assert_eq!(
        app.get_json("/v1/datasets/bha", 200).await["observation_count"],
        51
    );
    // A key that is not one.
    let bad = keyed(c, &url, "has space", &upload).await;
    assert_eq!(
        (bad.0, bad.2["errors"][0]["field"].as_str()),
        (422, Some("Idempotency-Key"))
    );

    // A task.
    let task = json!({"name": "empty", "attributes": {"load_g": 1}});
    let url = app.url("/v1/datasets/bha/tasks");
    let first = keyed(c, &url, "t-1", &task).await;
    assert_eq!(first.0, 201);
    assert_eq!(keyed(c, &url, "t-1", &task).await, (201, true, first.2));

    // The rest of the simulator's rows, then a model: one model, one answer.
    let (train, _) = split_task(csv, "430g");
    let train: String = train
        .lines()
        .filter(|l| !l.starts_with("0g,"))
        .map(|l| format!("{l}\n"))
        .collect();
    expect(
        app.post_csv("/v1/datasets/bha/observations?create_tasks=true", train)
            .await,
        201,
    )
    .await;
    let config = quick_config("bha", &["c4"]);
    let first = keyed(c, &app.url("/v1/models"), "m-1", &config).await;
    assert_eq!((first.0, first.2["status"].as_str()), (202, Some("queued")));
    assert_eq!(
        keyed(c, &app.url("/v1/models"), "m-1", &config).await,
        (202, true, first.2.clone())
    );
    let id = first.2["id"].as_str().unwrap().to_owned();
    assert_eq!(
        location_of(c, &app.url("/v1/models"), "m-1", &config).await,
        format!("/v1/models/{id}")
    );
    app.wait_model(&id, Duration::from_secs(120)).await;
    assert_eq!(
        app.get_json("/v1/models", 200).await["models"]
            .as_array()
            .unwrap()
            .len(),
        1
    );

    // An adaptation: one child, its rows stored once.
    let (_, held) = split_task(csv, "430g");
    let three: Vec<Value> = [0, 25, 50]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let adapt = json!({"task": "430g", "observations": three});
    let url = app.url(&format!("/v1/models/{id}/adapt"));
    let first = keyed(c, &url, "a-1", &adapt).await;
    assert_eq!(first.0, 201);
    assert_eq!(keyed(c, &url, "a-1", &adapt).await, (201, true, first.2));
    assert_eq!(
        app.get_json("/v1/models", 200).await["models"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    let tasks = app.get_json("/v1/datasets/bha/tasks", 200).await;
    let new = tasks["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "430g")
        .unwrap()
        .clone();
    assert_eq!(new["observation_count"], 3);
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_retry_after_a_kill_between_commit_and_answer_stores_nothing_again() {
    let (dir, url) = temp_db();
    let port = free_port();
    let base = format!("http://127.0.0.1:{port}");
    let client = reqwest::Client::new();
    let get = |path: String| {
        let client = client.clone();
        async move {
            client
                .get(path)
                .send()
                .await
                .unwrap()
                .json::<Value>()
                .await
                .unwrap()
        }
    };
    // This process commits every keyed write and never answers it.
    let mut server = Proc::serve(&url, port, 1, &[("MTGP_FAULT_HANG_AFTER_COMMIT", "1")]);
    wait_up(&client, &base).await;
    let csv = simulated_csv("small");
    let (train, held) = split_task(csv, "430g");
    let columns = json!({"name": "bha", "columns": COLUMNS});
    let r = client
        .post(format!("{base}/v1/datasets"))
        .json(&columns)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let r = client
        .post(format!(
            "{base}/v1/datasets/bha/observations?create_tasks=true"
        ))
        .header("content-type", "text/csv")
        .body(train)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let config = quick_config("bha", &["c4"]);
    let r = client
        .post(format!("{base}/v1/models"))
        .json(&config)
        .send()
        .await
        .unwrap();
    let parent = r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
    loop {
        let m = get(format!("{base}/v1/models/{parent}")).await;
        if m["status"] == "ready" {
            break;
        }
        assert!(tokio::time::Instant::now() < deadline, "{m}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    // Two keyed writes, an upload and an adaptation: each commits, neither answers.
    let upload = json!({"observations": json_rows(csv, "0g", 5)});
    let target = format!("{base}/v1/datasets/bha/observations");
    let three: Vec<Value> = [0, 25, 50]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let adapt = json!({"task": "430g", "observations": three});
    let adapt_target = format!("{base}/v1/models/{parent}/adapt");
    let mut hung = Vec::new();
    for (target, key, body) in [
        (&target, "upload-key", &upload),
        (&adapt_target, "adapt-key", &adapt),
    ] {
        let (client, target, body) = (client.clone(), target.clone(), body.clone());
        hung.push(tokio::spawn(async move {
            client
                .post(target)
                .header("idempotency-key", key)
                .json(&body)
                .timeout(Duration::from_secs(60))
                .send()
                .await
        }));
    }
    let store = open_store(&url).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    for key in ["upload-key", "adapt-key"] {
        while store.kept_answer(key).await.unwrap().is_none() {
            assert!(
                tokio::time::Instant::now() < deadline,
                "{key}: never committed"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    let child = store
        .kept_answer("adapt-key")
        .await
        .unwrap()
        .unwrap()
        .resource;
    store.close().await;
    server.kill9();
    for h in hung {
        assert!(h.await.unwrap().is_err(), "the killed server answered");
    }

    // The robot retries against the restarted service: the first answer, nothing stored again.
    let _server = Proc::serve(&url, port, 0, &[]);
    wait_up(&client, &base).await;
    let (status, replayed, body) = keyed(&client, &target, "upload-key", &upload).await;
    assert_eq!(
        (status, replayed, body),
        (201, true, json!({"inserted": 5}))
    );
    let (status, replayed, body) = keyed(&client, &adapt_target, "adapt-key", &adapt).await;
    assert_eq!((status, replayed), (201, true));
    assert_eq!(
        (body["id"].as_str(), body["status"].as_str()),
        (Some(child.as_str()), Some("ready"))
    );
    // And again: the answer is now the kept one.
    assert_eq!(
        keyed(&client, &adapt_target, "adapt-key", &adapt).await.2,
        body
    );
    let models = get(format!("{base}/v1/models")).await;
    assert_eq!(
        models["models"].as_array().unwrap().len(),
        2,
        "one parent, one child"
    );
    let d = get(format!("{base}/v1/datasets/bha")).await;
    assert_eq!(d["observation_count"], 255 + 5 + 3);
    drop(dir);
}
