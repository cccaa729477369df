//! Bearer-token authentication: the `--auth off|writes|required` modes, which routes read and
//! which write, the open paths, and the refusal to expose an unauthenticated server.
//!
//! A request needs `write` when it changes something (POST, PUT, PATCH, DELETE), except the POSTs
//! that only compute an answer (`predict`, `evaluate`, `suggest`, OIP `infer`), which need `read` like every
//! GET. `writes` checks only the requests that need `write`; `required` checks every request
//! outside the open paths. 401 (with `WWW-Authenticate: Bearer`) answers a missing, unknown or
//! revoked token; 403 a token without the scope; as problem+json, or `{"error": ...}` under `/v2`.

pub mod openapi;
#[cfg(test)]
mod tests;

use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{MatchedPath, Request};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::response::{IntoResponse, Response};
use mtgp_core::tokens::{Scope, Verifier};
use mtgp_core::{CoreError, Tokens};

use super::error::{ApiError, OipError, answer, is_oip};

/// Which requests need a token.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AuthMode {
    /// No request needs a token (allowed on a loopback address, or with `--insecure-no-auth`).
    #[default]
    Off,
    /// Changes need a `write` token; reads are open.
    Writes,
    /// Reads need a `read` token and changes a `write` token.
    Required,
}

impl AuthMode {
    /// Every mode, by its name.
    pub const ALL: [(AuthMode, &'static str); 3] = [
        (AuthMode::Off, "off"),
        (AuthMode::Writes, "writes"),
        (AuthMode::Required, "required"),
    ];
}

impl FromStr for AuthMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .iter()
            .find(|(_, name)| *name == s)
            .map(|(mode, _)| *mode)
            .ok_or_else(|| format!("unknown auth mode {s:?}: off, writes or required"))
    }
}

/// The paths open in every mode by default: liveness, readiness, metrics, the dashboard's page
/// shell (it holds no data; its scripts send the token the user enters) and the API document.
pub const DEFAULT_OPEN_PATHS: &str = "/healthz,/readyz,/metrics,/v2/health/*,/,/openapi.json";

/// How long a verified token's scope is remembered, so a revocation takes effect within it.
pub const DEFAULT_CACHE_TTL: Duration = Duration::from_secs(5);

/// Authentication settings of the HTTP layer.
#[derive(Debug, Clone)]
pub struct AuthSettings {
    /// Which requests need a token.
    pub mode: AuthMode,
    /// Paths never checked: exact, or a prefix when ending in `*`.
    pub open_paths: Vec<String>,
    /// How long a verified token is trusted without asking the database (zero: never).
    pub cache_ttl: Duration,
    /// Allow `off` on an address other machines can reach.
    pub insecure_no_auth: bool,
}

impl Default for AuthSettings {
    fn default() -> Self {
        Self {
            mode: AuthMode::Off,
            open_paths: parse_open_paths(DEFAULT_OPEN_PATHS),
            cache_ttl: DEFAULT_CACHE_TTL,
            insecure_no_auth: false,
        }
    }
}

/// The paths of a comma-separated list.
pub fn parse_open_paths(list: &str) -> Vec<String> {
    list.split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(str::to_owned)
        .collect()
}

/// Whether `path` is one of `open` (exact, or under a `prefix*`).
pub fn is_open(open: &[String], path: &str) -> bool {
    open.iter().any(|p| match p.strip_suffix('*') {
        Some(prefix) => path.starts_with(prefix),
        None => path == p,
    })
}

/// The route templates of POSTs that only read: they compute an answer and store nothing.
pub const READ_POSTS: [&str; 4] = [
    "/v1/models/{id}/predict",
    "/v1/models/{id}/evaluate",
    "/v1/models/{id}/suggest",
    "/v2/models/{id}/infer",
];

/// The scope a request needs, by method and matched route template.
pub fn needed_scope(method: &Method, route: Option<&str>) -> Scope {
    let reads_by_method = matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS);
    let read_post = *method == Method::POST && route.is_some_and(|r| READ_POSTS.contains(&r));
    if reads_by_method || read_post {
        Scope::Read
    } else {
        Scope::Write
    }
}

/// Refuses to serve without authentication on an address other machines can reach, unless
/// `insecure_no_auth` says so.
pub fn check_exposure(addr: SocketAddr, settings: &AuthSettings) -> anyhow::Result<()> {
    let loopback = addr.ip().to_canonical().is_loopback();
    if settings.mode != AuthMode::Off || loopback {
        return Ok(());
    }
    if settings.insecure_no_auth {
        tracing::warn!(%addr, "serving without authentication on a non-loopback address: anyone who can reach it may change models");
        return Ok(());
    }
    anyhow::bail!(
        "refusing to serve on {addr} without authentication: it is not a loopback address, so \
         other machines could change models. Use `--auth writes` or `--auth required` (MTGP_AUTH) \
         with a token from `mtgp token create`, or pass `--insecure-no-auth` to accept the risk"
    )
}

/// The middleware's state: settings and the token verifier.
pub struct Guard {
    settings: AuthSettings,
    verifier: Verifier,
}

impl Guard {
    /// A guard over `tokens`.
    pub fn shared(tokens: &Tokens, settings: &AuthSettings) -> Arc<Self> {
        if settings.mode != AuthMode::Off
            && let Ok(runtime) = tokio::runtime::Handle::try_current()
        {
            runtime.spawn(warn_without_tokens(tokens.clone(), settings.mode));
        }
        Arc::new(Self {
            verifier: tokens.verifier(settings.cache_ttl),
            settings: settings.clone(),
        })
    }
}

/// Logs a warning when no token could pass the guard (an operator who forgot `mtgp token create`).
async fn warn_without_tokens(tokens: Tokens, mode: AuthMode) {
    if let Ok(0) = tokens.active().await {
        tracing::warn!(
            ?mode,
            "authentication is on but no token exists: create one with `mtgp token create --scope write`"
        );
    }
}

/// What a request needs of the guard, decided without waiting.
pub enum Check {
    /// Nothing: let it through.
    Pass,
    /// A refusal (no bearer token where one is needed).
    Refused(Response),
    /// Its bearer token verified for this scope (which may ask the database).
    Verify(Scope),
}

/// The step's part that needs no token lookup.
pub fn check(guard: &Guard, req: &Request) -> Check {
    let settings = &guard.settings;
    if settings.mode == AuthMode::Off {
        return Check::Pass;
    }
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(MatchedPath::as_str);
    let needed = needed_scope(req.method(), route);
    let path = req.uri().path();
    // `writes` lets every read through, open or not: the open paths matter for the rest.
    if (settings.mode == AuthMode::Writes && needed == Scope::Read)
        || is_open(&settings.open_paths, path)
    {
        return Check::Pass;
    }
    if presented(req).is_none() {
        return Check::Refused(refuse(Refusal::Missing, needed, path));
    }
    Check::Verify(needed)
}

/// The bearer token of a request.
fn presented(req: &Request) -> Option<&str> {
    req.headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(bearer)
}

/// The middleware: lets a request through, or answers 401/403.
///
/// One step of the service's stack (`edge`), around `next`.
pub async fn authenticate<F, Fut>(guard: &Arc<Guard>, req: Request, next: F) -> Response
where
    F: FnOnce(Request) -> Fut,
    Fut: Future<Output = Response>,
{
    let needed = match check(guard, &req) {
        Check::Pass => return next(req).await,
        Check::Refused(response) => return response,
        Check::Verify(needed) => needed,
    };
    let path = req.uri().path();
    let presented = presented(&req).expect("checked: a bearer token");
    // Boxed: the token store's future would otherwise sit in every request's future, open ones
    // included, which the layers above move on each call (docs/performance.md).
    match Box::pin(guard.verifier.scope_of(presented)).await {
        Ok(Some(scope)) if scope.allows(needed) => next(req).await,
        Ok(Some(_)) => refuse(Refusal::Scope, needed, path),
        Ok(None) => refuse(Refusal::Invalid, needed, path),
        Err(e) if is_oip(path) => OipError(ApiError::from(CoreError::from(e))).into_response(),
        Err(e) => ApiError::from(CoreError::from(e)).into_response(),
    }
}

/// Why a request is refused.
#[derive(Debug, Clone, Copy)]
enum Refusal {
    /// No bearer token.
    Missing,
    /// Unknown, malformed or revoked.
    Invalid,
    /// Valid but without the scope.
    Scope,
}

/// The token of an `Authorization: Bearer <token>` header value (scheme case-insensitive,
/// RFC 6750 §2.1), or `None` for another scheme or an empty token.
pub fn bearer(header: &str) -> Option<&str> {
    let (scheme, rest) = header.split_once(' ')?;
    let token = rest.trim();
    (scheme.eq_ignore_ascii_case("bearer") && !token.is_empty() && !token.contains(' '))
        .then_some(token)
}

/// The 401/403 answer on `path`, with the RFC 6750 challenge.
fn refuse(why: Refusal, needed: Scope, path: &str) -> Response {
    let scope = needed.as_str();
    let (status, kind, title, detail, challenge) = match why {
        Refusal::Missing => (
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "Unauthorized",
            format!("this request needs a bearer token with the {scope} scope"),
            format!("Bearer realm=\"mtgp\", scope=\"{scope}\""),
        ),
        Refusal::Invalid => (
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "Unauthorized",
            "the bearer token is unknown or revoked".to_owned(),
            "Bearer realm=\"mtgp\", error=\"invalid_token\"".to_owned(),
        ),
        Refusal::Scope => (
            StatusCode::FORBIDDEN,
            "forbidden",
            "Forbidden",
            format!("the bearer token lacks the {scope} scope this request needs"),
            format!("Bearer realm=\"mtgp\", error=\"insufficient_scope\", scope=\"{scope}\""),
        ),
    };
    let mut response = answer(is_oip(path), status, kind, title, detail, vec![]);
    if let Ok(value) = HeaderValue::from_str(&challenge) {
        response
            .headers_mut()
            .insert(header::WWW_AUTHENTICATE, value);
    }
    response
}
