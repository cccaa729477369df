//! The queue: deterministic steps, cancel mid-fit, a failed fit, shutdown handing jobs back.

use std::time::Duration;

use mtgp_core::jobs::Outcome;
use serde_json::{Value, json};

use crate::helpers::*;

/// A fit long enough to interrupt: many restarts and iterations.
fn long_config(dataset: &str) -> Value {
    json!({"dataset": dataset, "inputs": ["p1"], "outputs": ["c4"], "restarts": 200, "max_iterations": 500})
}

async fn wait_training(app: &TestApp, id: &str) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
    loop {
        let m = app.get_json(&format!("/v1/models/{id}"), 200).await;
        if m["status"] == "training" && m["progress"]["iteration"].is_number() {
            assert!(m["progress"]["restarts"].as_u64().unwrap() >= 1);
            return;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "never saw progress: {m}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn run_one_trains_queued_models_one_step_at_a_time() {
    let app = spawn_app(0).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let id = app
        .post_json("/v1/models", &quick_config("bha", &["c4"]), 202)
        .await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    expect(
        app.post(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "0g", "inputs": [[0.1]]}),
        )
        .await,
        409,
    )
    .await;
    assert_eq!(
        app.run_one().await,
        Outcome::Succeeded {
            model_id: id.clone(),
            output: "c4".into(),
            ready: true
        }
    );
    assert_eq!(app.run_one().await, Outcome::Idle);
    assert_eq!(
        app.get_json(&format!("/v1/models/{id}"), 200).await["status"],
        "ready"
    );
    // Cancelling a ready model is a conflict; deleting it works and evicts it.
    expect(
        app.post(&format!("/v1/models/{id}/cancel"), &json!({}))
            .await,
        409,
    )
    .await;
    let del = app
        .client
        .delete(app.url(&format!("/v1/models/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(del.status(), 204);
    expect(app.get(&format!("/v1/models/{id}")).await, 404).await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_fit_records_its_error_on_the_model() {
    let app = spawn_app(0).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    // A finite signal variance that overflows once scaled to the normalized outputs (c4 varies
    // by millimetres): no jitter can factor that covariance, which only the fit finds out.
    let mut cfg = quick_config("bha", &["c4"]);
    cfg["optimize"] = json!(false);
    cfg["hyperparameters"] =
        json!({"c4": {"signal_variance": 1e306, "lengthscales": [0.4], "noise_variance": 1e-7}});
    let id = app.post_json("/v1/models", &cfg, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    assert!(matches!(app.run_one().await, Outcome::Failed { .. }));
    let m = app.get_json(&format!("/v1/models/{id}"), 200).await;
    assert_eq!(m["status"], "failed");
    assert!(
        m["error"].as_str().unwrap().starts_with("output c4: "),
        "{m}"
    );
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_stops_a_running_fit() {
    let app = spawn_app(1).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let id = app.post_json("/v1/models", &long_config("bha"), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_training(&app, &id).await;
    // Deleting a training model, or its dataset, is a conflict.
    let del = app
        .client
        .delete(app.url(&format!("/v1/models/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(del.status(), 409);
    let del = app
        .client
        .delete(app.url("/v1/datasets/bha"))
        .send()
        .await
        .unwrap();
    assert_eq!(del.status(), 409);
    let cancelled = app
        .post_json(&format!("/v1/models/{id}/cancel"), &json!({}), 200)
        .await;
    assert_eq!(cancelled["status"], "cancelled");
    let store = open_store(&app.db_url).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
    while store.jobs_of(&id).await.unwrap()[0].state.as_str() != "cancelled" {
        assert!(
            tokio::time::Instant::now() < deadline,
            "the fit did not stop"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(
        app.get_json(&format!("/v1/models/{id}"), 200).await["status"],
        "cancelled"
    );
    assert!(store.model_outputs(&id).await.unwrap().is_empty());
    // Cancel is idempotent.
    app.post_json(&format!("/v1/models/{id}/cancel"), &json!({}), 200)
        .await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_hands_a_running_job_back_to_the_queue() {
    let (_dir, url) = temp_db();
    let app = spawn_with(test_config(&url, 1)).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let id = app.post_json("/v1/models", &long_config("bha"), 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_training(&app, &id).await;
    app.stop().await;
    let store = open_store(&url).await;
    let jobs = store.jobs_of(&id).await.unwrap();
    assert_eq!((jobs[0].state.as_str(), jobs[0].attempts), ("queued", 0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn adapt_none_conditions_a_known_task_and_all_queues_a_retrain() {
    let app = spawn_app(0).await;
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    dataset_from_csv(&app, "bha", &train_csv).await;
    let id = app
        .post_json("/v1/models", &quick_config("bha", &["c4"]), 202)
        .await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    app.run_one().await;

    // Two more rows of a known load, no optimization: a ready child with the parent's
    // hyperparameters and two more rows.
    let rows_0g = split_task(simulated_csv("small"), "0g").1;
    let two: Vec<Value> = [3, 7]
        .iter()
        .map(|&i| values_row(&rows_0g[i], &COLUMNS))
        .collect();
    let child = app
        .post_json(
            &format!("/v1/models/{id}/adapt"),
            &json!({"task": "0g", "observations": two, "optimize": "none"}),
            201,
        )
        .await;
    let parent = app.get_json(&format!("/v1/models/{id}"), 200).await;
    let (p, c) = (
        &parent["training"]["outputs"]["c4"],
        &child["training"]["outputs"]["c4"],
    );
    assert_eq!(c["n"].as_u64(), Some(p["n"].as_u64().unwrap() + 2));
    assert_eq!(c["hyperparameters"], p["hyperparameters"]);
    assert_eq!(
        app.get_json("/v1/datasets/bha", 200).await["observation_count"],
        257
    );

    // A new load with a full retrain: 202, queued, then ready after one worker step.
    let three: Vec<Value> = [0, 25, 50]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let retrain = app
        .post_json(
            &format!("/v1/models/{id}/adapt"),
            &json!({"task": "430g", "observations": three, "optimize": "all"}),
            202,
        )
        .await;
    assert_eq!(
        (retrain["status"].as_str(), retrain["parent"].as_str()),
        (Some("queued"), Some(id.as_str()))
    );
    let rid = retrain["id"].as_str().unwrap().to_owned();
    assert!(matches!(
        app.run_one().await,
        Outcome::Succeeded { ready: true, .. }
    ));
    let done = app.get_json(&format!("/v1/models/{rid}"), 200).await;
    assert_eq!(done["training"]["outputs"]["c4"]["n"], 258);
    assert_eq!(
        done["training"]["outputs"]["c4"]["hyperparameters"]["task_features"]
            .as_object()
            .unwrap()
            .len(),
        6
    );
    app.stop().await;
}
