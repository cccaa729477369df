//! API tokens: issuing, listing and revoking them, the secret's form and hash, scopes, and the
//! verifier the authentication middleware asks (with a short-lived cache, so the predict path
//! does not read the database on every request).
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

pub use mtgp_store::tokens::TokenRecord;
use mtgp_store::{Store, StoreError};

use crate::CoreResult;

/// The prefix of every token (lets secret scanners recognise one).
pub const PREFIX: &str = "mtgp_";
/// Random bytes in a token.
const SECRET_BYTES: usize = 32;

/// What a token may do: `write` implies `read`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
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

    /// Both scopes.
    pub const ALL: [Scope; 2] = [Scope::Read, Scope::Write];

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

/// The token use cases.
#[derive(Clone)]
pub struct Tokens {
    store: Store,
}

impl Tokens {
    pub(crate) fn new(store: Store) -> Self {
        Self { store }
    }

    /// The tokens of the database at `url` alone (created and migrated as `Core::start` does),
    /// for the command line; close it with [`Tokens::close`].
    pub async fn connect(url: &str) -> anyhow::Result<Self> {
        use anyhow::Context;
        let store = Store::connect(url)
            .await
            .with_context(|| format!("opening {}", mtgp_store::mask_password(url)))?;
        Ok(Self { store })
    }

    /// Closes the database connections.
    pub async fn close(&self) {
        self.store.close().await;
    }

    /// Creates a token: stores its hash and returns the record with the secret (shown once).
    pub async fn issue(
        &self,
        scope: Scope,
        name: Option<&str>,
    ) -> CoreResult<(TokenRecord, String)> {
        Ok(issue(&self.store, scope, name).await?)
    }

    /// Every token, oldest first (never the secret).
    pub async fn list(&self) -> CoreResult<Vec<TokenRecord>> {
        Ok(self.store.list_tokens().await?)
    }

    /// Revokes the token with this id or name.
    pub async fn revoke(&self, id_or_name: &str) -> CoreResult<TokenRecord> {
        Ok(self.store.revoke_token(id_or_name).await?)
    }

    /// How many tokens are not revoked.
    pub async fn active(&self) -> CoreResult<i64> {
        Ok(self.store.active_token_count().await?)
    }

    /// A verifier that trusts a verified token for `ttl` (zero: asks every time).
    pub fn verifier(&self, ttl: Duration) -> Verifier {
        Verifier::new(self.store.clone(), ttl)
    }
}

async fn issue(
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
    fn new(store: Store, ttl: Duration) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_is_sha256_in_lowercase_hex() {
        // FIPS 180-2, appendix B.1: SHA-256("abc").
        assert_eq!(
            hash("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        // The empty message (FIPS 180-2 test vectors).
        assert_eq!(
            hash(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    #[test]
    fn generated_tokens_are_well_formed_and_distinct() {
        let a = generate();
        let b = generate();
        assert_ne!(a, b);
        for t in [&a, &b] {
            assert!(t.starts_with("mtgp_"), "{t}");
            assert_eq!(t.len(), 5 + 64);
            assert!(well_formed(t), "{t}");
        }
        assert!(!well_formed("mtgp_"));
        assert!(!well_formed(&a.to_uppercase()));
        assert!(!well_formed(&a[..a.len() - 1]));
        assert!(!well_formed(&format!("{a}0")));
        assert!(!well_formed(&a.replacen("mtgp_", "mtgq_", 1)));
    }

    #[test]
    fn write_implies_read() {
        assert!(Scope::Write.allows(Scope::Read));
        assert!(Scope::Write.allows(Scope::Write));
        assert!(Scope::Read.allows(Scope::Read));
        assert!(!Scope::Read.allows(Scope::Write));
        for s in [Scope::Read, Scope::Write] {
            assert_eq!(Scope::parse(s.as_str()), Some(s));
        }
        assert_eq!(Scope::parse("admin"), None);
    }

    #[tokio::test]
    async fn the_verifier_knows_active_tokens_and_forgets_revoked_ones() {
        let store = Store::in_memory().await.unwrap();
        let (record, secret) = issue(&store, Scope::Read, Some("dash")).await.unwrap();
        assert_eq!(record.scope, "read");
        let uncached = Verifier::new(store.clone(), Duration::ZERO);
        let cached = Verifier::new(store.clone(), Duration::from_secs(3600));
        assert_eq!(uncached.scope_of(&secret).await.unwrap(), Some(Scope::Read));
        assert_eq!(cached.scope_of(&secret).await.unwrap(), Some(Scope::Read));
        // Unknown and malformed tokens.
        assert_eq!(uncached.scope_of(&generate()).await.unwrap(), None);
        assert_eq!(uncached.scope_of("not-a-token").await.unwrap(), None);

        store.revoke_token("dash").await.unwrap();
        assert_eq!(uncached.scope_of(&secret).await.unwrap(), None);
        // The cache answers from memory until its TTL passes: this is the documented delay.
        assert_eq!(cached.scope_of(&secret).await.unwrap(), Some(Scope::Read));

        // Names cannot look like ids (revoke takes either).
        let id_like = uuid::Uuid::new_v4().to_string();
        assert!(issue(&store, Scope::Write, Some(&id_like)).await.is_err());
        assert!(issue(&store, Scope::Write, Some(" ")).await.is_err());
    }
}
