//! The dashboard's endpoints over HTTP: the page, the SVG plots (checked against the predict
//! endpoint and the tasks endpoint), their problem+json errors, and the progress events.

use std::time::Duration;

use mtgp_plot::palette::hex;
use mtgp_plot::{AXIS_PADDING, FRAME_COLOUR};
use roxmltree::{Document, Node};
use serde_json::{Value, json};

use crate::helpers::*;

/// Dataset `bha-small` (the small preset, six loads) and a quick ready model on it.
pub async fn ready_model(app: &TestApp) -> String {
    dataset_from_csv(app, "bha-small", simulated_csv("small")).await;
    let queued = app
        .post_json("/v1/models", &quick_config("bha-small", &["c4"]), 202)
        .await;
    let id = queued["id"].as_str().expect("id").to_owned();
    let model = app.wait_model(&id, Duration::from_secs(120)).await;
    assert_eq!(model["status"], "ready", "{model}");
    id
}

async fn get_svg(app: &TestApp, path: &str) -> String {
    let resp = app.get(path).await;
    let status = resp.status().as_u16();
    let content_type = resp.headers()["content-type"].to_str().unwrap().to_owned();
    let body = resp.text().await.unwrap();
    assert_eq!(status, 200, "{path}: {body}");
    assert_eq!(content_type, "image/svg+xml");
    body
}

fn elements<'a, 'i>(doc: &'a Document<'i>, tag: &str) -> Vec<Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == tag)
        .collect()
}

fn num(node: &Node<'_, '_>, name: &str) -> f64 {
    node.attribute(name).expect(name).parse().expect(name)
}

fn texts(doc: &Document<'_>) -> Vec<String> {
    elements(doc, "text")
        .iter()
        .map(|n| n.text().unwrap_or("").trim().to_owned())
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn band_svg_draws_the_predicted_band_and_the_task_rows_in_range() {
    let app = spawn_app(1).await;
    let id = ready_model(&app).await;
    let (from, to, grid) = (0.3, 0.9, 25);
    let svg = get_svg(
        &app,
        &format!(
            "/v1/models/{id}/plots/band.svg?output=c4&task=430g&grid={grid}&from={from}&to={to}"
        ),
    )
    .await;
    let doc = Document::parse(&svg).expect("SVG is XML");
    let root = doc.root_element();
    assert!(root.attribute("class").unwrap().contains("mtgp-band"));
    assert!(texts(&doc).iter().any(|t| t == "c4 over p1 for task 430g"));

    // The band as the predict endpoint gives it on the same grid.
    let xs: Vec<f64> = (0..grid)
        .map(|i| from + (to - from) * i as f64 / (grid - 1) as f64)
        .collect();
    let p = app
        .post_json(
            &format!("/v1/models/{id}/predict"),
            &json!({"task": "430g", "inputs": xs.iter().map(|x| vec![*x]).collect::<Vec<_>>()}),
            200,
        )
        .await;
    let mean = floats(&p["outputs"]["c4"]["mean"]);
    let sd: Vec<f64> = floats(&p["outputs"]["c4"]["variance"])
        .iter()
        .map(|v| v.sqrt())
        .collect();
    // The task's rows with p1 in [from, to]: p1 = 0.03·i for i = 10..=30 in the small preset.
    let rows: Vec<(f64, f64)> = split_task(simulated_csv("small"), "430g")
        .1
        .iter()
        .map(|r| (r[0], r[9]))
        .filter(|(x, _)| (from..=to).contains(x))
        .collect();
    assert_eq!(rows.len(), 21);

    // y spans the band edges and the shown rows, padded on both sides.
    let lo = (0..grid)
        .map(|i| mean[i] - 2.0 * sd[i])
        .chain(rows.iter().map(|r| r.1))
        .fold(f64::INFINITY, f64::min);
    let hi = (0..grid)
        .map(|i| mean[i] + 2.0 * sd[i])
        .chain(rows.iter().map(|r| r.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let (y_lo, y_hi) = (lo - AXIS_PADDING * (hi - lo), hi + AXIS_PADDING * (hi - lo));
    let frame = elements(&doc, "rect")
        .into_iter()
        .find(|r| {
            r.attribute("fill") == Some("none")
                && r.attribute("stroke") == Some(hex(FRAME_COLOUR).as_str())
        })
        .expect("the plotting frame");
    let (fx, fy, fw, fh) = (
        num(&frame, "x"),
        num(&frame, "y"),
        num(&frame, "width"),
        num(&frame, "height"),
    );
    let px = |x: f64| fx + (x - from) / (to - from) * fw;
    let py = |y: f64| fy + fh - (y - y_lo) / (y_hi - y_lo) * fh;

    let polygons = elements(&doc, "polygon");
    assert_eq!(polygons.len(), 1, "one band for one task");
    let vertices: Vec<(f64, f64)> = polygons[0]
        .attribute("points")
        .unwrap()
        .split_whitespace()
        .map(|pair| {
            let (x, y) = pair.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    assert_eq!(vertices.len(), 2 * grid);
    for i in 0..grid {
        let (x, upper, lower) = (
            px(xs[i]),
            py(mean[i] + 2.0 * sd[i]),
            py(mean[i] - 2.0 * sd[i]),
        );
        for edge in [upper, lower] {
            assert!(
                vertices
                    .iter()
                    .any(|&(vx, vy)| (vx - x).abs() <= 1.0 && (vy - edge).abs() <= 1.0),
                "no band vertex near ({x}, {edge}) for p1 = {}",
                xs[i]
            );
        }
    }
    // One marker per shown row inside the frame (the legend's sample lies right of it).
    let markers: Vec<(f64, f64)> = elements(&doc, "circle")
        .iter()
        .filter(|c| num(c, "cx") <= fx + fw)
        .map(|c| (num(c, "cx"), num(c, "cy")))
        .collect();
    assert_eq!(markers.len(), rows.len());
    for &(x, y) in &rows {
        assert!(
            markers
                .iter()
                .any(|&(mx, my)| (mx - px(x)).abs() <= 1.0 && (my - py(y)).abs() <= 1.0),
            "row ({x}, {y}) not drawn"
        );
    }
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn features_and_similarity_svgs_show_the_tasks_endpoint_numbers() {
    let app = spawn_app(1).await;
    let id = ready_model(&app).await;
    let tasks = app.get_json(&format!("/v1/models/{id}/tasks"), 200).await;
    let c4 = &tasks["outputs"]["c4"];
    let names: Vec<String> = c4["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(names.len(), 6);

    let features = get_svg(&app, &format!("/v1/models/{id}/plots/features.svg")).await;
    let doc = Document::parse(&features).unwrap();
    assert!(
        doc.root_element()
            .attribute("class")
            .unwrap()
            .contains("mtgp-features")
    );
    let shown = texts(&doc);
    assert!(names.iter().all(|n| shown.contains(n)), "{shown:?}");

    let similarity = get_svg(
        &app,
        &format!("/v1/models/{id}/plots/similarity.svg?output=c4&width=500&height=500"),
    )
    .await;
    let doc = Document::parse(&similarity).unwrap();
    assert_eq!(doc.root_element().attribute("viewBox"), Some("0 0 500 500"));
    // With six tasks every cell prints K_t[p][q] to two decimals.
    let shown = texts(&doc);
    for row in c4["similarity"].as_array().unwrap() {
        for v in floats(row) {
            let cell = format!("{v:.2}");
            assert!(shown.contains(&cell), "no cell {cell} in {shown:?}");
        }
    }
    app.stop().await;
}

/// `GET path` is a problem with `status` naming `field` (when given).
async fn assert_problem(app: &TestApp, path: &str, status: u16, field: Option<&str>) {
    let resp = app.get(path).await;
    assert_eq!(
        resp.headers()["content-type"].to_str().unwrap(),
        "application/problem+json",
        "{path}"
    );
    let body = expect(resp, status).await;
    assert_eq!(body["status"], status, "{path}: {body}");
    if let Some(field) = field {
        assert_eq!(body["errors"][0]["field"], field, "{path}: {body}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_plot_parameters_are_422_naming_the_field() {
    let app = spawn_app(1).await;
    let id = ready_model(&app).await;
    let band = format!("/v1/models/{id}/plots/band.svg");
    for (query, field) in [
        ("grid=1", "grid"),
        ("grid=ten", "grid"),
        ("output=c9", "output"),
        ("task=999g", "task"),
        ("input=p7", "input"),
        ("fixed=p2:1.5", "fixed"),
        ("from=1&to=0.5", "from"),
        ("width=10", "width"),
        ("include_noise=maybe", "include_noise"),
        ("input=p1&input=p1", "input"),
    ] {
        assert_problem(&app, &format!("{band}?{query}"), 422, Some(field)).await;
    }
    for kind in ["features", "similarity"] {
        let path = format!("/v1/models/{id}/plots/{kind}.svg?height=9");
        assert_problem(&app, &path, 422, Some("height")).await;
    }
    assert_problem(&app, "/v1/models/nope/plots/band.svg", 404, None).await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_is_served_and_a_queued_model_has_no_plots_yet() {
    let app = spawn_app(0).await;
    let resp = app.get("/").await;
    assert_eq!(resp.status(), 200);
    assert!(
        resp.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    assert_eq!(resp.text().await.unwrap(), mtgp_http::index_html());

    dataset_from_csv(&app, "bha-small", simulated_csv("small")).await;
    let queued = app
        .post_json("/v1/models", &quick_config("bha-small", &["c4"]), 202)
        .await;
    let id = queued["id"].as_str().unwrap();
    for kind in ["band", "features", "similarity"] {
        let path = format!("/v1/models/{id}/plots/{kind}.svg");
        assert_problem(&app, &path, 409, None).await;
    }
    app.stop().await;
}

/// One server-sent event: `(id, event, data)`.
fn parse_event(body: &str) -> Option<(String, String, Value)> {
    let field = |name: &str| {
        body.lines()
            .find_map(|l| l.strip_prefix(name).map(|v| v.trim().to_owned()))
    };
    Some((
        field("id:")?,
        field("event:")?,
        serde_json::from_str(&field("data:")?).ok()?,
    ))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn events_carry_training_progress_then_the_final_status() {
    // Progress is written with each heartbeat; a fit on the grid's structure can finish within a
    // few of the usual test heartbeats, so beat often enough to see it train.
    let (_dir, url) = temp_db();
    let mut config = test_config(&url, 1);
    config.core.worker.heartbeat = Duration::from_millis(10);
    let app = spawn_with(config).await;
    dataset_from_csv(&app, "bha-small", simulated_csv("small")).await;
    let mut config = quick_config("bha-small", &["c4"]);
    config["restarts"] = json!(3);
    config["max_iterations"] = json!(150);
    let queued = app.post_json("/v1/models", &config, 202).await;
    let id = queued["id"].as_str().unwrap().to_owned();
    let path = format!("/v1/models/{id}/events");

    let mut last: Option<String> = None;
    let mut seen: Vec<(String, Value)> = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(120);
    loop {
        assert!(
            std::time::Instant::now() < deadline,
            "no final status after {} events",
            seen.len()
        );
        let mut req = app.client.get(app.url(&path));
        if let Some(last) = &last {
            req = req.header("last-event-id", last);
        }
        let resp = req.send().await.unwrap();
        assert_eq!(resp.status(), 200);
        assert_eq!(
            resp.headers()["content-type"].to_str().unwrap(),
            "text/event-stream"
        );
        let body = resp.text().await.unwrap();
        assert!(body.starts_with("retry: "), "{body}");
        let Some((event_id, kind, data)) = parse_event(&body) else {
            continue; // a keep-alive: nothing changed
        };
        assert_ne!(last.as_deref(), Some(event_id.as_str()), "a repeated event");
        last = Some(event_id);
        assert_eq!(data["id"], id.as_str());
        seen.push((kind.clone(), data));
        if kind == "status" {
            break;
        }
    }
    let (kind, last_data) = seen.last().unwrap();
    assert_eq!(
        (kind.as_str(), &last_data["status"]),
        ("status", &json!("ready"))
    );
    let training: Vec<&Value> = seen
        .iter()
        .filter(|(k, d)| k == "progress" && d["status"] == "training")
        .map(|(_, d)| &d["progress"])
        .filter(|p| p["iteration"].is_u64())
        .collect();
    assert!(!training.is_empty(), "no training progress in {seen:?}");
    // Three starts: three screening runs, then two polishing runs.
    for p in &training {
        assert_eq!(p["restarts"], 5, "{p}");
        let restart = p["restart"].as_u64().unwrap();
        assert!((1..=5).contains(&restart), "{p}");
        let phase = if restart <= 3 {
            "screening"
        } else {
            "polishing"
        };
        assert_eq!(p["phase"], phase, "{p}");
    }
    // The model's own view agrees with the final event.
    let model = app.get_json(&format!("/v1/models/{id}"), 200).await;
    assert_eq!(model["status"], last_data["status"]);

    // Holding the final state, the client is told to stop.
    let resp = app
        .client
        .get(app.url(&path))
        .header("last-event-id", last.unwrap())
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    assert_problem(&app, "/v1/models/nope/events", 404, None).await;
    app.stop().await;
}
