//! Durability: `kill -9` the real binary at seeded random moments while uploads, dataset and model
//! creations, cancels and training run, restart it, and check after every restart that each
//! acknowledged write is there, that no upload is half there, and at the end that every job is
//! final (none left `running` or `queued`).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};

use crate::helpers::*;
use crate::spawned::{Proc, free_port, wait_up};

const KILLS: usize = 24;
/// Rows per upload: task `u{n}` gets `x = i`, `y = 1000 n + i` for `i < ROWS`.
const ROWS: usize = 25;
const SEED: u64 = 0x5eed_d07a_b1e5;
const ENV: [(&str, &str); 3] = [
    ("MTGP_HEARTBEAT_MS", "50"),
    ("MTGP_LEASE_SECS", "2"),
    ("MTGP_POLL_MS", "50"),
];

/// SplitMix64: a seeded, reproducible sequence of kill moments and model configs.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// What the clients sent, and what the server acknowledged.
#[derive(Default, Clone)]
struct Ledger {
    uploads_acked: BTreeSet<u64>,
    uploads_unacked: BTreeSet<u64>,
    datasets_acked: BTreeSet<String>,
    models_acked: BTreeSet<String>,
    cancels_acked: BTreeSet<String>,
    next_upload: u64,
}

type Shared = Arc<Mutex<Ledger>>;

fn upload_csv(n: u64) -> String {
    let mut csv = String::from("task,x,y\n");
    for i in 0..ROWS as u64 {
        csv.push_str(&format!("u{n},{i},{}\n", 1000 * n + i));
    }
    csv
}

/// Uploads one new task after another until the server goes away.
async fn uploader(client: reqwest::Client, base: String, ledger: Shared) {
    loop {
        let n = {
            let mut l = ledger.lock().unwrap();
            l.next_upload += 1;
            let n = l.next_upload;
            l.uploads_unacked.insert(n);
            n
        };
        let sent = client
            .post(format!(
                "{base}/v1/datasets/up/observations?create_tasks=true"
            ))
            .header("content-type", "text/csv")
            .body(upload_csv(n))
            .send()
            .await;
        let Ok(resp) = sent else { return };
        assert_eq!(resp.status(), 201, "upload {n}");
        let Ok(body) = resp.json::<Value>().await else {
            return;
        };
        assert_eq!(body["inserted"], ROWS, "upload {n}");
        let mut l = ledger.lock().unwrap();
        l.uploads_unacked.remove(&n);
        l.uploads_acked.insert(n);
    }
}

/// Creates a dataset and two models (cancelling some), then waits for the kill.
async fn creator(client: reqwest::Client, base: String, ledger: Shared, round: usize, seed: u64) {
    let mut rng = Rng(seed);
    let name = format!("ds{round}");
    let made = client
        .post(format!("{base}/v1/datasets"))
        .json(&json!({"name": name, "columns": ["x", "y"]}))
        .send()
        .await;
    let Ok(resp) = made else { return };
    if resp.status() != 201 {
        return;
    }
    ledger.lock().unwrap().datasets_acked.insert(name);
    for _ in 0..2 {
        let cfg = json!({"dataset": "train", "inputs": ["x"], "outputs": ["y"],
                         "restarts": 1 + rng.below(2), "max_iterations": 15 + rng.below(30),
                         "seed": rng.below(1000)});
        let Ok(resp) = client
            .post(format!("{base}/v1/models"))
            .json(&cfg)
            .send()
            .await
        else {
            return;
        };
        assert_eq!(resp.status(), 202);
        let Ok(m) = resp.json::<Value>().await else {
            return;
        };
        let id = m["id"].as_str().expect("id").to_owned();
        ledger.lock().unwrap().models_acked.insert(id.clone());
        if rng.below(5) == 0 {
            let Ok(resp) = client
                .post(format!("{base}/v1/models/{id}/cancel"))
                .send()
                .await
            else {
                return;
            };
            if resp.status() == 200 {
                ledger.lock().unwrap().cancels_acked.insert(id);
            }
        }
        tokio::time::sleep(Duration::from_millis(rng.below(80))).await;
    }
}

async fn get(client: &reqwest::Client, url: String) -> Value {
    let resp = client.get(&url).send().await.expect("request");
    assert_eq!(resp.status(), 200, "GET {url}");
    resp.json().await.expect("JSON")
}

/// Every acknowledged write is there; every unacknowledged upload is all there or not at all.
async fn check(client: &reqwest::Client, base: &str, ledger: &Ledger) {
    let datasets = get(client, format!("{base}/v1/datasets")).await;
    let names: BTreeSet<&str> = datasets["datasets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["name"].as_str().unwrap())
        .collect();
    for d in &ledger.datasets_acked {
        assert!(names.contains(d.as_str()), "acknowledged dataset {d} lost");
    }

    // Rows by upload, from the pages of every stored observation.
    let mut rows: BTreeMap<u64, BTreeSet<u64>> = BTreeMap::new();
    let mut cursor: Option<String> = None;
    loop {
        let mut url = format!("{base}/v1/datasets/up/observations?limit=1000");
        if let Some(c) = &cursor {
            url.push_str(&format!("&cursor={c}"));
        }
        let page = get(client, url).await;
        for o in page["observations"].as_array().unwrap() {
            let n: u64 = o["task"].as_str().unwrap()[1..].parse().unwrap();
            let (x, y) = (
                o["values"]["x"].as_f64().unwrap(),
                o["values"]["y"].as_f64().unwrap(),
            );
            assert_eq!(y, 1000.0 * n as f64 + x, "a row of upload {n} altered: {o}");
            assert!(
                rows.entry(n).or_default().insert(x as u64),
                "row stored twice: {o}"
            );
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_owned()),
            None => break,
        }
    }
    for n in &ledger.uploads_acked {
        assert_eq!(
            rows.get(n).map_or(0, BTreeSet::len),
            ROWS,
            "acknowledged upload {n} incomplete"
        );
    }
    for (n, got) in &rows {
        assert!(
            ledger.uploads_acked.contains(n) || ledger.uploads_unacked.contains(n),
            "rows of upload {n} that was never sent"
        );
        assert_eq!(got.len(), ROWS, "upload {n} half written");
    }
    let tasks = get(client, format!("{base}/v1/datasets/up/tasks")).await;
    for t in tasks["tasks"].as_array().unwrap() {
        let n: u64 = t["name"].as_str().unwrap()[1..].parse().unwrap();
        assert_eq!(t["observation_count"], ROWS, "task u{n} without its rows");
    }

    for id in &ledger.models_acked {
        let m = get(client, format!("{base}/v1/models/{id}")).await;
        if ledger.cancels_acked.contains(id) {
            assert_eq!(m["status"], "cancelled", "acknowledged cancel lost: {m}");
        }
    }
}

fn training_csv() -> String {
    let mut csv = String::from("task,x,y\n");
    for (task, shift) in [("a", 0.0), ("b", 0.5)] {
        for i in 0..10 {
            let x = f64::from(i) * 0.3;
            csv.push_str(&format!("{task},{x},{}\n", x.sin() + shift));
        }
    }
    csv
}

async fn set_up(client: &reqwest::Client, base: &str) {
    for name in ["train", "up"] {
        let resp = client
            .post(format!("{base}/v1/datasets"))
            .json(&json!({"name": name, "columns": ["x", "y"]}))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 201);
    }
    let resp = client
        .post(format!(
            "{base}/v1/datasets/train/observations?create_tasks=true"
        ))
        .header("content-type", "text/csv")
        .body(training_csv())
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_at_random_moments_loses_no_acknowledged_write_and_strands_no_job() {
    let (_dir, url) = temp_db();
    let port = free_port();
    let base = format!("http://127.0.0.1:{port}");
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap();
    let mut rng = Rng(SEED);
    let ledger: Shared = Arc::default();
    let mut server = Proc::serve(&url, port, 1, &ENV);
    wait_up(&client, &base).await;
    set_up(&client, &base).await;

    let mut killed_mid_job = 0;
    // At least KILLS kills, and more (up to four times as many) until one lands while a job runs:
    // on a fast machine a fit can take less time than most of the kill windows.
    let mut kills = 0;
    for round in 0..4 * KILLS {
        if round >= KILLS && killed_mid_job > 0 {
            break;
        }
        kills += 1;
        let clients = [
            tokio::spawn(uploader(client.clone(), base.clone(), ledger.clone())),
            tokio::spawn(creator(
                client.clone(),
                base.clone(),
                ledger.clone(),
                round,
                rng.next(),
            )),
        ];
        tokio::time::sleep(Duration::from_millis(20 + rng.below(300))).await;
        server.kill9();
        for c in clients {
            c.await.expect("a client failed");
        }
        let store = open_store(&url).await;
        let counts = store.job_counts().await.unwrap();
        store.close().await;
        killed_mid_job += usize::from(
            counts
                .iter()
                .any(|(s, n)| s.as_str() == "running" && *n > 0),
        );

        server = Proc::serve(&url, port, 1, &ENV);
        wait_up(&client, &base).await;
        let sent = ledger.lock().unwrap().clone();
        check(&client, &base, &sent).await;
    }

    // Let the last server drain the queue.
    let ids: Vec<String> = ledger
        .lock()
        .unwrap()
        .models_acked
        .iter()
        .cloned()
        .collect();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(180);
    let mut statuses = BTreeMap::<String, usize>::new();
    for id in &ids {
        let m = loop {
            let m = get(&client, format!("{base}/v1/models/{id}")).await;
            if !matches!(m["status"].as_str(), Some("queued" | "training")) {
                break m;
            }
            assert!(tokio::time::Instant::now() < deadline, "never settled: {m}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        if m["status"] == "ready" {
            // Its factor is rebuilt from the rows and hyperparameters stored with it.
            let p = client
                .post(format!("{base}/v1/models/{id}/predict"))
                .json(&json!({"task": "a", "inputs": [[0.9]]}))
                .send()
                .await
                .unwrap();
            assert_eq!(p.status(), 200, "{m}");
            let p: Value = p.json().await.unwrap();
            assert!(p["outputs"]["y"]["mean"][0].as_f64().unwrap().is_finite());
        }
        *statuses
            .entry(m["status"].as_str().unwrap().to_owned())
            .or_default() += 1;
    }
    let l = ledger.lock().unwrap().clone();
    check(&client, &base, &l).await;
    server.kill9();
    let store = open_store(&url).await;
    let counts = store.job_counts().await.unwrap();
    store.close().await;
    for (state, _) in &counts {
        assert!(
            matches!(state.as_str(), "succeeded" | "failed" | "cancelled"),
            "a job left {state}: {counts:?}"
        );
    }
    eprintln!(
        "durability: {kills} kills ({killed_mid_job} with a job running), uploads {} acked / {} unacked, \
         {} models {statuses:?}, jobs {counts:?}",
        l.uploads_acked.len(),
        l.uploads_unacked.len(),
        ids.len()
    );
    assert!(
        statuses.get("ready").is_some_and(|&n| n > 0),
        "{statuses:?}"
    );
    assert!(killed_mid_job > 0, "no kill landed while a job ran");
    assert!(!l.uploads_acked.is_empty() && !l.models_acked.is_empty());
}
