//! The HTTP stack alone, as the load test's baseline (`scripts/loadtest.sh`): an axum server whose
//! `POST /v1/models/{id}/predict` parses mtgp's request and answers a fixed prediction of the
//! same shape, with no model, middleware or database behind it.
//!
//! `cargo run --release --example bare_predict -- 127.0.0.1:18081`

use std::collections::BTreeMap;

use axum::extract::Path;
use axum::routing::post;
use axum::{Json, Router};
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
struct PredictRequest {
    task: String,
    inputs: Vec<Vec<f64>>,
}

#[derive(Serialize)]
struct OutputPrediction {
    mean: Vec<f64>,
    variance: Vec<f64>,
}

#[derive(Serialize)]
struct PredictResponse {
    task: String,
    outputs: BTreeMap<&'static str, OutputPrediction>,
}

async fn predict(
    Path(_id): Path<String>,
    Json(req): Json<PredictRequest>,
) -> Json<PredictResponse> {
    let n = req.inputs.len();
    let mut outputs = BTreeMap::new();
    outputs.insert(
        "c4",
        OutputPrediction {
            mean: vec![0.161; n],
            variance: vec![1.2e-7; n],
        },
    );
    Json(PredictResponse {
        task: req.task,
        outputs,
    })
}

#[tokio::main]
async fn main() -> std::io::Result<()> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:18081".into());
    let app = Router::new().route("/v1/models/{id}/predict", post(predict));
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    axum::serve(listener, app).await
}
