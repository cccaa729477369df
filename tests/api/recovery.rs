//! Crash recovery: `kill -9` the real binary mid-fit, restart it, and the model becomes ready. The
//! lease is the default 30 s: the restarted process hands the dead one's job back at start-up.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::json;

use crate::helpers::*;

fn serve(db_url: &str, port: u16) -> Child {
    Command::new(binary())
        .args([
            "serve",
            "--addr",
            &format!("127.0.0.1:{port}"),
            "--database-url",
            db_url,
            "--workers",
            "1",
        ])
        .env("MTGP_HEARTBEAT_MS", "50")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawning mtgp serve")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

async fn wait_up(client: &reqwest::Client, base: &str) {
    for _ in 0..200 {
        if client
            .get(format!("{base}/readyz"))
            .send()
            .await
            .is_ok_and(|r| r.status() == 200)
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("the server did not come up");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_mid_fit_then_restart_ends_with_the_model_ready() {
    let (_dir, url) = temp_db();
    let port = free_port();
    let base = format!("http://127.0.0.1:{port}");
    let client = reqwest::Client::new();
    let mut child = serve(&url, port);
    wait_up(&client, &base).await;

    client
        .post(format!("{base}/v1/datasets"))
        .json(&json!({"name": "bha", "columns": COLUMNS}))
        .send()
        .await
        .unwrap();
    let up = client
        .post(format!(
            "{base}/v1/datasets/bha/observations?create_tasks=true"
        ))
        .header("content-type", "text/csv")
        .body(simulated_csv("small").to_owned())
        .send()
        .await
        .unwrap();
    assert_eq!(up.status(), 201);
    let cfg = json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"], "restarts": 3, "max_iterations": 40, "seed": 3});
    let m: serde_json::Value = client
        .post(format!("{base}/v1/models"))
        .json(&cfg)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = m["id"].as_str().unwrap().to_owned();

    // Wait for the first progress write, then kill -9.
    loop {
        let m: serde_json::Value = client
            .get(format!("{base}/v1/models/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if m["progress"]["iteration"].is_number() {
            break;
        }
        assert_eq!(
            m["status"].as_str().map(|s| s == "ready"),
            Some(false),
            "finished before the kill"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    child.kill().expect("SIGKILL");
    child.wait().unwrap();

    let store = open_store(&url).await;
    let jobs = store.jobs_of(&id).await.unwrap();
    assert_eq!((jobs[0].state.as_str(), jobs[0].attempts), ("running", 1));
    store.close().await;

    let mut child = serve(&url, port);
    wait_up(&client, &base).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
    let model = loop {
        let m: serde_json::Value = client
            .get(format!("{base}/v1/models/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if !matches!(m["status"].as_str(), Some("queued" | "training")) {
            break m;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "not ready after restart: {m}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(model["status"], "ready", "{model}");
    assert_eq!(model["training"]["outputs"]["c4"]["n"], 306);
    let store = open_store(&url).await;
    assert_eq!(store.jobs_of(&id).await.unwrap()[0].attempts, 2);
    let p = client
        .post(format!("{base}/v1/models/{id}/predict"))
        .json(&json!({"task": "0g", "inputs": [[0.5]]}))
        .send()
        .await
        .unwrap();
    assert_eq!(p.status(), 200);
    child.kill().unwrap();
    child.wait().unwrap();
}
