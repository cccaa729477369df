//! Several processes on one database, as a scaled-out deployment runs them: two `serve` replicas
//! without workers and two `mtgp worker` processes. Models created through both replicas at once
//! all end ready, one worker is `kill -9`ed mid-fit and its job finishes on the other, the job
//! history never shows a job held by two claims at once, concurrent uploads through both replicas
//! lose and duplicate no row, both replicas predict alike, and a model deleted through one is
//! refused by the other within the stated bound. On PostgreSQL (target `api_postgres`) this is the
//! deployment of `deploy/docker-compose.postgres.yml`; on SQLite the same processes share a file.

use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::helpers::*;
use crate::spawned::{Proc, free_port, wait_up};

/// Fast heartbeats and polls; a short lease, so that even a claim whose holder could not be
/// proven dead would come back quickly.
const FAST: [(&str, &str); 3] = [
    ("MTGP_HEARTBEAT_MS", "50"),
    ("MTGP_POLL_MS", "100"),
    ("MTGP_LEASE_SECS", "3"),
];

const MODELS: usize = 20;

async fn send(request: reqwest::RequestBuilder) -> (u16, Value) {
    let response = request.send().await.expect("request");
    let status = response.status().as_u16();
    let text = response.text().await.expect("body");
    (status, serde_json::from_str(&text).unwrap_or(Value::Null))
}

/// Two `serve` replicas without workers on `url` with `env`, up; their base URLs.
async fn replicas(
    client: &reqwest::Client,
    url: &str,
    env: &[(&str, &str)],
) -> (Vec<Proc>, Vec<String>) {
    let ports = [free_port(), free_port()];
    let serves = ports
        .iter()
        .map(|&port| Proc::serve(url, port, 0, env))
        .collect();
    let bases: Vec<String> = ports
        .iter()
        .map(|port| format!("http://127.0.0.1:{port}"))
        .collect();
    for base in &bases {
        wait_up(client, base).await;
    }
    (serves, bases)
}

/// A model config on one output that takes a moment to fit (so a worker can be killed mid-fit).
fn config(output: &str, seed: u64) -> Value {
    json!({"dataset": "bha", "inputs": ["p1"], "outputs": [output], "restarts": 2,
           "max_iterations": 60, "seed": seed})
}

/// Creates dataset `bha` through `through[0]` and uploads the small preset through `through[1]`,
/// with `authorization` unless empty.
async fn upload_small(client: &reqwest::Client, through: [&str; 2], authorization: &str) {
    let with_auth = |r: reqwest::RequestBuilder| {
        if authorization.is_empty() {
            r
        } else {
            r.header("authorization", authorization)
        }
    };
    let created = with_auth(client.post(format!("{}/v1/datasets", through[0])))
        .json(&json!({"name": "bha", "columns": COLUMNS}));
    assert_eq!(send(created).await.0, 201);
    let uploaded = with_auth(client.post(format!(
        "{}/v1/datasets/bha/observations?create_tasks=true",
        through[1]
    )))
    .header("content-type", "text/csv")
    .body(simulated_csv("small").to_owned());
    assert_eq!(send(uploaded).await.0, 201);
}

/// Rows of task `task` whose first value is `tag + i` (unique across uploads).
fn rows_csv(task: &str, tag: usize, n: usize) -> String {
    let mut csv = format!("task,{}\n", COLUMNS.join(","));
    for i in 0..n {
        let p1 = (tag * 1000 + i) as f64;
        csv.push_str(&format!("{task},{p1},0,0,0,0,0,1,2,3,4,5,6\n"));
    }
    csv
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_replicas_and_two_workers_share_one_database() {
    let (_db, url) = temp_db();
    let client = reqwest::Client::new();
    let env = [FAST.as_slice(), &[("MTGP_MAX_TRAINING_PER_DATASET", "64")]].concat();
    let (serves, bases) = replicas(&client, &url, &env).await;
    let mut workers = [Proc::worker(&url, 1, &FAST), Proc::worker(&url, 1, &FAST)];

    upload_small(&client, [&bases[0], &bases[1]], "").await;

    // Models created through both replicas at once.
    let outputs = ["c1", "c2", "c3", "c4", "c5", "c6"];
    let created = futures_join(
        (0..MODELS)
            .map(|i| {
                let request = client
                    .post(format!("{}/v1/models", bases[i % 2]))
                    .json(&config(outputs[i % outputs.len()], i as u64));
                async move { send(request).await }
            })
            .collect(),
    )
    .await;
    let ids: Vec<String> = created
        .into_iter()
        .map(|(status, body)| {
            assert_eq!(status, 202, "{body}");
            body["id"].as_str().expect("id").to_owned()
        })
        .collect();

    // Kill the first worker while it holds a claim.
    let store = open_store(&url).await;
    let victim = format!(":{}:", workers[0].pid());
    let deadline = Instant::now() + Duration::from_secs(60);
    while !store
        .running_owners()
        .await
        .unwrap()
        .iter()
        .any(|o| o.contains(&victim))
    {
        assert!(Instant::now() < deadline, "the first worker never claimed");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    workers[0].kill9();

    // Every model ends ready, the killed worker's job included.
    let deadline = Instant::now() + Duration::from_secs(300);
    for (i, id) in ids.iter().enumerate() {
        loop {
            let (_, m) = send(client.get(format!("{}/v1/models/{id}", bases[i % 2]))).await;
            match m["status"].as_str() {
                Some("ready") => break,
                Some("queued" | "training") => {}
                other => panic!("model {id} ended {other:?}: {m}"),
            }
            assert!(Instant::now() < deadline, "model {id} still {m}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    // No job was ever held by two claims at once: its history alternates a claim and the end
    // of that same claim.
    let events = store.job_events().await.unwrap();
    let mut open: HashMap<i64, (i64, String)> = HashMap::new();
    let mut claims_of_victim = 0;
    for e in &events {
        if e.event == "claimed" {
            if let Some(held) = open.get(&e.job_id) {
                panic!("job {} claimed by {:?} while {held:?} held it", e.job_id, e);
            }
            claims_of_victim += usize::from(e.owner.contains(&victim));
            open.insert(e.job_id, (e.attempt, e.owner.clone()));
        } else {
            let held = open.remove(&e.job_id);
            assert_eq!(
                held,
                Some((e.attempt, e.owner.clone())),
                "job {} ended a claim it was not under: {e:?}",
                e.job_id
            );
        }
    }
    assert!(open.is_empty(), "claims never ended: {open:?}");
    assert!(claims_of_victim >= 1);
    assert!(
        events
            .iter()
            .any(|e| e.owner.contains(&victim) && e.event == "expired"),
        "the killed worker's claim was not taken back: {events:?}"
    );

    // Concurrent uploads through both replicas: every row lands once.
    let uploads = futures_join(
        (0..10)
            .map(|u| {
                let request = client
                    .post(format!(
                        "{}/v1/datasets/bha/observations?create_tasks=true",
                        bases[u % 2]
                    ))
                    .header("content-type", "text/csv")
                    .body(rows_csv(&format!("extra{}", u % 3), u + 1, 40));
                async move { send(request).await }
            })
            .collect(),
    )
    .await;
    for (status, body) in &uploads {
        assert_eq!(*status, 201, "{body}");
    }
    let dataset = store.dataset("bha").await.unwrap();
    let rows = store.all_observations(&dataset.id).await.unwrap();
    let mut per_tag: BTreeMap<usize, usize> = BTreeMap::new();
    for row in rows.iter().filter(|r| r.task.starts_with("extra")) {
        *per_tag
            .entry(row.values[0].unwrap() as usize / 1000)
            .or_default() += 1;
        // The task matches the upload the row came from.
        let tag = row.values[0].unwrap() as usize / 1000;
        assert_eq!(row.task, format!("extra{}", (tag - 1) % 3));
    }
    assert_eq!(per_tag, (1..=10).map(|t| (t, 40)).collect());
    let p1s: std::collections::HashSet<u64> = rows
        .iter()
        .filter(|r| r.task.starts_with("extra"))
        .map(|r| r.values[0].unwrap() as u64)
        .collect();
    assert_eq!(p1s.len(), 400, "a row was stored twice");

    // Both replicas predict alike.
    let body = json!({"task": "430g", "inputs": [[0.1], [0.7], [1.3]]});
    let predictions: Vec<(u16, Value)> = futures_join(
        bases
            .iter()
            .map(|base| {
                let request = client
                    .post(format!("{base}/v1/models/{}/predict", ids[0]))
                    .json(&body);
                async move { send(request).await }
            })
            .collect(),
    )
    .await;
    assert_eq!(predictions[0].0, 200, "{}", predictions[0].1);
    assert_eq!(predictions[0], predictions[1]);

    // Deleted through one replica, refused by the other within the bound.
    let bound = mtgp_core::loaded::DELETED_CHECK + Duration::from_secs(2);
    let (status, _) = send(client.delete(format!("{}/v1/models/{}", bases[0], ids[0]))).await;
    assert_eq!(status, 204);
    let deleted_at = Instant::now();
    loop {
        let (status, _) = send(
            client
                .post(format!("{}/v1/models/{}/predict", bases[1], ids[0]))
                .json(&body),
        )
        .await;
        if status == 404 {
            break;
        }
        assert_eq!(status, 200);
        assert!(
            deleted_at.elapsed() < bound,
            "the other replica still answers after {:?}",
            deleted_at.elapsed()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    store.close().await;
    drop(serves);
}

/// Runs the futures concurrently, results in order.
async fn futures_join<F: std::future::Future + Send + 'static>(futures: Vec<F>) -> Vec<F::Output>
where
    F::Output: Send + 'static,
{
    let handles: Vec<_> = futures.into_iter().map(tokio::spawn).collect();
    let mut out = Vec::with_capacity(handles.len());
    for h in handles {
        out.push(h.await.expect("join"));
    }
    out
}

/// `mtgp token ARGS` on `url`; its stdout.
fn token(url: &str, args: &[&str]) -> String {
    let out = std::process::Command::new(binary())
        .arg("token")
        .args(args)
        .args(["--database-url", url])
        .output()
        .expect("running mtgp token");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn progress_cancel_and_revocations_hold_on_every_replica() {
    let (_db, url) = temp_db();
    let write = token(&url, &["create", "--scope", "write", "--name", "ci"]);
    let env = [
        ("MTGP_HEARTBEAT_MS", "50"),
        ("MTGP_POLL_MS", "100"),
        ("MTGP_AUTH", "writes"),
        ("MTGP_AUTH_CACHE_SECS", "1"),
    ];
    let client = reqwest::Client::new();
    let (_serves, bases) = replicas(&client, &url, &env).await;
    let _worker = Proc::worker(&url, 1, &FAST);
    let bearer = format!("Bearer {write}");
    upload_small(&client, [&bases[0], &bases[0]], &bearer).await;

    // A long fit queued through one replica: its progress shows on the other, which cancels it.
    let (status, m) = send(
        client
            .post(format!("{}/v1/models", bases[0]))
            .header("authorization", &bearer)
            .json(
                &json!({"dataset": "bha", "inputs": ["p1"], "outputs": ["c4"],
                          "restarts": 50, "max_iterations": 500, "seed": 3}),
            ),
    )
    .await;
    assert_eq!(status, 202, "{m}");
    let id = m["id"].as_str().unwrap().to_owned();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let (_, m) = send(client.get(format!("{}/v1/models/{id}", bases[1]))).await;
        if m["status"] == "training" && m["progress"]["iteration"].is_number() {
            break;
        }
        assert!(Instant::now() < deadline, "no progress seen: {m}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (status, body) = send(
        client
            .post(format!("{}/v1/models/{id}/cancel", bases[1]))
            .header("authorization", &bearer),
    )
    .await;
    assert!(status < 300, "{status} {body}");
    let deadline = Instant::now() + Duration::from_secs(30);
    let store = open_store(&url).await;
    loop {
        let (_, m) = send(client.get(format!("{}/v1/models/{id}", bases[0]))).await;
        let jobs = store.jobs_of(&id).await.unwrap();
        if m["status"] == "cancelled" && jobs[0].state == mtgp_store::JobState::Cancelled {
            break;
        }
        assert!(Instant::now() < deadline, "the fit did not stop: {m}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    store.close().await;

    // Revoked through the command line (any process on the database): refused by both replicas
    // within the auth cache's second.
    let write_on = |base: &str| {
        client
            .post(format!("{base}/v1/datasets"))
            .header("authorization", &bearer)
            .json(&json!({"name": format!("d{}", rand_suffix()), "columns": ["x", "y"]}))
    };
    for base in &bases {
        assert_eq!(send(write_on(base)).await.0, 201);
    }
    token(&url, &["revoke", "ci"]);
    let revoked_at = Instant::now();
    for base in &bases {
        loop {
            let (status, _) = send(write_on(base)).await;
            if status == 401 {
                break;
            }
            assert_eq!(status, 201);
            assert!(
                revoked_at.elapsed() < Duration::from_secs(3),
                "{base} still takes the revoked token"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    NEXT.fetch_add(1, Ordering::SeqCst)
}
