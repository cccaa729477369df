//! Service configuration: flags, with `MTGP_*` environment variables as fallbacks, then defaults.

use std::time::Duration;

use crate::http::HttpSettings;
use crate::http::auth::{self, AuthMode, AuthSettings};
use crate::jobs::WorkerSettings;
use crate::service::validate::Limits;
use crate::telemetry::LogFormat;

/// `mtgp serve` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "MTGP_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// SQLite database URL (the file is created if missing).
    #[arg(long, env = "MTGP_DATABASE_URL", default_value = "sqlite://mtgp.db")]
    pub database_url: String,
    /// Training worker threads (default: the number of CPUs).
    #[arg(long, env = "MTGP_WORKERS")]
    pub workers: Option<usize>,
    /// Memory for cached model factors, in MiB.
    #[arg(long, env = "MTGP_MODEL_CACHE_MB", default_value_t = 512)]
    pub model_cache_mb: usize,
    /// Log format.
    #[arg(long, env = "MTGP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Seconds a training job's lease lasts without a heartbeat (a crashed worker's job is re-queued after this).
    #[arg(long, env = "MTGP_LEASE_SECS", default_value_t = 30)]
    pub lease_secs: u64,
    /// Milliseconds between heartbeats of a running job (progress writes, cancel checks).
    #[arg(long, env = "MTGP_HEARTBEAT_MS", default_value_t = 500)]
    pub heartbeat_ms: u64,
    /// Largest request body, in MiB.
    #[arg(long, env = "MTGP_BODY_LIMIT_MB", default_value_t = 16)]
    pub body_limit_mb: usize,
    /// Longest a request may take, in seconds.
    #[arg(long, env = "MTGP_REQUEST_TIMEOUT_SECS", default_value_t = 60)]
    pub request_timeout_secs: u64,
    /// Which requests need a bearer token: none, changes only, or all (see `mtgp token`).
    #[arg(long, env = "MTGP_AUTH", value_enum, default_value_t = AuthMode::Off)]
    pub auth: AuthMode,
    /// Paths open without a token in every mode, comma-separated (a trailing `*` matches a prefix).
    #[arg(long, env = "MTGP_AUTH_OPEN_PATHS", default_value = auth::DEFAULT_OPEN_PATHS)]
    pub auth_open_paths: String,
    /// Seconds a verified token is trusted before the database is asked again (revocations take effect within this; 0: every request).
    #[arg(long, env = "MTGP_AUTH_CACHE_SECS", default_value_t = auth::DEFAULT_CACHE_TTL.as_secs())]
    pub auth_cache_secs: u64,
    /// Allow `--auth off` on a non-loopback address (anyone who can reach it may change models).
    // Boolish: the variable takes `1`/`0` and `yes`/`no` as well as `true`/`false`.
    #[arg(long, env = "MTGP_INSECURE_NO_AUTH", value_parser = clap::builder::BoolishValueParser::new())]
    pub insecure_no_auth: bool,
    /// Predictions (predict, evaluate, OIP infer) admitted at once; more get a 503 with Retry-After.
    #[arg(long, env = "MTGP_MAX_CONCURRENT_PREDICTIONS", default_value_t = 256)]
    pub max_concurrent_predictions: usize,
    /// The Retry-After of a shed prediction, in seconds.
    #[arg(long, env = "MTGP_RETRY_AFTER_SECS", default_value_t = 1)]
    pub retry_after_secs: u64,
    /// Most rows in one upload (JSON or CSV observations, adaptation rows).
    #[arg(long, env = "MTGP_MAX_UPLOAD_ROWS", default_value_t = Limits::default().max_upload_rows)]
    pub max_upload_rows: usize,
    /// Most points in one prediction (predict, OIP infer) or rows in one evaluate.
    #[arg(long, env = "MTGP_MAX_PREDICT_POINTS", default_value_t = Limits::default().max_predict_points)]
    pub max_predict_points: usize,
    /// Most restarts a model may ask for.
    #[arg(long, env = "MTGP_MAX_RESTARTS", default_value_t = Limits::default().max_restarts)]
    pub max_restarts: usize,
    /// Most L-BFGS iterations per restart a model may ask for.
    #[arg(long, env = "MTGP_MAX_ITERATIONS", default_value_t = Limits::default().max_iterations)]
    pub max_iterations: usize,
    /// Most models of one dataset queued or training at once; one more is a 409.
    #[arg(long, env = "MTGP_MAX_TRAINING_PER_DATASET", default_value_t = Limits::default().max_training_per_dataset)]
    pub max_training_per_dataset: usize,
}

impl ServeArgs {
    fn limits(&self) -> Limits {
        let mut limits = Limits::default();
        limits.max_upload_rows = self.max_upload_rows;
        limits.max_predict_points = self.max_predict_points;
        limits.max_restarts = self.max_restarts;
        limits.max_iterations = self.max_iterations;
        limits.max_training_per_dataset = self.max_training_per_dataset;
        limits
    }
}

/// `mtgp worker` flags: the training workers alone, against the database a `serve` also uses.
#[derive(Debug, Clone, clap::Args)]
pub struct WorkerArgs {
    /// Database URL (the file is created if missing).
    #[arg(long, env = "MTGP_DATABASE_URL", default_value = "sqlite://mtgp.db")]
    pub database_url: String,
    /// Training worker threads (default: the number of CPUs).
    #[arg(long, env = "MTGP_WORKERS")]
    pub workers: Option<usize>,
    /// Log format.
    #[arg(long, env = "MTGP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Seconds a training job's lease lasts without a heartbeat (a crashed worker's job is re-queued after this).
    #[arg(long, env = "MTGP_LEASE_SECS", default_value_t = 30)]
    pub lease_secs: u64,
    /// Milliseconds between heartbeats of a running job (progress writes, cancel checks).
    #[arg(long, env = "MTGP_HEARTBEAT_MS", default_value_t = 500)]
    pub heartbeat_ms: u64,
    /// Milliseconds an idle worker waits before looking for queued jobs again.
    #[arg(long, env = "MTGP_POLL_MS", default_value_t = 1000)]
    pub poll_ms: u64,
}

impl WorkerArgs {
    /// Worker threads to start (at least one).
    pub fn threads(&self) -> usize {
        self.workers.unwrap_or_else(default_workers).max(1)
    }

    /// Lease, heartbeat and polling.
    pub fn settings(&self) -> WorkerSettings {
        WorkerSettings {
            lease: Duration::from_secs(self.lease_secs.max(1)),
            heartbeat: Duration::from_millis(self.heartbeat_ms.max(10)),
            poll: Duration::from_millis(self.poll_ms.max(10)),
        }
    }
}

/// Everything `run` needs.
#[derive(Debug, Clone)]
pub struct Config {
    /// SQLite URL.
    pub database_url: String,
    /// Worker threads (0: none; tests drive `Worker::run_one`).
    pub workers: usize,
    /// Bytes for cached factors.
    pub model_cache_bytes: usize,
    /// Lease and heartbeat timing.
    pub worker: WorkerSettings,
    /// Body limit and timeout.
    pub http: HttpSettings,
}

impl Config {
    /// Defaults for a database URL.
    pub fn new(database_url: impl Into<String>) -> Self {
        Self {
            database_url: database_url.into(),
            workers: default_workers(),
            model_cache_bytes: 512 << 20,
            worker: WorkerSettings::default(),
            http: HttpSettings {
                body_limit: 16 << 20,
                timeout: Duration::from_secs(60),
                auth: AuthSettings::default(),
                max_concurrent_predictions: 256,
                retry_after_secs: 1,
                limits: Limits::default(),
            },
        }
    }
}

fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl From<&ServeArgs> for Config {
    fn from(a: &ServeArgs) -> Self {
        Self {
            database_url: a.database_url.clone(),
            workers: a.workers.unwrap_or_else(default_workers),
            model_cache_bytes: a.model_cache_mb << 20,
            worker: WorkerSettings {
                lease: Duration::from_secs(a.lease_secs.max(1)),
                heartbeat: Duration::from_millis(a.heartbeat_ms.max(10)),
                poll: Duration::from_secs(1),
            },
            http: HttpSettings {
                body_limit: a.body_limit_mb << 20,
                timeout: Duration::from_secs(a.request_timeout_secs.max(1)),
                auth: AuthSettings {
                    mode: a.auth,
                    open_paths: auth::parse_open_paths(&a.auth_open_paths),
                    cache_ttl: Duration::from_secs(a.auth_cache_secs),
                    insecure_no_auth: a.insecure_no_auth,
                },
                max_concurrent_predictions: a.max_concurrent_predictions.max(1),
                retry_after_secs: a.retry_after_secs,
                limits: a.limits(),
            },
        }
    }
}
