//! Crash recovery across processes: `kill -9` the real binary mid-fit and restart it; a separate
//! `mtgp worker` process trains what `serve` queues, keeps its job while another `serve` starts,
//! hands it back on SIGTERM, and loses it to the queue only once it is dead.

use std::time::Duration;

use serde_json::{Value, json};

use crate::helpers::*;
use crate::spawned::{Proc, free_port, wait_up};

/// Fast heartbeats; the default 30 s lease, so only start-up recovery or a dead pid can explain
/// a job handed back within the test.
const FAST: [(&str, &str); 2] = [("MTGP_HEARTBEAT_MS", "50"), ("MTGP_POLL_MS", "50")];

async fn model(client: &reqwest::Client, base: &str, id: &str) -> Value {
    client
        .get(format!("{base}/v1/models/{id}"))
        .send()
        .await
        .expect("request")
        .json()
        .await
        .expect("JSON")
}

/// Polls until `done` holds for the model (two minutes at most).
async fn wait_model(
    client: &reqwest::Client,
    base: &str,
    id: &str,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
    loop {
        let m = model(client, base, id).await;
        if done(&m) {
            return m;
        }
        assert!(tokio::time::Instant::now() < deadline, "gave up on: {m}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn settled(m: &Value) -> bool {
    !matches!(m["status"].as_str(), Some("queued" | "training"))
}

async fn upload_small(client: &reqwest::Client, base: &str) {
    let created = client
        .post(format!("{base}/v1/datasets"))
        .json(&json!({"name": "bha", "columns": COLUMNS}))
        .send()
        .await
        .unwrap();
    assert_eq!(created.status(), 201);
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
}

async fn create_model(client: &reqwest::Client, base: &str, cfg: &Value) -> String {
    let m: Value = client
        .post(format!("{base}/v1/models"))
        .json(cfg)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    m["id"].as_str().expect("model id").to_owned()
}

/// (state, attempts) of the model's only job, read from the database directly.
async fn job_of(url: &str, id: &str) -> (String, i64) {
    let store = open_store(url).await;
    let jobs = store.jobs_of(id).await.unwrap();
    store.close().await;
    (jobs[0].state.to_string(), jobs[0].attempts)
}

/// Whether the database's write lock is free now: a `BEGIN IMMEDIATE` that does not wait
/// (SQLite's; PostgreSQL has no lock of the whole database).
async fn write_lock_free(url: &str) -> bool {
    use sqlx::Connection;
    use std::str::FromStr;
    if !url.starts_with("sqlite:") {
        return true;
    }
    let options = sqlx::sqlite::SqliteConnectOptions::from_str(url)
        .expect("a SQLite URL")
        .busy_timeout(Duration::ZERO);
    let Ok(mut conn) = sqlx::SqliteConnection::connect_with(&options).await else {
        return false;
    };
    let free = sqlx::query("BEGIN IMMEDIATE")
        .execute(&mut conn)
        .await
        .is_ok();
    if free {
        sqlx::query("ROLLBACK").execute(&mut conn).await.ok();
    }
    conn.close().await.ok();
    free
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_mid_fit_then_restart_ends_with_the_model_ready() {
    let (_dir, url) = temp_db();
    let port = free_port();
    let base = format!("http://127.0.0.1:{port}");
    let client = reqwest::Client::new();
    let mut server = Proc::serve(&url, port, 1, &FAST);
    wait_up(&client, &base).await;
    upload_small(&client, &base).await;
    let cfg = json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"], "restarts": 3, "max_iterations": 40, "seed": 3});
    let id = create_model(&client, &base, &cfg).await;

    // Wait for the first progress write, then kill -9.
    let m = wait_model(&client, &base, &id, |m| {
        m["progress"]["iteration"].is_number() || settled(m)
    })
    .await;
    assert_eq!(m["status"], "training", "finished before the kill");
    server.kill9();
    assert_eq!(job_of(&url, &id).await, ("running".to_owned(), 1));

    let _server = Proc::serve(&url, port, 1, &FAST);
    wait_up(&client, &base).await;
    let model = wait_model(&client, &base, &id, settled).await;
    assert_eq!(model["status"], "ready", "{model}");
    assert_eq!(model["training"]["outputs"]["c4"]["n"], 306);
    assert_eq!(job_of(&url, &id).await.1, 2);
    let p = client
        .post(format!("{base}/v1/models/{id}/predict"))
        .json(&json!({"task": "0g", "inputs": [[0.5]]}))
        .send()
        .await
        .unwrap();
    assert_eq!(p.status(), 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_separate_worker_trains_keeps_its_job_and_loses_it_only_when_dead() {
    let (_dir, url) = temp_db();
    let (port, port2) = (free_port(), free_port());
    let (base, base2) = (
        format!("http://127.0.0.1:{port}"),
        format!("http://127.0.0.1:{port2}"),
    );
    let client = reqwest::Client::new();
    // Both processes open the fresh file at once: one migrates, the other finds it migrated.
    let _api = Proc::serve(&url, port, 0, &FAST);
    let mut worker = Proc::worker(&url, 1, &FAST);
    wait_up(&client, &base).await;
    upload_small(&client, &base).await;

    // The API process has no workers: only the worker process can train this.
    let quick = json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"], "restarts": 1,
                       "max_iterations": 20, "seed": 3, "tasks": ["0g", "600g"]});
    let a = create_model(&client, &base, &quick).await;
    let m = wait_model(&client, &base, &a, settled).await;
    assert_eq!(m["status"], "ready", "{m}");
    assert_eq!(job_of(&url, &a).await, ("succeeded".to_owned(), 1));

    // SIGTERM mid-fit: the worker exits cleanly and the job is queued again, its claim not counted.
    let slow = json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"], "restarts": 3,
                      "max_iterations": 40, "seed": 3});
    let b = create_model(&client, &base, &slow).await;
    let m = wait_model(&client, &base, &b, |m| m["status"] != "queued").await;
    assert_eq!(m["status"], "training", "{m}");
    worker.signal("TERM");
    assert!(worker.wait().success());
    assert_eq!(job_of(&url, &b).await, ("queued".to_owned(), 0));

    // A new worker takes it; freeze that worker so the fit cannot end on its own.
    let mut worker = Proc::worker(&url, 1, &FAST);
    wait_model(&client, &base, &b, |m| m["status"] == "training").await;
    for _ in 0..200 {
        if job_of(&url, &b).await.0 == "running" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Frozen between its writes: stopped inside a write transaction (a heartbeat's), it would
    // hold the database's write lock for the rest of the test.
    let mut tries = 0;
    loop {
        worker.signal("STOP");
        if write_lock_free(&url).await {
            break;
        }
        worker.signal("CONT");
        tries += 1;
        assert!(tries < 500, "the write lock was never free");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    assert_eq!(job_of(&url, &b).await, ("running".to_owned(), 1));

    // A second serve with a worker of its own starts up and sweeps: the live worker keeps its job.
    let _api2 = Proc::serve(&url, port2, 1, &FAST);
    wait_up(&client, &base2).await;
    let quick2 = json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"], "restarts": 1,
                        "max_iterations": 20, "seed": 4, "tasks": ["0g", "600g"]});
    let c = create_model(&client, &base2, &quick2).await;
    let m = wait_model(&client, &base2, &c, settled).await;
    assert_eq!(m["status"], "ready", "{m}");
    assert_eq!(job_of(&url, &b).await, ("running".to_owned(), 1));

    // Dead, it loses the job at once (the lease has 30 s left): the second serve finishes it.
    worker.kill9();
    let m = wait_model(&client, &base, &b, settled).await;
    assert_eq!(m["status"], "ready", "{m}");
    assert_eq!(m["training"]["outputs"]["c4"]["n"], 306);
    assert_eq!(job_of(&url, &b).await, ("succeeded".to_owned(), 2));
}
