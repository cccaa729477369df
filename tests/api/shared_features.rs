//! Task features shared by every output (`task_similarity.shared`) over HTTP: one job trains all
//! outputs together, every output reports the same features and `tasks` shows the one shared
//! embedding; an adaptation fits the new load's features once for all outputs; a shared model of
//! one output is the ordinary one fitted jointly; and the flag is refused where it cannot apply.

use std::time::Duration;

use serde_json::{Value, json};

use crate::helpers::*;

fn features(tasks: &Value, output: &str) -> Vec<Value> {
    tasks["outputs"][output]["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["features"].clone())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shared_features_train_together_show_once_and_adapt_once() {
    let app = spawn_app(1).await;
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    dataset_from_csv(&app, "bha-small", &train_csv).await;
    let config = |shared: bool| {
        json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4", "c5"],
               "task_similarity": {"type": "features", "dim": 2, "shared": shared},
               "restarts": 2, "max_iterations": 40, "seed": 7})
    };
    let shared = queue_model(&app, &config(true)).await;
    let own = queue_model(&app, &config(false)).await;

    // One job for both outputs; the progress lists each.
    let store = open_store(&app.db_url).await;
    let jobs = store.jobs_of(&shared).await.unwrap();
    assert_eq!(jobs.len(), 1);
    assert_eq!(jobs[0].output, "c4,c5");
    assert_eq!(store.jobs_of(&own).await.unwrap().len(), 2);
    store.close().await;
    let queued = app.get_json(&format!("/v1/models/{shared}"), 200).await;
    if let Some(progress) = queued.get("progress").filter(|p| !p.is_null()) {
        assert_eq!(progress["outputs_total"], 2, "{progress}");
    }

    for id in [&shared, &own] {
        let m = app.wait_model(id, Duration::from_secs(180)).await;
        assert_eq!(m["status"], "ready", "{m}");
        assert!(m["training"]["outputs"]["c4"].is_object(), "{m}");
        assert!(m["training"]["outputs"]["c5"].is_object(), "{m}");
        let flag = m["config"]["task_similarity"]["shared"].as_bool();
        assert_eq!(flag.unwrap_or(false), id == &shared, "{m}");
    }

    let tasks = app
        .get_json(&format!("/v1/models/{shared}/tasks"), 200)
        .await;
    assert_eq!(features(&tasks, "c4"), features(&tasks, "c5"));
    let embedding = &tasks["shared"];
    assert_eq!(
        embedding["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["features"].clone())
            .collect::<Vec<_>>(),
        features(&tasks, "c4")
    );
    assert_eq!(
        embedding["similarity"],
        tasks["outputs"]["c4"]["similarity"]
    );
    // The dashboard's plots say so.
    for (plot, what) in [
        ("features", "task features"),
        ("similarity", "task similarity"),
    ] {
        for (id, title) in [
            (&shared, format!("{what} shared by all outputs")),
            (&own, format!("{what} for c5")),
        ] {
            let svg = app
                .get(&format!("/v1/models/{id}/plots/{plot}.svg?output=c5"))
                .await
                .text()
                .await
                .unwrap();
            assert!(svg.contains(&title), "{plot} of {id}: no {title:?}");
        }
    }
    let separate = app.get_json(&format!("/v1/models/{own}/tasks"), 200).await;
    assert!(separate.get("shared").is_none(), "{separate}");
    assert_ne!(features(&separate, "c4"), features(&separate, "c5"));

    // Both outputs predict.
    let predicted = app
        .post_json(
            &format!("/v1/models/{shared}/predict"),
            &json!({"task": "600g", "inputs": [[0.4], [1.1]]}),
            200,
        )
        .await;
    assert_eq!(
        predicted["outputs"].as_object().unwrap().len(),
        2,
        "{predicted}"
    );

    // A new load: its features are fitted once, and every output's child holds them.
    let rows: Vec<Value> = [0, 15, 30, 45]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let adapt = json!({"task": "430g", "attributes": {"load_g": 430}, "observations": rows});
    let child = app
        .post_json(&format!("/v1/models/{shared}/adapt"), &adapt, 201)
        .await;
    let child_id = child["id"].as_str().unwrap();
    let child_tasks = app
        .get_json(&format!("/v1/models/{child_id}/tasks"), 200)
        .await;
    let (c4, c5) = (features(&child_tasks, "c4"), features(&child_tasks, "c5"));
    assert_eq!(c4, c5);
    assert_eq!(c4.len(), features(&tasks, "c4").len() + 1);
    assert!(child_tasks["shared"].is_object(), "{child_tasks}");
    // A retrain of the child with another load's rows shares its features as its parent does.
    let more: Vec<Value> = [5, 25]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let retrain = json!({"task": "430g", "observations": more, "optimize": "all"});
    let queued = app
        .post_json(&format!("/v1/models/{child_id}/adapt"), &retrain, 202)
        .await;
    let store = open_store(&app.db_url).await;
    let retrain_jobs = store.jobs_of(queued["id"].as_str().unwrap()).await.unwrap();
    store.close().await;
    assert_eq!(retrain_jobs.len(), 1);
    assert_eq!(retrain_jobs[0].output, "c4,c5");
    // Adapted per output, the separate model's children differ.
    let own_child = app
        .post_json(&format!("/v1/models/{own}/adapt"), &adapt, 201)
        .await;
    let own_child_tasks = app
        .get_json(
            &format!("/v1/models/{}/tasks", own_child["id"].as_str().unwrap()),
            200,
        )
        .await;
    assert_ne!(
        features(&own_child_tasks, "c4").last(),
        features(&own_child_tasks, "c5").last()
    );
}

#[tokio::test]
async fn shared_features_need_a_multitask_model() {
    let app = spawn_app(0).await;
    dataset_from_csv(&app, "bha-small", simulated_csv("small")).await;
    for kind in ["pooled", "independent"] {
        let body = json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4"], "kind": kind,
                          "task_similarity": {"type": "features", "shared": true}});
        let problem = app.post_json("/v1/models", &body, 422).await;
        let fields: Vec<&str> = problem["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["field"].as_str().unwrap())
            .collect();
        assert!(fields.contains(&"task_similarity.shared"), "{problem}");
    }
    let wrong_type = json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4"],
                            "task_similarity": {"type": "features", "shared": "yes"}});
    let problem = app.post("/v1/models", &wrong_type).await;
    assert!(problem.status().is_client_error());
}

/// The fields of a 422's problems.
fn problem_fields(problem: &Value) -> Vec<String> {
    problem["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap().to_owned())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shared_adapt_takes_rows_that_carry_only_some_outputs() {
    let app = spawn_app(1).await;
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    dataset_from_csv(&app, "bha-small", &train_csv).await;
    let config = json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4", "c5"],
        "task_similarity": {"type": "features", "dim": 2, "shared": true},
        "restarts": 1, "max_iterations": 25, "seed": 3});
    let id = queue_model(&app, &config).await;
    let m = app.wait_model(&id, Duration::from_secs(180)).await;
    assert_eq!(m["status"], "ready", "{m}");
    let adapt_path = format!("/v1/models/{id}/adapt");

    // Rows of one output, of the other, of both, and one with an explicit null.
    let picked = [
        (0, &["p1", "c4"][..]),
        (15, &["p1", "c5"]),
        (30, &["p1", "c4", "c5"]),
    ];
    let mut rows: Vec<Value> = picked
        .iter()
        .map(|(i, cols)| values_row(&held[*i], cols))
        .collect();
    let mut with_null = values_row(&held[45], &["p1", "c4"]);
    with_null["values"]["c5"] = Value::Null;
    rows.push(with_null);
    let body = json!({"task": "430g", "observations": rows});
    let child = app.post_json(&adapt_path, &body, 201).await;
    let child_id = child["id"].as_str().unwrap();

    // The new load's features are those of the math crate's joint adaptation, each output with
    // the rows that carry it.
    let column = |name: &str| COLUMNS.iter().position(|c| *c == name).unwrap();
    let task_rows = |output: &str, rows: &[usize]| mtgp_gp::NewTask {
        name: "430g".into(),
        attributes: vec![],
        inputs: rows.iter().map(|&i| held[i][column("p1")]).collect(),
        outputs: rows.iter().map(|&i| held[i][column(output)]).collect(),
    };
    let store = open_store(&app.db_url).await;
    let stored = store.model_outputs(&id).await.unwrap();
    store.close().await;
    let posterior = |output: &str| {
        let o = stored.iter().find(|o| o.output == output).unwrap();
        let fitted: mtgp_gp::FittedModel = serde_json::from_str(&o.fitted).unwrap();
        fitted.posterior().unwrap()
    };
    let (p4, p5) = (posterior("c4"), posterior("c5"));
    let expected = mtgp_gp::Posterior::adapt_shared(
        vec![
            (&p4, task_rows("c4", &[0, 30, 45])),
            (&p5, task_rows("c5", &[15, 30])),
        ],
        mtgp_gp::AdaptOptions::default(),
    )
    .unwrap();
    let expected_features = expected[0].model.task_features().unwrap();
    let child_tasks = app
        .get_json(&format!("/v1/models/{child_id}/tasks"), 200)
        .await;
    let got = features(&child_tasks, "c4");
    assert_eq!(got, features(&child_tasks, "c5"));
    let got_new: Vec<f64> = got
        .last()
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let want_new = expected_features.last().unwrap();
    for (g, w) in got_new.iter().zip(want_new) {
        assert!(
            (g - w).abs() <= 1e-9 * w.abs().max(1.0),
            "{got_new:?} vs {want_new:?}"
        );
    }
    // Both outputs predict the new load.
    let predicted = app
        .post_json(
            &format!("/v1/models/{child_id}/predict"),
            &json!({"task": "430g", "inputs": [[0.4]]}),
            200,
        )
        .await;
    assert_eq!(
        predicted["outputs"].as_object().unwrap().len(),
        2,
        "{predicted}"
    );

    // The dataset holds the rows as sent: a column a row left out is not in its values.
    let page = app
        .get_json("/v1/datasets/bha-small/observations?task=430g", 200)
        .await;
    let stored_rows = page["observations"].as_array().unwrap();
    assert_eq!(stored_rows.len(), 4, "{page}");
    let keys = |k: usize| -> Vec<String> {
        stored_rows[k]["values"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    assert_eq!(keys(0), ["c4", "p1"]);
    assert_eq!(keys(1), ["c5", "p1"]);
    assert_eq!(keys(2), ["c4", "c5", "p1"]);
    assert_eq!(keys(3), ["c4", "p1"]);

    // A model of an output that the new load's rows do not carry cannot include that load.
    let c6 = json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c6"]});
    let refused = expect(app.post("/v1/models", &c6).await, 422).await;
    assert_eq!(problem_fields(&refused), ["tasks"], "{refused}");

    // Bad rows: none of the outputs, an input left out, an output that no row carries.
    for (rows, field) in [
        (
            vec![values_row(&held[1], &["p1", "c6"])],
            "observations[0].values",
        ),
        (
            vec![values_row(&held[1], &["c4", "c5"])],
            "observations[0].values.p1",
        ),
        (vec![values_row(&held[1], &["p1", "c4"])], "observations"),
    ] {
        let body = json!({"task": "431g", "observations": rows});
        let refused = expect(app.post(&adapt_path, &body).await, 422).await;
        assert_eq!(problem_fields(&refused), [field], "{refused}");
    }
}
