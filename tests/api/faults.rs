//! The database going away under a running service, and not being there at start.
//!
//! On PostgreSQL the processes reach the server through a TCP proxy the test controls: cutting it
//! drops every connection and refuses new ones, as a network partition or a database restart
//! would. While it is cut, requests get 503 problem+json with `Retry-After`, `/readyz` fails and
//! `/healthz` stays up; once it is restored (and again after the server terminates every
//! connection with `pg_terminate_backend`), everything resumes: every acknowledged row is there,
//! every model trains to the end, and no job was ever held by two claims at once.

use std::collections::{BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::AbortHandle;

use crate::helpers::*;
use crate::spawned::{Proc, free_port, wait_up};

/// A TCP proxy to PostgreSQL that can be cut (every connection dropped, new ones closed at once)
/// and restored.
struct Proxy {
    port: u16,
    cut: Arc<AtomicBool>,
    piping: Arc<Mutex<Vec<AbortHandle>>>,
    accepting: tokio::task::JoinHandle<()>,
}

impl Proxy {
    async fn start(upstream: String) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
        let port = listener.local_addr().expect("addr").port();
        let cut = Arc::new(AtomicBool::new(false));
        let piping: Arc<Mutex<Vec<AbortHandle>>> = Arc::default();
        let accepting = tokio::spawn({
            let cut = cut.clone();
            let piping = piping.clone();
            async move {
                loop {
                    let Ok((mut client, _)) = listener.accept().await else {
                        continue;
                    };
                    if cut.load(Ordering::SeqCst) {
                        drop(client);
                        continue;
                    }
                    let upstream = upstream.clone();
                    let task = tokio::spawn(async move {
                        if let Ok(mut server) = TcpStream::connect(upstream).await {
                            let _ = tokio::io::copy_bidirectional(&mut client, &mut server).await;
                        }
                    });
                    piping.lock().unwrap().push(task.abort_handle());
                }
            }
        });
        Self {
            port,
            cut,
            piping,
            accepting,
        }
    }

    fn cut(&self) {
        self.cut.store(true, Ordering::SeqCst);
        for task in self.piping.lock().unwrap().drain(..) {
            task.abort();
        }
    }

    fn restore(&self) {
        self.cut.store(false, Ordering::SeqCst);
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.cut();
        self.accepting.abort();
    }
}

/// `url` (a PostgreSQL URL on 127.0.0.1:5432 or another host:port) with its host and port
/// replaced by the proxy's, and the upstream `host:port` it named.
fn through_proxy(url: &str, port: u16) -> (String, String) {
    let (scheme, rest) = url.split_once("://").expect("a URL");
    let (authority, path) = rest.split_at(rest.find('/').unwrap_or(rest.len()));
    let (user, host) = match authority.rsplit_once('@') {
        Some((user, host)) => (format!("{user}@"), host),
        None => (String::new(), authority),
    };
    let upstream = if host.contains(':') {
        host.to_owned()
    } else {
        format!("{host}:5432")
    };
    (format!("{scheme}://{user}127.0.0.1:{port}{path}"), upstream)
}

async fn send(request: reqwest::RequestBuilder) -> reqwest::Response {
    request.send().await.expect("request")
}

/// Uploads 10 rows per request with a unique tag until `stop`, returning the tags acknowledged
/// with 201.
async fn upload_until(
    client: reqwest::Client,
    base: String,
    stop: Arc<AtomicBool>,
) -> BTreeSet<usize> {
    let mut acknowledged = BTreeSet::new();
    let mut tag = 0;
    while !stop.load(Ordering::SeqCst) {
        tag += 1;
        let mut csv = format!("task,{}\n", COLUMNS.join(","));
        for i in 0..10 {
            csv.push_str(&format!("live,{},0,0,0,0,0,1,2,3,4,5,6\n", tag * 100 + i));
        }
        let response = client
            .post(format!(
                "{base}/v1/datasets/bha/observations?create_tasks=true"
            ))
            .header("content-type", "text/csv")
            .body(csv)
            .timeout(Duration::from_secs(20))
            .send()
            .await;
        if response.is_ok_and(|r| r.status() == 201) {
            acknowledged.insert(tag);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    acknowledged
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_database_lost_and_back_loses_no_acknowledged_row_and_strands_no_job() {
    if !ON_POSTGRES {
        // An embedded file cannot be cut off from its process.
        return;
    }
    let (_db, url) = temp_db();
    let port = free_port();
    let (_, upstream) = through_proxy(&url, 0);
    let proxy = Proxy::start(upstream).await;
    let (proxied, _) = through_proxy(&url, proxy.port);
    let env = [("MTGP_HEARTBEAT_MS", "50"), ("MTGP_POLL_MS", "100")];
    let _serve = Proc::serve(&proxied, port, 0, &env);
    let _worker = Proc::worker(&proxied, 1, &env);
    let client = reqwest::Client::new();
    let base = format!("http://127.0.0.1:{port}");
    wait_up(&client, &base).await;

    let created = send(
        client
            .post(format!("{base}/v1/datasets"))
            .json(&json!({"name": "bha", "columns": COLUMNS})),
    )
    .await;
    assert_eq!(created.status(), 201);
    let uploaded = send(
        client
            .post(format!(
                "{base}/v1/datasets/bha/observations?create_tasks=true"
            ))
            .header("content-type", "text/csv")
            .body(simulated_csv("small").to_owned()),
    )
    .await;
    assert_eq!(uploaded.status(), 201);
    let mut ids = Vec::new();
    for (i, output) in ["c1", "c2", "c3", "c4"].iter().enumerate() {
        let config = json!({"dataset": "bha", "inputs": ["p1"], "outputs": [output],
                            "restarts": 2, "max_iterations": 100, "seed": i});
        let m: Value = send(client.post(format!("{base}/v1/models")).json(&config))
            .await
            .json()
            .await
            .unwrap();
        ids.push(m["id"].as_str().expect("id").to_owned());
    }
    let stop = Arc::new(AtomicBool::new(false));
    let uploader = tokio::spawn(upload_until(client.clone(), base.clone(), stop.clone()));
    tokio::time::sleep(Duration::from_millis(300)).await;

    // Cut off: the service says so, and stays up.
    proxy.cut();
    let cut_at = Instant::now();
    let deadline = cut_at + Duration::from_secs(30);
    loop {
        let r = send(client.get(format!("{base}/v1/models/{}", ids[0]))).await;
        if r.status() == 503 {
            assert_eq!(r.headers()["retry-after"], "2");
            assert_eq!(r.headers()["content-type"], "application/problem+json");
            let problem: Value = r.json().await.unwrap();
            assert_eq!(problem["status"], 503, "{problem}");
            break;
        }
        assert!(
            Instant::now() < deadline,
            "no 503 while the database is cut off"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(
        send(client.get(format!("{base}/readyz"))).await.status(),
        503
    );
    assert_eq!(
        send(client.get(format!("{base}/healthz"))).await.status(),
        200
    );
    tokio::time::sleep(Duration::from_secs(2).saturating_sub(cut_at.elapsed())).await;

    // Back: every connection is new, and the server then ends them all once more.
    proxy.restore();
    let deadline = Instant::now() + Duration::from_secs(30);
    while send(client.get(format!("{base}/readyz"))).await.status() != 200 {
        assert!(
            Instant::now() < deadline,
            "not ready again after the database came back"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let terminated = _db.terminate_connections().await;
    assert!(terminated > 0);

    // Every model trains to the end.
    let deadline = Instant::now() + Duration::from_secs(240);
    for id in &ids {
        loop {
            let r = send(client.get(format!("{base}/v1/models/{id}"))).await;
            if r.status() == 200 {
                let m: Value = r.json().await.unwrap();
                match m["status"].as_str() {
                    Some("ready") => break,
                    Some("queued" | "training") => {}
                    other => panic!("model {id} ended {other:?}: {m}"),
                }
            }
            assert!(Instant::now() < deadline, "model {id} did not finish");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    stop.store(true, Ordering::SeqCst);
    let acknowledged = uploader.await.unwrap();
    assert!(!acknowledged.is_empty());

    // Every acknowledged upload is there, whole, and nothing else was half-written.
    let store = open_store(&url).await;
    let dataset = store.dataset("bha").await.unwrap();
    let mut per_tag: HashMap<usize, usize> = HashMap::new();
    for row in store.all_observations(&dataset.id).await.unwrap() {
        if row.task == "live" {
            *per_tag
                .entry(row.values[0].unwrap() as usize / 100)
                .or_default() += 1;
        }
    }
    for tag in &acknowledged {
        assert_eq!(per_tag.get(tag), Some(&10), "upload {tag} was acknowledged");
    }
    assert!(
        per_tag.values().all(|&n| n == 10),
        "a partial upload: {per_tag:?}"
    );

    // No job was held by two claims at once.
    let mut open: HashMap<i64, (i64, String)> = HashMap::new();
    for e in store.job_events().await.unwrap() {
        if e.event == "claimed" {
            assert!(
                open.insert(e.job_id, (e.attempt, e.owner.clone()))
                    .is_none(),
                "job {} claimed twice at once: {e:?}",
                e.job_id
            );
        } else {
            assert_eq!(open.remove(&e.job_id), Some((e.attempt, e.owner.clone())));
        }
    }
    assert!(open.is_empty());
    store.close().await;
}

#[test]
fn an_unreachable_database_at_start_is_named_without_its_password_and_fails_the_start() {
    let out = std::process::Command::new(binary())
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            "0",
            "--database-url",
            "postgres://mtgp:s3cret@127.0.0.1:1/mtgp",
        ])
        .env("RUST_LOG", "warn")
        .output()
        .expect("running mtgp serve");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("postgres://mtgp:****@127.0.0.1:1/mtgp"),
        "{stderr}"
    );
    assert!(!stderr.contains("s3cret"), "{stderr}");
}

#[test]
fn urls_are_rerouted_through_the_proxy() {
    assert_eq!(
        through_proxy("postgres://postgres@127.0.0.1:5432/mtgp_test_x", 7),
        (
            "postgres://postgres@127.0.0.1:7/mtgp_test_x".to_owned(),
            "127.0.0.1:5432".to_owned()
        )
    );
    assert_eq!(
        through_proxy("postgres://u:p@db/x?sslmode=disable", 7),
        (
            "postgres://u:p@127.0.0.1:7/x?sslmode=disable".to_owned(),
            "db:5432".to_owned()
        )
    );
}
