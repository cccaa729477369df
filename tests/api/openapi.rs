//! `openapi/openapi.json` is the document the code generates, and the server serves it.
//! Regenerate with `MTGP_WRITE_OPENAPI=1 cargo test --test api openapi`.

use std::path::Path;

use crate::helpers::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_committed_document_is_the_generated_one() {
    let generated = mtgp_http::openapi::document();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi/openapi.json");
    if std::env::var_os("MTGP_WRITE_OPENAPI").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi/openapi.json is out of date: run `MTGP_WRITE_OPENAPI=1 cargo test --test api openapi`"
    );

    let doc: serde_json::Value = serde_json::from_str(&generated).unwrap();
    assert_eq!(doc["openapi"], "3.1.0");
    // Every schema carries an example.
    for (name, schema) in doc["components"]["schemas"].as_object().unwrap() {
        assert!(
            schema.get("example").is_some() || schema.get("examples").is_some(),
            "schema {name} has no example"
        );
    }
    // OpenAPI 3.1 requires a description of every Response Object; client generators refuse a
    // document without them (scripts/client.sh validates the whole document).
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, operation) in item.as_object().unwrap() {
            for (status, response) in operation["responses"].as_object().unwrap() {
                let response = match response["$ref"].as_str() {
                    Some(r) => {
                        let name = r.strip_prefix("#/components/responses/").unwrap();
                        &doc["components"]["responses"][name]
                    }
                    None => response,
                };
                let description = response["description"].as_str().unwrap_or_default();
                assert!(
                    !description.trim().is_empty(),
                    "{method} {path}: response {status} has no description"
                );
            }
        }
    }
    let app = spawn_app(0).await;
    assert_eq!(app.get_json("/openapi.json", 200).await, doc);
    app.stop().await;
}
