//! `spawn_app`, a client, the simulator's CSV, and waiting for models.

use std::path::Path;
use std::sync::OnceLock;
use std::time::Duration;

use mtgp::config::Config;
use mtgp_core::jobs::{Outcome, WorkerSettings};
use mtgp_http::{AuthMode, AuthSettings};
use mtgp_store::Store;
use serde_json::{Value, json};
use tokio::sync::oneshot;

/// The simulator's columns.
pub const COLUMNS: [&str; 12] = [
    "p1", "p2", "p3", "p4", "p5", "p6", "c1", "c2", "c3", "c4", "c5", "c6",
];

/// Whether this is the suite's PostgreSQL run (target `api_postgres`): every database a test
/// makes with [`temp_db`] is then a scratch PostgreSQL database.
pub const ON_POSTGRES: bool = matches!(env!("CARGO_CRATE_NAME").as_bytes(), b"api_postgres");

/// A test's database, removed when dropped: a SQLite file in a temporary directory, or a scratch
/// PostgreSQL database; the directory is there in both cases (for logs and other files).
pub struct TestDb {
    dir: tempfile::TempDir,
    _postgres: Option<mtgp_store::scratch::ScratchDatabase>,
}

impl TestDb {
    /// The temporary directory.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Ends every connection to the PostgreSQL database (as a server restart would); how many.
    pub async fn terminate_connections(&self) -> u64 {
        let db = self._postgres.as_ref().expect("a PostgreSQL test database");
        db.terminate_connections().await.expect("terminating")
    }
}

/// A running app.
pub struct TestApp {
    pub base: String,
    pub client: reqwest::Client,
    pub db_url: String,
    pub core: mtgp_core::Core,
    stop: Option<oneshot::Sender<()>>,
    served: Option<tokio::task::JoinHandle<anyhow::Result<()>>>,
    _dir: Option<TestDb>,
}

/// A fresh database and its URL ([`ON_POSTGRES`] decides which backend).
pub fn temp_db() -> (TestDb, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    if ON_POSTGRES {
        let admin = std::env::var(mtgp_store::scratch::ENV).expect("checked at start-up");
        let db = mtgp_store::scratch::ScratchDatabase::create_blocking(&admin)
            .unwrap_or_else(|e| panic!("creating a test database on {admin}: {e:#}"));
        let url = db.url().to_owned();
        return (
            TestDb {
                dir,
                _postgres: Some(db),
            },
            url,
        );
    }
    let url = format!("sqlite://{}", dir.path().join("mtgp.db").display());
    (
        TestDb {
            dir,
            _postgres: None,
        },
        url,
    )
}

/// Test settings: fast heartbeats and short leases.
pub fn test_config(db_url: &str, workers: usize) -> Config {
    let mut c = Config::new(db_url);
    c.core.workers = workers;
    c.core.worker = WorkerSettings {
        lease: Duration::from_secs(5),
        heartbeat: Duration::from_millis(50),
        poll: Duration::from_millis(100),
    };
    c.core.warm_poll = Duration::from_millis(100);
    c
}

/// Starts the app with `workers` threads on a fresh database.
pub async fn spawn_app(workers: usize) -> TestApp {
    let (dir, url) = temp_db();
    let mut app = spawn_with(test_config(&url, workers)).await;
    app._dir = Some(dir);
    app
}

/// Starts the app without workers on a fresh database, authenticating in `mode` with the token
/// cache off (so a revocation shows at once).
pub async fn spawn_app_with_auth(mode: AuthMode) -> TestApp {
    let (dir, url) = temp_db();
    let mut config = test_config(&url, 0);
    config.http.auth = AuthSettings {
        mode,
        cache_ttl: Duration::ZERO,
        ..AuthSettings::default()
    };
    let mut app = spawn_with(config).await;
    app._dir = Some(dir);
    app
}

/// Starts the app with a given config.
pub async fn spawn_with(config: Config) -> TestApp {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let base = format!("http://{}", listener.local_addr().expect("addr"));
    let db_url = config.core.database_url.clone();
    let app = mtgp::App::start(config).await.expect("start");
    let core = app.core().clone();
    let (stop, stopped) = oneshot::channel::<()>();
    let served = tokio::spawn(app.serve(listener, async {
        let _ = stopped.await;
    }));
    TestApp {
        base,
        client: reqwest::Client::new(),
        db_url,
        core,
        stop: Some(stop),
        served: Some(served),
        _dir: None,
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client
            .get(self.url(path))
            .send()
            .await
            .expect("request")
    }

    pub async fn post(&self, path: &str, body: &Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("request")
    }

    pub async fn post_csv(&self, path: &str, csv: impl Into<reqwest::Body>) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .header("content-type", "text/csv")
            .body(csv)
            .send()
            .await
            .expect("request")
    }

    /// GET returning JSON with the expected status.
    pub async fn get_json(&self, path: &str, status: u16) -> Value {
        expect(self.get(path).await, status).await
    }

    /// POST returning JSON with the expected status.
    pub async fn post_json(&self, path: &str, body: &Value, status: u16) -> Value {
        expect(self.post(path, body).await, status).await
    }

    /// Runs one worker step on the blocking pool (apps spawned with 0 workers).
    pub async fn run_one(&self) -> Outcome {
        let pool = self.core.workers().clone();
        tokio::task::spawn_blocking(move || pool.worker().run_one())
            .await
            .expect("join")
            .expect("worker step")
    }

    /// Polls a model until it leaves queued/training.
    pub async fn wait_model(&self, id: &str, timeout: Duration) -> Value {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let m = self.get_json(&format!("/v1/models/{id}"), 200).await;
            let status = m["status"].as_str().unwrap_or_default().to_owned();
            if !matches!(status.as_str(), "queued" | "training") {
                return m;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "model {id} still {status}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Graceful shutdown.
    pub async fn stop(mut self) -> Option<TestDb> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(served) = self.served.take() {
            served.await.expect("join").expect("serve");
        }
        self._dir.take()
    }
}

/// Asserts the status and returns the JSON body (null when empty).
pub async fn expect(resp: reqwest::Response, status: u16) -> Value {
    let got = resp.status().as_u16();
    let text = resp.text().await.expect("body");
    assert_eq!(got, status, "unexpected status; body: {text}");
    if text.is_empty() {
        Value::Null
    } else {
        serde_json::from_str(&text).expect("JSON body")
    }
}

/// `mtgp simulate --preset <preset>` output, run once per preset.
pub fn simulated_csv(preset: &str) -> &'static str {
    static SMALL: OnceLock<String> = OnceLock::new();
    static BIG: OnceLock<String> = OnceLock::new();
    let cell = if preset == "big" { &BIG } else { &SMALL };
    cell.get_or_init(|| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mtgp"))
            .args(["simulate", "--preset", preset])
            .output()
            .expect("running mtgp simulate");
        assert!(
            out.status.success(),
            "mtgp simulate failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).expect("UTF-8 CSV")
    })
}

/// The simulator's CSV without the rows of `task` (header kept), and those rows parsed.
pub fn split_task(csv: &str, task: &str) -> (String, Vec<Vec<f64>>) {
    let mut kept = String::new();
    let mut held = Vec::new();
    for (i, line) in csv.lines().enumerate() {
        let mut fields = line.split(',');
        if i > 0 && fields.next() == Some(task) {
            held.push(fields.map(|f| f.parse().expect("number")).collect());
        } else {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    (kept, held)
}

/// A JSON row `{"values": {column: value}}` of the simulator's columns.
pub fn values_row(row: &[f64], columns: &[&str]) -> Value {
    let all: serde_json::Map<String, Value> = COLUMNS
        .iter()
        .zip(row)
        .filter(|(c, _)| columns.contains(c))
        .map(|(c, v)| (c.to_string(), json!(v)))
        .collect();
    json!({ "values": all })
}

/// Creates dataset `name` with the simulator's columns and uploads `csv` creating its tasks.
pub async fn dataset_from_csv(app: &TestApp, name: &str, csv: &str) -> Value {
    app.post_json(
        "/v1/datasets",
        &json!({"name": name, "columns": COLUMNS}),
        201,
    )
    .await;
    let resp = app
        .post_csv(
            &format!("/v1/datasets/{name}/observations?create_tasks=true"),
            csv.to_owned(),
        )
        .await;
    expect(resp, 201).await
}

/// A quick model config on the small preset: input p1, few restarts and iterations.
pub fn quick_config(dataset: &str, outputs: &[&str]) -> Value {
    json!({"dataset": dataset, "inputs": ["p1"], "outputs": outputs, "restarts": 1,
           "max_iterations": 25, "seed": 7})
}

/// Queues a model of `config` (202) and returns its id.
pub async fn queue_model(app: &TestApp, config: &Value) -> String {
    app.post_json("/v1/models", config, 202).await["id"]
        .as_str()
        .expect("a model id")
        .to_owned()
}

/// Opens the app's database directly (to check what was written).
pub async fn open_store(db_url: &str) -> Store {
    Store::connect(db_url).await.expect("open store")
}

/// Where the binary is.
pub fn binary() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_mtgp"))
}
