use std::net::SocketAddr;
use std::time::Duration;

use axum::http::Method;

use super::token::{self, Scope, Verifier};
use super::*;

#[test]
fn the_hash_is_sha256_in_lowercase_hex() {
    // FIPS 180-2, appendix B.1: SHA-256("abc").
    assert_eq!(
        token::hash("abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
    // The empty message (FIPS 180-2 test vectors).
    assert_eq!(
        token::hash(""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );
}

#[test]
fn generated_tokens_are_well_formed_and_distinct() {
    let a = token::generate();
    let b = token::generate();
    assert_ne!(a, b);
    for t in [&a, &b] {
        assert!(t.starts_with("mtgp_"), "{t}");
        assert_eq!(t.len(), 5 + 64);
        assert!(token::well_formed(t), "{t}");
    }
    assert!(!token::well_formed("mtgp_"));
    assert!(!token::well_formed(&a.to_uppercase()));
    assert!(!token::well_formed(&a[..a.len() - 1]));
    assert!(!token::well_formed(&format!("{a}0")));
    assert!(!token::well_formed(&a.replacen("mtgp_", "mtgq_", 1)));
}

#[test]
fn bearer_headers_parse() {
    assert_eq!(token::bearer("Bearer abc"), Some("abc"));
    assert_eq!(token::bearer("bearer abc"), Some("abc"));
    assert_eq!(token::bearer("BEARER   abc  "), Some("abc"));
    assert_eq!(token::bearer("Basic abc"), None);
    assert_eq!(token::bearer("Bearer"), None);
    assert_eq!(token::bearer("Bearer "), None);
    assert_eq!(token::bearer("Bearer a b"), None);
    assert_eq!(token::bearer("abc"), None);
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

#[test]
fn posts_that_only_compute_are_reads() {
    let cases = [
        (Method::GET, "/v1/models/{id}", Scope::Read),
        (Method::HEAD, "/v1/models", Scope::Read),
        (Method::POST, "/v1/models/{id}/predict", Scope::Read),
        (Method::POST, "/v1/models/{id}/evaluate", Scope::Read),
        (Method::POST, "/v2/models/{id}/infer", Scope::Read),
        (Method::POST, "/v1/models/{id}/adapt", Scope::Write),
        (Method::POST, "/v1/models/{id}/cancel", Scope::Write),
        (Method::POST, "/v1/models", Scope::Write),
        (
            Method::POST,
            "/v1/datasets/{dataset}/observations",
            Scope::Write,
        ),
        (Method::DELETE, "/v1/models/{id}", Scope::Write),
        (Method::PUT, "/v1/models/{id}", Scope::Write),
        (Method::PATCH, "/v1/models/{id}", Scope::Write),
    ];
    for (method, route, scope) in cases {
        assert_eq!(
            needed_scope(&method, Some(route)),
            scope,
            "{method} {route}"
        );
    }
    // An unmatched route is judged by its method alone.
    assert_eq!(needed_scope(&Method::POST, None), Scope::Write);
    assert_eq!(needed_scope(&Method::GET, None), Scope::Read);
}

#[test]
fn open_paths_are_exact_or_prefixes() {
    let open = parse_open_paths(" /healthz, /v2/health/* ,,/");
    assert_eq!(open, ["/healthz", "/v2/health/*", "/"]);
    assert!(is_open(&open, "/healthz"));
    assert!(is_open(&open, "/"));
    assert!(is_open(&open, "/v2/health/live"));
    assert!(is_open(&open, "/v2/health/ready"));
    assert!(!is_open(&open, "/healthz/x"));
    assert!(!is_open(&open, "/v2/health"));
    assert!(!is_open(&open, "/v1/models"));
    let defaults = parse_open_paths(DEFAULT_OPEN_PATHS);
    for p in [
        "/healthz",
        "/readyz",
        "/metrics",
        "/v2/health/live",
        "/",
        "/openapi.json",
    ] {
        assert!(is_open(&defaults, p), "{p}");
    }
    for p in ["/v2", "/v1/datasets", "/v2/models/x/infer"] {
        assert!(!is_open(&defaults, p), "{p}");
    }
}

#[test]
fn only_loopback_may_serve_without_auth() {
    let off = AuthSettings::default();
    let insecure = AuthSettings {
        insecure_no_auth: true,
        ..AuthSettings::default()
    };
    let writes = AuthSettings {
        mode: AuthMode::Writes,
        ..AuthSettings::default()
    };
    let addr = |s: &str| s.parse::<SocketAddr>().unwrap();
    for local in [
        "127.0.0.1:8080",
        "[::1]:8080",
        "[::ffff:127.0.0.1]:8080",
        "127.1.2.3:0",
    ] {
        assert!(check_exposure(addr(local), &off).is_ok(), "{local}");
    }
    for exposed in ["0.0.0.0:8080", "[::]:8080", "192.168.1.5:80"] {
        let refused = check_exposure(addr(exposed), &off).unwrap_err().to_string();
        assert!(refused.contains("--insecure-no-auth"), "{refused}");
        assert!(check_exposure(addr(exposed), &insecure).is_ok());
        assert!(check_exposure(addr(exposed), &writes).is_ok());
    }
}

#[tokio::test]
async fn the_verifier_knows_active_tokens_and_forgets_revoked_ones() {
    let store = crate::store::Store::in_memory().await.unwrap();
    let (record, secret) = token::issue(&store, Scope::Read, Some("dash"))
        .await
        .unwrap();
    assert_eq!(record.scope, "read");
    let uncached = Verifier::new(store.clone(), Duration::ZERO);
    let cached = Verifier::new(store.clone(), Duration::from_secs(3600));
    assert_eq!(uncached.scope_of(&secret).await.unwrap(), Some(Scope::Read));
    assert_eq!(cached.scope_of(&secret).await.unwrap(), Some(Scope::Read));
    // Unknown and malformed tokens.
    assert_eq!(uncached.scope_of(&token::generate()).await.unwrap(), None);
    assert_eq!(uncached.scope_of("not-a-token").await.unwrap(), None);

    store.revoke_token("dash").await.unwrap();
    assert_eq!(uncached.scope_of(&secret).await.unwrap(), None);
    // The cache answers from memory until its TTL passes: this is the documented delay.
    assert_eq!(cached.scope_of(&secret).await.unwrap(), Some(Scope::Read));

    // Names cannot look like ids (revoke takes either).
    let id_like = uuid::Uuid::new_v4().to_string();
    assert!(
        token::issue(&store, Scope::Write, Some(&id_like))
            .await
            .is_err()
    );
    assert!(token::issue(&store, Scope::Write, Some(" ")).await.is_err());
}
