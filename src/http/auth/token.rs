//! Bearer tokens: the secret's form, its hash, scopes, and the verifier the middleware asks (with
//! a short-lived cache, so the predict path does not read the database on every request).
//!
//! A token is `mtgp_` followed by 64 lowercase hex digits (256 random bits). The database keeps
//! only its SHA-256; a presented token is hashed, looked up by that hash, and the stored hash is
//! compared with the computed one in constant time. Because the lookup key is a hash of the
//! secret, a timing difference in the lookup tells nothing that helps to forge a token.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use hashlink::LruCache;
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::store::tokens::TokenRecord;
use crate::store::{Store, StoreError};

/// The prefix of every token (lets secret scanners recognise one).
pub const PREFIX: &str = "mtgp_";
/// Random bytes in a token.
const SECRET_BYTES: usize = 32;

/// What a token may do: `write` implies `read`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum)]
pub enum Scope {
    /// Read datasets and models, predict, evaluate.
    Read,
    /// Everything `read` may, and change datasets and models.
    Write,
}

impl Scope {
    /// The name stored and shown.
    pub fn as_str(self) -> &'static str {
        match self {
            Scope::Read => "read",
            Scope::Write => "write",
        }
    }

    /// The scope of a stored name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "read" => Some(Scope::Read),
            "write" => Some(Scope::Write),
            _ => None,
        }
    }

    /// Whether a token of this scope may do what `needed` requires.
    pub fn allows(self, needed: Scope) -> bool {
        self >= needed
    }
}

/// Lowercase hex of bytes.
fn to_hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes
        .iter()
        .fold(String::with_capacity(bytes.len() * 2), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

/// A fresh secret token.
pub fn generate() -> String {
    let mut secret = [0u8; SECRET_BYTES];
    // ThreadRng is a ChaCha CSPRNG seeded from the operating system.
    rand::fill(&mut secret);
    format!("{PREFIX}{}", to_hex(&secret))
}

/// The SHA-256 of a token, as stored (lowercase hex).
pub fn hash(token: &str) -> String {
    to_hex(&Sha256::digest(token.as_bytes()))
}

/// Whether `token` has the form of one this service issues (anything else is rejected without a
/// database lookup).
pub fn well_formed(token: &str) -> bool {
    token.strip_prefix(PREFIX).is_some_and(|hex| {
        hex.len() == SECRET_BYTES * 2 && hex.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
    })
}

/// The token of an `Authorization: Bearer <token>` header value (scheme case-insensitive,
/// RFC 6750 §2.1), or `None` for another scheme or an empty token.
pub fn bearer(header: &str) -> Option<&str> {
    let (scheme, rest) = header.split_once(' ')?;
    let token = rest.trim();
    (scheme.eq_ignore_ascii_case("bearer") && !token.is_empty() && !token.contains(' '))
        .then_some(token)
}

/// Creates a token: stores its hash and returns the record with the secret (shown once).
pub async fn issue(
    store: &Store,
    scope: Scope,
    name: Option<&str>,
) -> Result<(TokenRecord, String), StoreError> {
    if let Some(n) = name {
        // Names and ids share `revoke <id-or-name>`, so a name may not look like an id.
        if n.trim().is_empty() || uuid::Uuid::parse_str(n).is_ok() {
            return Err(StoreError::Conflict(format!(
                "\"{n}\" cannot be a token name (empty or shaped like a token id)"
            )));
        }
    }
    let secret = generate();
    let record = store
        .insert_token(name, scope.as_str(), &hash(&secret))
        .await?;
    Ok((record, secret))
}

/// Checks presented tokens against the database, caching the scope of a valid token for `ttl`
/// (so a revocation takes effect within `ttl`; zero disables the cache).
pub struct Verifier {
    store: Store,
    ttl: Duration,
    cache: Mutex<LruCache<String, (Scope, Instant)>>,
}

/// Tokens whose scope is remembered at once (an LRU beyond that).
const CACHE_ENTRIES: usize = 1024;

impl Verifier {
    /// A verifier over `store`.
    pub fn new(store: Store, ttl: Duration) -> Self {
        Self {
            store,
            ttl,
            cache: Mutex::new(LruCache::new(CACHE_ENTRIES)),
        }
    }

    /// The scope of an active token, `None` for an unknown, malformed or revoked one.
    pub async fn scope_of(&self, token: &str) -> Result<Option<Scope>, StoreError> {
        if !well_formed(token) {
            return Ok(None);
        }
        let digest = hash(token);
        if let Some(scope) = self.cached(&digest) {
            return Ok(Some(scope));
        }
        let Some(found) = self.store.active_token(&digest).await? else {
            return Ok(None);
        };
        let same: bool = found.token_hash.as_bytes().ct_eq(digest.as_bytes()).into();
        let scope = Scope::parse(&found.scope).filter(|_| same);
        if let Some(scope) = scope {
            self.remember(digest, scope);
        }
        Ok(scope)
    }

    fn cached(&self, digest: &str) -> Option<Scope> {
        if self.ttl.is_zero() {
            return None;
        }
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        match cache.get(digest) {
            Some(&(scope, at)) if at.elapsed() < self.ttl => Some(scope),
            Some(_) => {
                cache.remove(digest);
                None
            }
            None => None,
        }
    }

    fn remember(&self, digest: String, scope: Scope) {
        if self.ttl.is_zero() {
            return;
        }
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        cache.insert(digest, (scope, Instant::now()));
    }
}
