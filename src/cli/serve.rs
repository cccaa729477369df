//! `mtgp serve`: the HTTP service with training workers in the same process.

use std::time::Duration;

use anyhow::Context;
use clap::Args;
use clap::builder::TypedValueParser;
use mtgp_core::{CoreSettings, Limits};
use mtgp_http::{
    AuthMode, AuthSettings, DEFAULT_CACHE_TTL, DEFAULT_OPEN_PATHS, HttpSettings, check_exposure,
    parse_open_paths,
};
use tokio::net::TcpListener;

use super::worker::{DatabaseArgs, WorkerArgs};
use crate::config::Config;
use crate::telemetry::{self, LogFormat};

/// `mtgp serve` flags.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "MTGP_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
    #[command(flatten)]
    pub database: DatabaseArgs,
    #[command(flatten)]
    pub workers: WorkerArgs,
    /// Log format.
    #[arg(long, env = "MTGP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    #[command(flatten)]
    pub server: ServerArgs,
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// The HTTP layer's flags of `mtgp serve`.
#[derive(Debug, Clone, Args)]
pub struct ServerArgs {
    /// Memory for cached model factors, in MiB.
    #[arg(long, env = "MTGP_MODEL_CACHE_MB", default_value_t = CoreSettings::new("").model_cache_bytes >> 20)]
    pub model_cache_mb: usize,
    /// Largest request body, in MiB.
    #[arg(long, env = "MTGP_BODY_LIMIT_MB", default_value_t = HttpSettings::default().body_limit >> 20)]
    pub body_limit_mb: usize,
    /// Longest a request may take, in seconds.
    #[arg(long, env = "MTGP_REQUEST_TIMEOUT_SECS", default_value_t = HttpSettings::default().timeout.as_secs())]
    pub request_timeout_secs: u64,
    /// Which requests need a bearer token: none, changes only, or all (see `mtgp token`).
    #[arg(long, env = "MTGP_AUTH", value_parser = auth_mode(), default_value = "off")]
    pub auth: AuthMode,
    /// Paths open without a token in every mode, comma-separated (a trailing `*` matches a prefix).
    #[arg(long, env = "MTGP_AUTH_OPEN_PATHS", default_value = DEFAULT_OPEN_PATHS)]
    pub auth_open_paths: String,
    /// Seconds a verified token is trusted before the database is asked again (revocations take effect within this; 0: every request).
    #[arg(long, env = "MTGP_AUTH_CACHE_SECS", default_value_t = DEFAULT_CACHE_TTL.as_secs())]
    pub auth_cache_secs: u64,
    /// Allow `--auth off` on a non-loopback address (anyone who can reach it may change models).
    // Boolish: the variable takes `1`/`0` and `yes`/`no` as well as `true`/`false`.
    #[arg(long, env = "MTGP_INSECURE_NO_AUTH", value_parser = clap::builder::BoolishValueParser::new())]
    pub insecure_no_auth: bool,
    /// Predictions (predict, evaluate, OIP infer) admitted at once; more get a 503 with Retry-After.
    #[arg(long, env = "MTGP_MAX_CONCURRENT_PREDICTIONS", default_value_t = HttpSettings::default().max_concurrent_predictions)]
    pub max_concurrent_predictions: usize,
    /// The Retry-After of a shed prediction, in seconds.
    #[arg(long, env = "MTGP_RETRY_AFTER_SECS", default_value_t = HttpSettings::default().retry_after_secs)]
    pub retry_after_secs: u64,
}

/// The use cases' limits of `mtgp serve`.
#[derive(Debug, Clone, Args)]
pub struct LimitArgs {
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

impl From<&LimitArgs> for Limits {
    fn from(a: &LimitArgs) -> Self {
        Limits {
            max_upload_rows: a.max_upload_rows,
            max_predict_points: a.max_predict_points,
            max_restarts: a.max_restarts,
            max_iterations: a.max_iterations,
            max_training_per_dataset: a.max_training_per_dataset,
        }
    }
}

impl From<&ServeArgs> for Config {
    fn from(a: &ServeArgs) -> Self {
        let s = &a.server;
        Self {
            core: CoreSettings {
                database_url: a.database.database_url.clone(),
                workers: a.workers.threads(),
                model_cache_bytes: s.model_cache_mb << 20,
                worker: a.workers.settings(Duration::from_secs(1)),
                limits: Limits::from(&a.limits),
                parallelism: mtgp_core::two_cores(),
                ..CoreSettings::new(a.database.database_url.clone())
            },
            http: HttpSettings {
                body_limit: s.body_limit_mb << 20,
                timeout: Duration::from_secs(s.request_timeout_secs.max(1)),
                auth: AuthSettings {
                    mode: s.auth,
                    open_paths: parse_open_paths(&s.auth_open_paths),
                    cache_ttl: Duration::from_secs(s.auth_cache_secs),
                    insecure_no_auth: s.insecure_no_auth,
                },
                max_concurrent_predictions: s.max_concurrent_predictions.max(1),
                retry_after_secs: s.retry_after_secs,
            },
        }
    }
}

/// The `--auth` parser: the modes by name.
pub fn auth_mode() -> impl clap::builder::TypedValueParser<Value = AuthMode> {
    clap::builder::PossibleValuesParser::new(AuthMode::ALL.map(|(_, name)| name)).map(
        |name: String| {
            name.parse::<AuthMode>()
                .expect("one of the possible values")
        },
    )
}

/// Runs `mtgp serve` until SIGINT/SIGTERM.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    telemetry::init_logging(args.log_format);
    let config = Config::from(&args);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let listener = TcpListener::bind(&args.addr)
            .await
            .with_context(|| format!("binding {}", args.addr))?;
        check_exposure(listener.local_addr()?, &config.http.auth)?;
        crate::run(config, listener, crate::shutdown_signal()).await
    })
}
