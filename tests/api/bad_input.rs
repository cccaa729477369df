//! Every bad input of the HTTP contract (`openapi/openapi.json`) gets its 4xx, names the field, and writes nothing.
//!
//! The requests themselves are listed in `bad_input/cases.rs`; this file sends each and checks the
//! answer and that nothing was written.

mod cases;

use serde_json::{Value, json};

use crate::helpers::*;

/// What the database holds, as the API shows it (timestamps included, so any write shows).
async fn state(app: &TestApp) -> Value {
    json!({
        "datasets": app.get_json("/v1/datasets", 200).await,
        "tasks": app.get_json("/v1/datasets/bha/tasks", 200).await,
        "models": app.get_json("/v1/models", 200).await,
    })
}

enum Body {
    Json(Value),
    Raw(&'static str, Vec<u8>),
}

struct Case {
    path: String,
    body: Body,
    status: u16,
    field: Option<&'static str>,
}

fn json_case(path: &str, body: Value, status: u16, field: Option<&'static str>) -> Case {
    Case {
        path: path.into(),
        body: Body::Json(body),
        status,
        field,
    }
}

fn raw_case(
    path: &str,
    ct: &'static str,
    body: impl Into<Vec<u8>>,
    status: u16,
    field: Option<&'static str>,
) -> Case {
    Case {
        path: path.into(),
        body: Body::Raw(ct, body.into()),
        status,
        field,
    }
}

const HEADER: &str = "task,p1,p2,p3,p4,p5,p6,c1,c2,c3,c4,c5,c6\n";

fn csv(rows: &str) -> String {
    format!("{HEADER}{rows}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_bad_input_is_a_clear_4xx_and_writes_nothing() {
    let (_dir, url) = temp_db();
    let mut config = test_config(&url, 0);
    config.http.body_limit = 64 << 10;
    let app = spawn_with(config).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    app.post_json("/v1/datasets/bha/tasks", &json!({"name": "empty"}), 201)
        .await;
    let ready = app
        .post_json("/v1/models", &quick_config("bha", &["c4"]), 202)
        .await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    app.run_one().await;
    let queued = app
        .post_json("/v1/models", &quick_config("bha", &["c4"]), 202)
        .await["id"]
        .as_str()
        .unwrap()
        .to_owned();

    for case in cases::cases(&ready, &queued) {
        let before = state(&app).await;
        let req = app.client.post(app.url(&case.path));
        let req = match &case.body {
            Body::Json(v) => req.json(v),
            Body::Raw(ct, bytes) => req.header("content-type", *ct).body(bytes.clone()),
        };
        let resp = req.send().await.unwrap();
        let status = resp.status().as_u16();
        let ct = resp
            .headers()
            .get("content-type")
            .map(|v| v.to_str().unwrap().to_owned())
            .unwrap_or_default();
        let body: Value = resp.json().await.unwrap_or(Value::Null);
        assert_eq!(status, case.status, "POST {}: {body}", case.path);
        if case.path.starts_with("/v2") {
            assert!(body["error"].is_string(), "POST {}: {body}", case.path);
        } else {
            assert_eq!(ct, "application/problem+json", "POST {}", case.path);
            assert_eq!(body["status"], case.status);
            assert!(
                body["type"].is_string() && body["title"].is_string() && body["detail"].is_string()
            );
        }
        if let Some(field) = case.field {
            let fields: Vec<&str> = body["errors"].as_array().map_or(vec![], |e| {
                e.iter().filter_map(|e| e["field"].as_str()).collect()
            });
            assert!(
                fields.contains(&field),
                "POST {}: expected field {field} in {body}",
                case.path
            );
        }
        assert_eq!(
            state(&app).await,
            before,
            "POST {} wrote something",
            case.path
        );
    }

    // Query strings.
    for q in ["limit=0", "limit=abc", "cursor=zz"] {
        let body = expect(
            app.get(&format!("/v1/datasets/bha/observations?{q}")).await,
            422,
        )
        .await;
        assert!(body["errors"][0]["field"].is_string(), "{q}: {body}");
    }
    expect(app.get("/v1/no/such/route").await, 404).await;
    let put = app
        .client
        .put(app.url("/v1/datasets"))
        .send()
        .await
        .unwrap();
    assert_eq!(put.status(), 405);
    assert_eq!(put.headers()["content-type"], "application/problem+json");
    app.stop().await;
}
