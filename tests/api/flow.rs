//! The whole flow: dataset → the simulator's CSV → train → poll → predict → inspect tasks → adapt a
//! new load with 3 rows → predict it → evaluate.

use std::time::Duration;

use mtgp_gp::{FittedModel, PredictOptions};
use serde_json::{Value, json};

use crate::helpers::*;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn rmse(mean: &[f64], y: &[f64]) -> f64 {
    (mean
        .iter()
        .zip(y)
        .map(|(m, y)| (m - y).powi(2))
        .sum::<f64>()
        / y.len() as f64)
        .sqrt()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn whole_flow_from_simulator_csv_to_an_adapted_new_load() {
    let app = spawn_app(1).await;
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    assert_eq!(
        dataset_from_csv(&app, "bha-small", &train_csv).await,
        json!({"inserted": 255})
    );
    let d = app.get_json("/v1/datasets/bha-small", 200).await;
    assert_eq!(
        (d["task_count"].as_i64(), d["observation_count"].as_i64()),
        (Some(5), Some(255))
    );

    // Train and poll.
    let queued = app
        .post_json("/v1/models", &quick_config("bha-small", &["c4"]), 202)
        .await;
    assert_eq!(queued["status"], "queued");
    let id = queued["id"].as_str().unwrap().to_owned();
    let model = app.wait_model(&id, Duration::from_secs(120)).await;
    assert_eq!(model["status"], "ready", "{model}");
    let report = &model["training"]["outputs"]["c4"];
    assert_eq!(report["n"], 255);
    assert_eq!(
        report["hyperparameters"]["task_features"]
            .as_object()
            .unwrap()
            .len(),
        5
    );
    assert!(
        report["log_marginal_likelihood"]
            .as_f64()
            .unwrap()
            .is_finite()
    );

    // Predict a known load at its own training inputs: close to the data (noise SD 0.5 mm) and
    // equal to the math crate's posterior of the stored model.
    let rows_600: Vec<Vec<f64>> = split_task(simulated_csv("small"), "600g").1;
    let inputs: Vec<Vec<f64>> = rows_600.iter().map(|r| vec![r[0]]).collect();
    let y: Vec<f64> = rows_600.iter().map(|r| r[9]).collect();
    let p = app
        .post_json(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "600g", "inputs": inputs}),
            200,
        )
        .await;
    let mean = floats(&p["outputs"]["c4"]["mean"]);
    assert!(rmse(&mean, &y) < 2e-3, "rmse {}", rmse(&mean, &y));

    let store = open_store(&app.db_url).await;
    let stored = store.model_outputs(&id).await.unwrap();
    let fitted: FittedModel = serde_json::from_str(&stored[0].fitted).unwrap();
    let direct = fitted.posterior().unwrap();
    let flat: Vec<f64> = inputs.iter().flatten().copied().collect();
    let t = direct.task("600g").unwrap();
    let expected = direct.predict(t, &flat, PredictOptions::default()).unwrap();
    let variance = floats(&p["outputs"]["c4"]["variance"]);
    for i in 0..mean.len() {
        assert!((mean[i] - expected.mean[i]).abs() <= 1e-12 * expected.mean[i].abs().max(1.0));
        assert!(
            (variance[i] - expected.latent_variance[i]).abs()
                <= 1e-12 * expected.latent_variance[i].max(1e-300)
        );
    }

    // Inspect tasks: 51 rows each, a symmetric similarity with unit diagonal (k_t(p,p) = 1).
    let tasks = app.get_json(&format!("/v1/models/{id}/tasks"), 200).await;
    let c4 = &tasks["outputs"]["c4"];
    assert!(
        c4["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .all(|t| t["rows"] == 51 && t["features"].as_array().unwrap().len() == 2)
    );
    let k: Vec<Vec<f64>> = c4["similarity"]
        .as_array()
        .unwrap()
        .iter()
        .map(floats)
        .collect();
    for (a, row) in k.iter().enumerate() {
        assert!((row[a] - 1.0).abs() < 1e-12);
        for (b, v) in row.iter().enumerate() {
            assert!((v - k[b][a]).abs() < 1e-12);
        }
    }

    // The parent does not know the new load.
    let one = json!({"task": "430g", "inputs": [[0.3]]});
    expect(
        app.post(&format!("/v1/models/{id}/predict"), &one).await,
        422,
    )
    .await;

    // Adapt with 3 rows of the new load: a ready child; the rows join the dataset.
    let three: Vec<Value> = [0, 25, 50]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let adapt = json!({"task": "430g", "attributes": {"load_g": 430}, "observations": three});
    let child = app
        .post_json(&format!("/v1/models/{id}/adapt"), &adapt, 201)
        .await;
    assert_eq!(
        (child["status"].as_str(), child["parent"].as_str()),
        (Some("ready"), Some(id.as_str()))
    );
    assert_eq!(child["training"]["outputs"]["c4"]["n"], 258);
    let child_id = child["id"].as_str().unwrap().to_owned();
    let tasks = app.get_json("/v1/datasets/bha-small/tasks", 200).await;
    let new_task = tasks["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "430g")
        .unwrap()
        .clone();
    assert_eq!(
        (
            new_task["observation_count"].as_i64(),
            new_task["attributes"]["load_g"].as_i64()
        ),
        (Some(3), Some(430))
    );

    // Predict the new load from the child, and evaluate on its held-out rows: the service's metrics
    // equal the ones computed here from its predictions.
    let held_out: Vec<&Vec<f64>> = held
        .iter()
        .enumerate()
        .filter(|(i, _)| i % 5 == 1)
        .map(|(_, r)| r)
        .collect();
    let inputs: Vec<Vec<f64>> = held_out.iter().map(|r| vec![r[0]]).collect();
    let y: Vec<f64> = held_out.iter().map(|r| r[9]).collect();
    let body = json!({"task": "430g", "inputs": inputs, "include_noise": true});
    let p = app
        .post_json(&format!("/v1/models/{child_id}/predict"), &body, 200)
        .await;
    let (mean, var) = (
        floats(&p["outputs"]["c4"]["mean"]),
        floats(&p["outputs"]["c4"]["variance"]),
    );
    assert!(rmse(&mean, &y) < 5e-3, "adapted rmse {}", rmse(&mean, &y));
    let nll = mean
        .iter()
        .zip(&var)
        .zip(&y)
        .map(|((m, v), y)| {
            0.5 * (2.0 * std::f64::consts::PI * v).ln() + (y - m).powi(2) / (2.0 * v)
        })
        .sum::<f64>()
        / y.len() as f64;
    let rows: Vec<Value> = held_out
        .iter()
        .map(|r| values_row(r, &["p1", "c4"]))
        .collect();
    let eval = app
        .post_json(
            &format!("/v1/models/{child_id}/evaluate"),
            &json!({"task": "430g", "observations": rows}),
            200,
        )
        .await;
    let m = &eval["outputs"]["c4"];
    assert_eq!(m["n"].as_u64(), Some(y.len() as u64));
    assert!((m["rmse"].as_f64().unwrap() - rmse(&mean, &y)).abs() < 1e-12);
    assert!((m["nll"].as_f64().unwrap() - nll).abs() < 1e-9 * nll.abs().max(1.0));

    // Whole rows of the dataset, as adapt takes them: the columns the model does not use are
    // skipped and the metrics are the same; a key that is no column of the dataset is refused.
    let whole: Vec<Value> = held_out.iter().map(|r| values_row(r, &COLUMNS)).collect();
    let eval_whole = app
        .post_json(
            &format!("/v1/models/{child_id}/evaluate"),
            &json!({"task": "430g", "observations": whole}),
            200,
        )
        .await;
    assert_eq!(eval_whole["outputs"], eval["outputs"]);
    let mut stray = whole.clone();
    stray[1]["values"]["p9"] = json!(0.5);
    let refused = app
        .post_json(
            &format!("/v1/models/{child_id}/evaluate"),
            &json!({"task": "430g", "observations": stray}),
            422,
        )
        .await;
    let errors = refused["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 1, "{refused}");
    assert_eq!(errors[0]["field"], "observations[1].values.p9");
    assert_eq!(
        errors[0]["message"],
        "not a column of dataset \"bha-small\""
    );

    // The Open Inference Protocol view gives the same numbers.
    let x: Vec<f64> = inputs.iter().flatten().copied().collect();
    let infer = json!({"id": "r1", "parameters": {"task": "430g"},
                       "inputs": [{"name": "x", "datatype": "FP64", "shape": [x.len(), 1], "data": x}]});
    let oip = app
        .post_json(&format!("/v2/models/{child_id}/infer"), &infer, 200)
        .await;
    assert_eq!(oip["id"], "r1");
    let tensor = |name: &str| {
        floats(
            &oip["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|o| o["name"] == name)
                .unwrap()["data"],
        )
    };
    assert_eq!(tensor("mean"), mean);
    assert_eq!(tensor("predictive_variance"), var);
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_survives_a_restart_and_multi_output_predicts_every_output() {
    let (dir, url) = temp_db();
    let app = spawn_with(test_config(&url, 2)).await;
    dataset_from_csv(&app, "bha", simulated_csv("small")).await;
    let m = app
        .post_json("/v1/models", &quick_config("bha", &["c1", "c4"]), 202)
        .await;
    let id = m["id"].as_str().unwrap().to_owned();
    let ready = app.wait_model(&id, Duration::from_secs(120)).await;
    assert_eq!(ready["status"], "ready", "{ready}");
    let body = json!({"task": "300g", "inputs": [[0.0], [0.75], [1.5]], "full_covariance": true});
    let before = app
        .post_json(&format!("/v1/models/{id}/predict"), &body, 200)
        .await;
    let outputs = before["outputs"].as_object().unwrap();
    assert_eq!(outputs.keys().collect::<Vec<_>>(), ["c1", "c4"]);
    // The covariance's diagonal is the variance.
    let c4 = &outputs["c4"];
    for i in 0..3 {
        let (cov, var) = (
            c4["covariance"][i][i].as_f64().unwrap(),
            c4["variance"][i].as_f64().unwrap(),
        );
        assert!((cov - var).abs() <= 1e-9 * var, "{cov} vs {var}");
    }
    app.stop().await;

    // Same database, new process state: the factor is rebuilt from the stored model.
    let app = spawn_with(test_config(&url, 1)).await;
    assert_eq!(
        app.get_json("/v1/datasets/bha", 200).await["observation_count"],
        306
    );
    let after = app
        .post_json(&format!("/v1/models/{id}/predict"), &body, 200)
        .await;
    assert_eq!(before, after);
    let meta = app.get_json(&format!("/v2/models/{id}"), 200).await;
    assert_eq!(meta["outputs"][0]["shape"], json!([-1, 2]));
    app.stop().await;
    drop(dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_descriptors_model_predicts_a_load_it_has_no_rows_of() {
    let app = spawn_app(1).await;
    app.post_json(
        "/v1/datasets",
        &json!({"name": "bha", "columns": COLUMNS}),
        201,
    )
    .await;
    for load in [0, 78, 200, 300, 430, 600] {
        let task = json!({"name": format!("{load}g"), "attributes": {"load_g": load}});
        app.post_json("/v1/datasets/bha/tasks", &task, 201).await;
    }
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    expect(
        app.post_csv("/v1/datasets/bha/observations", train_csv)
            .await,
        201,
    )
    .await;
    let mut cfg = quick_config("bha", &["c4"]);
    cfg["task_similarity"] = json!({"type": "descriptors", "attributes": ["load_g"]});
    let id = app.post_json("/v1/models", &cfg, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    assert_eq!(
        app.wait_model(&id, Duration::from_secs(120)).await["status"],
        "ready"
    );

    let inputs: Vec<Vec<f64>> = held.iter().step_by(10).map(|r| vec![r[0]]).collect();
    let p = app
        .post_json(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "430g", "inputs": inputs}),
            200,
        )
        .await;
    let store = open_store(&app.db_url).await;
    let fitted: FittedModel =
        serde_json::from_str(&store.model_outputs(&id).await.unwrap()[0].fitted).unwrap();
    assert!(fitted.data().task_index("430g").is_none());
    let flat: Vec<f64> = inputs.iter().flatten().copied().collect();
    let expected = fitted
        .posterior()
        .unwrap()
        .predict_attributes(&[430.0], &flat, PredictOptions::default())
        .unwrap();
    assert_eq!(floats(&p["outputs"]["c4"]["mean"]), expected.mean);
    // A task with no attributes to go on is still unknown.
    expect(
        app.post(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "999g", "inputs": [[0.1]]}),
        )
        .await,
        422,
    )
    .await;
    app.stop().await;
}
