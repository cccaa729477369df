use std::net::SocketAddr;

use axum::http::Method;

use super::*;
use mtgp_core::tokens::Scope;

#[test]
fn bearer_headers_parse() {
    assert_eq!(bearer("Bearer abc"), Some("abc"));
    assert_eq!(bearer("bearer abc"), Some("abc"));
    assert_eq!(bearer("BEARER   abc  "), Some("abc"));
    assert_eq!(bearer("Basic abc"), None);
    assert_eq!(bearer("Bearer"), None);
    assert_eq!(bearer("Bearer "), None);
    assert_eq!(bearer("Bearer a b"), None);
    assert_eq!(bearer("abc"), None);
}

#[test]
fn posts_that_only_compute_are_reads() {
    let cases = [
        (Method::GET, "/v1/models/{id}", Scope::Read),
        (Method::HEAD, "/v1/models", Scope::Read),
        (Method::POST, "/v1/models/{id}/predict", Scope::Read),
        (Method::POST, "/v1/models/{id}/evaluate", Scope::Read),
        (Method::POST, "/v1/models/{id}/suggest", Scope::Read),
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
