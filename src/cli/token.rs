//! `mtgp token create|list|revoke`: manages the API's bearer tokens in the service's database
//! (created and migrated like `serve` does). A token is printed once, on creation; the database
//! keeps only its SHA-256. A running server sees a revocation within its token cache's TTL
//! (`--auth-cache-secs`, 5 s by default).

use std::io::Write;

use clap::builder::TypedValueParser;
use clap::{Args, Subcommand};
use mtgp_core::Tokens;
use mtgp_core::tokens::{Scope, TokenRecord};

/// `mtgp token` flags.
#[derive(Debug, Clone, Args)]
pub struct TokenArgs {
    /// SQLite database URL of the service (the file is created if missing).
    #[arg(
        long,
        env = "MTGP_DATABASE_URL",
        default_value = "sqlite://mtgp.db",
        global = true
    )]
    pub database_url: String,
    #[command(subcommand)]
    pub command: TokenCommand,
}

/// What to do.
#[derive(Debug, Clone, Subcommand)]
pub enum TokenCommand {
    /// Create a token and print it (only this once) on standard output.
    Create {
        /// `read` (reads, predictions) or `write` (also changes; implies `read`).
        #[arg(long, value_parser = scope())]
        scope: Scope,
        /// A unique name to list and revoke it by.
        #[arg(long)]
        name: Option<String>,
    },
    /// List tokens: id, name, scope, created, revoked (never the token).
    List,
    /// Revoke a token by id or name.
    Revoke {
        /// The token's id or name.
        id_or_name: String,
    },
}

/// The `--scope` parser: the scopes by name.
fn scope() -> impl clap::builder::TypedValueParser<Value = Scope> {
    clap::builder::PossibleValuesParser::new(Scope::ALL.map(Scope::as_str))
        .map(|name: String| Scope::parse(&name).expect("one of the possible values"))
}

/// Runs `mtgp token`.
pub fn run(args: TokenArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        let tokens = Tokens::connect(&args.database_url).await?;
        let result = execute(&tokens, args.command).await;
        tokens.close().await;
        result
    })
}

async fn execute(tokens: &Tokens, command: TokenCommand) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match command {
        TokenCommand::Create { scope, name } => {
            let (record, secret) = tokens.issue(scope, name.as_deref()).await?;
            eprintln!(
                "created {} token {}{}; it is shown only now:",
                record.scope,
                record.id,
                record
                    .name
                    .as_deref()
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            );
            writeln!(out, "{secret}")?;
        }
        TokenCommand::List => {
            write!(out, "{}", table(&tokens.list().await?))?;
        }
        TokenCommand::Revoke { id_or_name } => {
            let record = tokens.revoke(&id_or_name).await?;
            eprintln!(
                "revoked token {}; running servers refuse it once their token cache expires",
                record.id
            );
        }
    }
    Ok(())
}

/// The token list as aligned columns with a header.
pub fn table(tokens: &[TokenRecord]) -> String {
    let header = ["ID", "NAME", "SCOPE", "CREATED", "REVOKED"].map(str::to_owned);
    let rows: Vec<[String; 5]> = std::iter::once(header)
        .chain(tokens.iter().map(|t| {
            [
                t.id.clone(),
                t.name.clone().unwrap_or_else(|| "-".into()),
                t.scope.clone(),
                t.created_at.clone(),
                t.revoked_at.clone().unwrap_or_else(|| "-".into()),
            ]
        }))
        .collect();
    let widths: Vec<usize> = (0..5)
        .map(|c| rows.iter().map(|r| r[c].len()).max().unwrap_or(0))
        .collect();
    rows.iter()
        .map(|r| {
            let cells: Vec<String> = r
                .iter()
                .zip(&widths)
                .map(|(cell, w)| format!("{cell:<w$}"))
                .collect();
            format!("{}\n", cells.join("  ").trim_end())
        })
        .collect()
}
