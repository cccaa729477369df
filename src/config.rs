//! Service configuration: flags, with `MTGP_*` environment variables as fallbacks.

/// `mtgp serve` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "MTGP_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// SQLite database URL (the file is created if missing).
    #[arg(long, env = "MTGP_DATABASE_URL", default_value = "sqlite://mtgp.db")]
    pub database_url: String,
    /// Training worker threads.
    #[arg(long, env = "MTGP_WORKERS")]
    pub workers: Option<usize>,
}
