//! Bearer-token authentication: each mode, the open paths, revocation, the refusal to serve an
//! unauthenticated non-loopback address, and the `mtgp token` command against a live server.
//! The command-line half (`mtgp serve`, `mtgp token`) is in `auth/cli.rs`.

mod cli;

use mtgp_core::tokens::Scope;
use mtgp_http::{AuthMode, AuthSettings};
use reqwest::Method;
use serde_json::{Value, json};

use crate::helpers::*;

/// A request with an optional bearer token: status, `WWW-Authenticate`, content type and body.
async fn call(
    app: &TestApp,
    method: Method,
    path: &str,
    token: Option<&str>,
    body: Option<Value>,
) -> (u16, String, String, Value) {
    let mut req = app.client.request(method, app.url(path));
    if let Some(t) = token {
        req = req.bearer_auth(t);
    }
    if let Some(b) = body {
        req = req.json(&b);
    }
    let resp = req.send().await.expect("request");
    let header = |name: &str| {
        resp.headers()
            .get(name)
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_owned()
    };
    let (challenge, content_type) = (header("www-authenticate"), header("content-type"));
    let status = resp.status().as_u16();
    let text = resp.text().await.expect("body");
    let body = serde_json::from_str(&text).unwrap_or(Value::String(text));
    (status, challenge, content_type, body)
}

async fn issue(app: &TestApp, scope: Scope) -> String {
    app.core.tokens().issue(scope, None).await.expect("issue").1
}

fn new_dataset(name: &str) -> Option<Value> {
    Some(json!({"name": name, "columns": ["p1", "c1"]}))
}

/// Asserts a 401/403 problem+json answer carrying a Bearer challenge.
fn assert_problem(got: &(u16, String, String, Value), status: u16, challenge_part: &str) {
    let (code, challenge, content_type, body) = got;
    assert_eq!(*code, status, "{body}");
    assert!(challenge.starts_with("Bearer"), "{challenge}");
    assert!(challenge.contains(challenge_part), "{challenge}");
    assert_eq!(content_type, "application/problem+json");
    assert_eq!(body["status"], status);
    let kind = if status == 401 {
        "unauthorized"
    } else {
        "forbidden"
    };
    assert_eq!(body["type"], format!("https://mtgp.dev/problems/{kind}"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn off_needs_no_token() {
    let app = spawn_app(0).await;
    let created = call(&app, Method::POST, "/v1/datasets", None, new_dataset("a")).await;
    assert_eq!(created.0, 201, "{}", created.3);
    // A token is not even looked at.
    let ignored = call(&app, Method::GET, "/v1/datasets", Some("garbage"), None).await;
    assert_eq!(ignored.0, 200);
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn writes_mode_guards_changes_only() {
    let app = spawn_app_with_auth(AuthMode::Writes).await;
    let read = issue(&app, Scope::Read).await;
    let write = issue(&app, Scope::Write).await;

    assert_eq!(
        call(&app, Method::GET, "/v1/datasets", None, None).await.0,
        200
    );
    let missing = call(&app, Method::POST, "/v1/datasets", None, new_dataset("a")).await;
    assert_problem(&missing, 401, "scope=\"write\"");
    for bad in [mtgp_core::tokens::generate(), "not-a-token".to_owned()] {
        let got = call(
            &app,
            Method::POST,
            "/v1/datasets",
            Some(&bad),
            new_dataset("a"),
        )
        .await;
        assert_problem(&got, 401, "error=\"invalid_token\"");
    }
    // Another scheme is no bearer token.
    let basic = app
        .client
        .post(app.url("/v1/datasets"))
        .basic_auth("u", Some(&write))
        .json(&new_dataset("a"))
        .send()
        .await
        .expect("request");
    assert_eq!(basic.status().as_u16(), 401);
    let weak = call(
        &app,
        Method::POST,
        "/v1/datasets",
        Some(&read),
        new_dataset("a"),
    )
    .await;
    assert_problem(&weak, 403, "error=\"insufficient_scope\"");
    let ok = call(
        &app,
        Method::POST,
        "/v1/datasets",
        Some(&write),
        new_dataset("a"),
    )
    .await;
    assert_eq!(ok.0, 201, "{}", ok.3);
    // Nothing was created by the refused requests.
    let listed = call(&app, Method::GET, "/v1/datasets", None, None).await;
    assert_eq!(
        listed.3["datasets"].as_array().map(Vec::len),
        Some(1),
        "{}",
        listed.3
    );
    // A DELETE is a change too.
    let delete = call(&app, Method::DELETE, "/v1/datasets/a", Some(&read), None).await;
    assert_problem(&delete, 403, "scope=\"write\"");
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn required_mode_guards_reads_and_keeps_compute_posts_reads() {
    let app = spawn_app_with_auth(AuthMode::Required).await;
    let read = issue(&app, Scope::Read).await;
    let write = issue(&app, Scope::Write).await;

    let anonymous = call(&app, Method::GET, "/v1/datasets", None, None).await;
    assert_problem(&anonymous, 401, "scope=\"read\"");
    assert_eq!(
        call(&app, Method::GET, "/v1/datasets", Some(&read), None)
            .await
            .0,
        200
    );
    // `write` implies `read`.
    assert_eq!(
        call(&app, Method::GET, "/v1/datasets", Some(&write), None)
            .await
            .0,
        200
    );
    // Predict and evaluate are POSTs but reads: a read token reaches the handler (no such model).
    for path in ["/v1/models/nope/predict", "/v1/models/nope/evaluate"] {
        let got = call(&app, Method::POST, path, Some(&read), Some(json!({}))).await;
        assert!(![401, 403].contains(&got.0), "{path}: {got:?}");
        assert_eq!(
            call(&app, Method::POST, path, None, Some(json!({})))
                .await
                .0,
            401
        );
    }
    // Adapt creates a model: a change.
    let adapt = call(
        &app,
        Method::POST,
        "/v1/models/nope/adapt",
        Some(&read),
        Some(json!({})),
    )
    .await;
    assert_problem(&adapt, 403, "scope=\"write\"");

    // The OIP routes answer in their own error shape.
    let infer = json!({"parameters": {"task": "t"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [1, 1], "data": [0.5]}]});
    let (status, challenge, _, body) = call(
        &app,
        Method::POST,
        "/v2/models/nope/infer",
        None,
        Some(infer.clone()),
    )
    .await;
    assert_eq!(status, 401);
    assert!(challenge.starts_with("Bearer"));
    assert!(
        body["error"].as_str().is_some_and(|e| e.contains("bearer")),
        "{body}"
    );
    assert!(body.get("type").is_none(), "{body}");
    let (status, _, _, body) = call(
        &app,
        Method::POST,
        "/v2/models/nope/infer",
        Some(&read),
        Some(infer),
    )
    .await;
    assert_eq!(status, 404, "{body}");
    assert!(body["error"].is_string(), "{body}");
    assert_eq!(call(&app, Method::GET, "/v2", None, None).await.0, 401);
    assert_eq!(
        call(&app, Method::GET, "/v2", Some(&read), None).await.0,
        200
    );
    // An unknown path is not revealed to an anonymous client.
    assert_eq!(
        call(&app, Method::GET, "/v1/nothing", None, None).await.0,
        401
    );
    assert_eq!(
        call(&app, Method::GET, "/v1/nothing", Some(&read), None)
            .await
            .0,
        404
    );
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn open_paths_stay_open_and_are_configurable() {
    let app = spawn_app_with_auth(AuthMode::Required).await;
    for path in [
        "/healthz",
        "/readyz",
        "/metrics",
        "/v2/health/live",
        "/v2/health/ready",
        "/",
        "/openapi.json",
    ] {
        let got = call(&app, Method::GET, path, None, None).await;
        assert_eq!(got.0, 200, "{path}");
    }
    app.stop().await;

    let (dir, url) = temp_db();
    let mut config = test_config(&url, 0);
    config.http.auth = AuthSettings {
        mode: AuthMode::Required,
        open_paths: vec!["/healthz".into()],
        ..AuthSettings::default()
    };
    let app = spawn_with(config).await;
    assert_eq!(call(&app, Method::GET, "/healthz", None, None).await.0, 200);
    for closed in ["/metrics", "/", "/openapi.json", "/v2/health/live"] {
        assert_eq!(
            call(&app, Method::GET, closed, None, None).await.0,
            401,
            "{closed}"
        );
    }
    app.stop().await;
    drop(dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_revoked_token_is_refused() {
    let app = spawn_app_with_auth(AuthMode::Required).await;
    let (record, secret) = app
        .core
        .tokens()
        .issue(Scope::Write, Some("robot"))
        .await
        .expect("issue");
    assert_eq!(
        call(&app, Method::GET, "/v1/models", Some(&secret), None)
            .await
            .0,
        200
    );
    app.core.tokens().revoke(&record.id).await.expect("revoke");
    let got = call(&app, Method::GET, "/v1/models", Some(&secret), None).await;
    assert_problem(&got, 401, "error=\"invalid_token\"");
    app.stop().await;
}
