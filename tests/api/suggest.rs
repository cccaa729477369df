//! `POST /v1/models/{id}/suggest` over HTTP: the picks of a known task equal the math crate's on
//! the stored model; a grid over bounds; a new task's rows given inline suggest what the adapted
//! child suggests, and nothing is stored; the band plot marks them on the new task; every bad
//! field is a 422 naming it.

use std::time::Duration;

use mtgp_gp::{Criterion, FittedModel, Parallelism, SuggestTask, suggest};
use serde_json::{Value, json};

use super::helpers::{
    COLUMNS, dataset_from_csv, expect, open_store, simulated_csv, spawn_app, split_task, values_row,
};

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Candidates for one input on [0, 1.5], not evenly spaced.
fn candidates() -> Vec<Vec<f64>> {
    (0..40)
        .map(|i| vec![0.75 + 0.74 * (i as f64 * 0.91).sin()])
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn suggestions_match_the_math_crate_adapt_inline_and_refuse_bad_fields() {
    let app = spawn_app(1).await;
    let (train_csv, held) = split_task(simulated_csv("small"), "430g");
    dataset_from_csv(&app, "bha-small", &train_csv).await;
    let config = json!({"dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4", "c5"],
        "restarts": 1, "max_iterations": 25, "seed": 7});
    let id = app.post_json("/v1/models", &config, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let model = app.wait_model(&id, Duration::from_secs(120)).await;
    assert_eq!(model["status"], "ready", "{model}");
    let path = format!("/v1/models/{id}/suggest");

    // A known task: the answer is the math crate's suggestion on the stored outputs.
    let cands = candidates();
    let body = json!({"task": "600g", "count": 4, "candidates": cands});
    let answer = app.post_json(&path, &body, 200).await;
    assert_eq!(answer["inputs"], json!(["p1"]));
    assert_eq!(answer["candidates"], 40);
    assert_eq!(answer["criterion"], "integrated_variance");
    let store = open_store(&app.db_url).await;
    let stored = store.model_outputs(&id).await.unwrap();
    let flat: Vec<f64> = cands.iter().flatten().copied().collect();
    let outputs: Vec<_> = stored
        .iter()
        .map(|o| {
            let fitted: FittedModel = serde_json::from_str(&o.fitted).unwrap();
            let post = fitted.posterior().unwrap();
            let t = post.task("600g").unwrap();
            post.candidate_posterior(SuggestTask::Known(t), &flat, Parallelism::SEQUENTIAL)
                .unwrap()
        })
        .collect();
    let expected = suggest(
        outputs,
        4,
        Criterion::IntegratedVariance,
        Parallelism::SEQUENTIAL,
    )
    .unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    assert!(close(
        answer["before"]["criterion"].as_f64().unwrap(),
        expected.before.criterion
    ));
    let suggestions = answer["suggestions"].as_array().unwrap();
    assert_eq!(suggestions.len(), 4);
    let mut last = expected.before.criterion;
    for (s, pick) in suggestions.iter().zip(&expected.picks) {
        assert_eq!(s["candidate"], pick.candidate, "{answer}");
        assert_eq!(floats(&s["inputs"]), cands[pick.candidate]);
        let c = s["criterion"].as_f64().unwrap();
        assert!(close(c, pick.after.criterion));
        assert!(c < last, "each measurement lowers the integrated variance");
        last = c;
        let c4 = &s["outputs"]["c4"];
        assert!(close(
            c4["mean_variance"].as_f64().unwrap(),
            pick.after.mean_variance[0]
        ));
        assert!(c4["max_variance"].as_f64().unwrap() >= c4["mean_variance"].as_f64().unwrap());
    }

    // One output, the largest variance, a grid over bounds.
    let grid = json!({"task": "0g", "count": 3, "bounds": {"p1": [0.0, 1.5]}, "grid": 16,
        "outputs": ["c5"], "criterion": "max_variance"});
    let answer = app.post_json(&path, &grid, 200).await;
    assert_eq!(answer["candidates"], 16);
    assert_eq!(
        answer["before"]["outputs"].as_object().unwrap().len(),
        1,
        "{answer}"
    );
    for s in answer["suggestions"].as_array().unwrap() {
        let k = s["candidate"].as_u64().unwrap() as f64;
        assert!((floats(&s["inputs"])[0] - 1.5 * k / 15.0).abs() < 1e-12);
    }

    // A new load's three rows given inline: what the child adapted from them suggests, and the
    // dataset and the models are as they were.
    let three: Vec<Value> = [0, 25, 50]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let before = app.get_json("/v1/datasets/bha-small", 200).await;
    let models_before = app.get_json("/v1/models", 200).await["models"]
        .as_array()
        .unwrap()
        .len();
    let inline = json!({"task": "430g", "count": 5, "candidates": cands,
        "attributes": {"load_g": 430}, "observations": three});
    let answer = app.post_json(&path, &inline, 200).await;
    let after = app.get_json("/v1/datasets/bha-small", 200).await;
    assert_eq!(before["observation_count"], after["observation_count"]);
    assert_eq!(before["task_count"], after["task_count"]);
    let models_after = app.get_json("/v1/models", 200).await["models"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(models_before, models_after);
    let adapt = json!({"task": "430g", "attributes": {"load_g": 430}, "observations": three});
    let child = app
        .post_json(&format!("/v1/models/{id}/adapt"), &adapt, 201)
        .await;
    let child_id = child["id"].as_str().unwrap();
    let known = json!({"task": "430g", "count": 5, "candidates": cands});
    let from_child = app
        .post_json(&format!("/v1/models/{child_id}/suggest"), &known, 200)
        .await;
    assert_eq!(answer["suggestions"], from_child["suggestions"]);
    assert_eq!(answer["before"], from_child["before"]);

    // The dashboard's band plot marks them on the adapted model's new task (only there).
    let svg = |model: &str, query: &str| {
        let url = app.url(&format!("/v1/models/{model}/plots/band.svg?{query}"));
        async move { reqwest::get(url).await.unwrap() }
    };
    let marked = svg(child_id, "output=c4&task=430g&grid=31&suggest=3").await;
    assert_eq!(marked.status(), 200);
    let marked = marked.text().await.unwrap();
    assert!(marked.contains("suggested next, in order"), "{marked}");
    for label in ["1", "2", "3"] {
        let text = has_text_label(&marked, label);
        assert!(text, "no label {label}: {marked}");
    }
    let plain = svg(&id, "output=c4&task=600g&grid=31&suggest=3").await;
    assert!(!plain.text().await.unwrap().contains("suggested next"));
    let bad = svg(child_id, "suggest=21").await;
    assert_eq!(bad.status(), 422);

    // Bad input: a 422 naming the field, nothing else.
    let cases = [
        (
            json!({"task": "600g", "count": 0, "candidates": cands}),
            "count",
        ),
        (
            json!({"task": "600g", "count": 41, "candidates": cands}),
            "count",
        ),
        (
            json!({"task": "600g", "count": 1, "candidates": [[0.1], [0.2, 0.3]]}),
            "candidates[1]",
        ),
        (
            json!({"task": "600g", "count": 1, "candidates": []}),
            "candidates",
        ),
        (json!({"task": "600g", "count": 1}), "candidates"),
        (
            json!({"task": "600g", "count": 1, "candidates": cands, "bounds": {"p1": [0, 1]}}),
            "bounds",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {"p1": [1.5, 0.0]}}),
            "bounds.p1",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {"p1": [0.0]}}),
            "bounds.p1",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {}}),
            "bounds.p1",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {"p1": [0, 1], "p2": [0, 1]}}),
            "bounds.p2",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {"p1": [0, 1]}, "grid": 5000}),
            "grid",
        ),
        (
            json!({"task": "600g", "count": 1, "bounds": {"p1": [0, 1]}, "grid": 0}),
            "grid",
        ),
        (
            json!({"task": "600g", "count": 1, "candidates": cands, "grid": 3}),
            "grid",
        ),
        (
            json!({"task": "600g", "count": 1, "candidates": cands, "outputs": ["c9"]}),
            "outputs[0]",
        ),
        (
            json!({"task": "600g", "count": 1, "candidates": cands, "outputs": []}),
            "outputs",
        ),
        (
            json!({"task": "999g", "count": 1, "candidates": cands}),
            "task",
        ),
        (
            json!({"task": "430g", "count": 1, "candidates": cands,
            "observations": [{"values": {"p1": 0.3}}]}),
            "observations[0].values",
        ),
    ];
    for (body, field) in cases {
        let resp = app.post(&path, &body).await;
        let problem = expect(resp, 422).await;
        assert_eq!(problem["errors"][0]["field"], field, "{body}: {problem}");
    }
    expect(
        app.post(
            "/v1/models/nope/suggest",
            &json!({"task": "600g", "count": 1, "candidates": [[0.1]]}),
        )
        .await,
        404,
    )
    .await;
}

/// Whether the SVG has a `<text …>` element whose content, trimmed, is `label`.
fn has_text_label(svg: &str, label: &str) -> bool {
    svg.split("<text").skip(1).any(|t| {
        t.split_once('>')
            .and_then(|(_, rest)| rest.split_once("</text>"))
            .is_some_and(|(content, _)| content.trim() == label)
    })
}
