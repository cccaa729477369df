//! The dashboard in a real browser: headless Chromium loads the page from the running app and
//! the rendered DOM (`--dump-dom`) is checked for the models, their status, live training
//! progress and an inlined SVG band. Without Chromium the test fails under `CI=true` and is
//! skipped (with a note) elsewhere; `.ci/run` installs Debian's `chromium`.
//!
//! `screenshots_for_the_docs` (ignored) rewrites `docs/dashboard-*.png`:
//! `cargo test --test api screenshots -- --ignored`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::{Value, json};

use crate::dashboard::ready_model;
use crate::helpers::*;

/// The Chromium binary on `PATH`, or `None` (a failure under CI, a skip elsewhere).
fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .flat_map(|dir| ["chromium", "chromium-browser"].map(|name| dir.join(name)))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "chromium is not installed (.ci/run installs it)"
        );
        eprintln!("skipped: chromium is not installed");
    }
    found
}

/// Runs headless Chromium on `url` with `extra` arguments, returning its standard output.
async fn run_chromium(chromium: &Path, url: &str, extra: &[String]) -> String {
    let profile = tempfile::tempdir().expect("profile dir");
    let mut cmd = tokio::process::Command::new(chromium);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .args(extra)
    .arg(url)
    .kill_on_drop(true)
    .stdin(std::process::Stdio::null());
    let out = tokio::time::timeout(Duration::from_secs(40), cmd.output())
        .await
        .expect("chromium did not finish within 40 s")
        .expect("running chromium");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The DOM after `budget_ms` of virtual time (timers run, fetches complete).
async fn dump_dom(chromium: &Path, url: &str, budget_ms: u32) -> String {
    let extra = [
        format!("--virtual-time-budget={budget_ms}"),
        "--dump-dom".to_owned(),
    ];
    let dom = run_chromium(chromium, url, &extra).await;
    if std::env::var_os("MTGP_PRINT_DOM").is_some() {
        eprintln!("---- {url}\n{dom}");
    }
    dom
}

/// Every start tag `<tag ...>` whose attributes contain all of `needles`.
fn start_tags<'a>(dom: &'a str, tag: &str, needles: &[&str]) -> Vec<(usize, &'a str)> {
    let open = format!("<{tag} ");
    dom.match_indices(&open)
        .filter_map(|(i, _)| {
            let end = i + dom[i..].find('>')?;
            let text = &dom[i..=end];
            needles
                .iter()
                .all(|n| text.contains(n))
                .then_some((i, text))
        })
        .collect()
}

/// The first element `<tag ...>` with all `needles`, from its start tag to its closing tag
/// (elements of the same tag nested inside are skipped over).
fn element<'a>(dom: &'a str, tag: &str, needles: &[&str]) -> Option<&'a str> {
    let (start, _) = *start_tags(dom, tag, needles).first()?;
    let (open, close) = (format!("<{tag}"), format!("</{tag}>"));
    let mut depth = 0usize;
    let mut i = start;
    loop {
        let next_open = dom[i + 1..].find(&open).map(|k| k + i + 1);
        let next_close = dom[i + 1..].find(&close).map(|k| k + i + 1)?;
        match next_open {
            Some(o) if o < next_close => {
                depth += 1;
                i = o;
            }
            _ if depth == 0 => return Some(&dom[start..next_close + close.len()]),
            _ => {
                depth -= 1;
                i = next_close;
            }
        }
    }
}

/// The text with tags removed.
fn text(html: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for c in html.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    out
}

/// `(restart, iteration)` from "restart 2 of 20 · iteration 41 · …".
fn restart_iteration(progress: &str) -> Option<(u64, u64)> {
    let after = |word: &str| {
        let rest = &progress[progress.find(word)? + word.len()..];
        rest.split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()
    };
    Some((
        after("run ").or_else(|| after("restart "))?,
        after("iteration ")?,
    ))
}

/// A model that trains for a long while (cancelled by the test), once it reports an iteration.
async fn long_training_model(app: &TestApp) -> String {
    // Cross-validation, whose evaluations cost several times the default objective's.
    let config = json!({"name": "long-c4", "dataset": "bha-small", "inputs": ["p1"], "outputs": ["c4"],
        "objective": {"type": "cross_validation", "folds": 4},
        "restarts": 200, "max_iterations": 1000, "seed": 3});
    let id = app.post_json("/v1/models", &config, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    wait_progress(app, &id, None).await;
    id
}

/// Waits until the model trains with a `(restart, iteration)` other than `not`.
async fn wait_progress(app: &TestApp, id: &str, not: Option<(u64, u64)>) -> (u64, u64) {
    for _ in 0..600 {
        let m = app.get_json(&format!("/v1/models/{id}"), 200).await;
        // A loaded machine may not have claimed the job yet.
        if m["status"] == "queued" {
            tokio::time::sleep(Duration::from_millis(50)).await;
            continue;
        }
        assert_eq!(m["status"], "training", "{m}");
        let p = &m["progress"];
        if let (Some(r), Some(i)) = (p["restart"].as_u64(), p["iteration"].as_u64()) {
            if Some((r, i)) != not {
                return (r, i);
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("model {id} reports no new progress");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_browser_shows_models_status_progress_and_an_svg_band() {
    let Some(chromium) = chromium() else { return };
    let app = spawn_app(2).await;
    let ready = ready_model(&app).await;
    let long = long_training_model(&app).await;

    // The overview: health, both models with their status, the training one with progress.
    let dom = dump_dom(&chromium, &app.url("/#/"), 2500).await;
    assert!(!start_tags(&dom, "span", &["id=\"health\"", "data-state=\"ready\""]).is_empty());
    let ready_row = element(
        &dom,
        "tr",
        &["model-row", &format!("data-model-id=\"{ready}\"")],
    )
    .expect("the ready model's row");
    assert!(ready_row.contains("data-status=\"ready\""), "{ready_row}");
    assert!(text(ready_row).contains("ready"));
    let long_row = element(
        &dom,
        "tr",
        &["model-row", &format!("data-model-id=\"{long}\"")],
    )
    .expect("the training model's row");
    assert!(long_row.contains("data-status=\"training\""), "{long_row}");
    let progress = element(long_row, "span", &["model-progress"]).expect("a progress element");
    let first = restart_iteration(&text(progress))
        .unwrap_or_else(|| panic!("no restart/iteration in {progress}"));
    // 200 starts screened, then the best two polished.
    assert!(text(progress).contains("of 202"), "{progress}");

    // Once the service has moved on, the page shows the newer progress.
    wait_progress(&app, &long, Some(first)).await;
    let dom = dump_dom(&chromium, &app.url(&format!("/#/models/{long}")), 2500).await;
    let summary = element(&dom, "dl", &["id=\"model-summary\""]).expect("the model summary");
    assert!(text(summary).contains("training"), "{summary}");
    let later = restart_iteration(&text(summary))
        .unwrap_or_else(|| panic!("no restart/iteration in {summary}"));
    assert!(later > first, "progress {later:?} after {first:?}");

    // The ready model's page: its status and the all-tasks band plot inlined as SVG.
    let dom = dump_dom(&chromium, &app.url(&format!("/#/models/{ready}")), 5000).await;
    let view_id = format!("data-model-id=\"{ready}\"");
    let view = start_tags(&dom, "section", &["id=\"model-view\"", &view_id]);
    assert!(
        view.len() == 1 && !view[0].1.contains("hidden"),
        "the model view is not shown: {view:?}"
    );
    assert!(!start_tags(&dom, "span", &["model-status", "data-status=\"ready\""]).is_empty());
    let figure = element(&dom, "figure", &["band-plot", "data-task=\"*\""]).expect("a band plot");
    let holder = element(figure, "div", &["svg-holder"]).expect("its holder");
    assert!(holder.contains("data-state=\"drawn\""), "{holder}");
    assert!(
        holder.contains("<svg") && holder.contains("mtgp-band"),
        "{holder}"
    );
    assert_eq!(holder.matches("<polygon").count(), 6, "one band per task");

    app.post_json(&format!("/v1/models/{long}/cancel"), &Value::Null, 200)
        .await;
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "rewrites docs/dashboard-*.png"]
async fn screenshots_for_the_docs() {
    let Some(chromium) = chromium() else { return };
    let app = spawn_app(2).await;
    let (csv, held) = split_task(simulated_csv("small"), "430g");
    dataset_from_csv(&app, "bha-small", &csv).await;
    let mut config = quick_config("bha-small", &["c4"]);
    config["name"] = json!("fwd-p1-c4");
    config["restarts"] = json!(3);
    let parent = app.post_json("/v1/models", &config, 202).await["id"]
        .as_str()
        .unwrap()
        .to_owned();
    assert_eq!(
        app.wait_model(&parent, Duration::from_secs(120)).await["status"],
        "ready"
    );
    let rows: Vec<Value> = [5, 25, 45]
        .iter()
        .map(|&i| values_row(&held[i], &COLUMNS))
        .collect();
    let adapted = app
        .post_json(
            &format!("/v1/models/{parent}/adapt"),
            &json!({"task": "430g", "attributes": {"load_g": 430}, "observations": rows}),
            201,
        )
        .await;
    let child = adapted["id"].as_str().unwrap().to_owned();
    let long = long_training_model(&app).await;

    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    for (url, file, height) in [
        ("/#/".to_owned(), "dashboard-overview.png", 1100),
        (format!("/#/models/{child}"), "dashboard-model.png", 1700),
    ] {
        let path = docs.join(file);
        let extra = [
            "--virtual-time-budget=5000".to_owned(),
            "--hide-scrollbars".to_owned(),
            format!("--window-size=1280,{height}"),
            format!("--screenshot={}", path.display()),
        ];
        run_chromium(&chromium, &app.url(&url), &extra).await;
        assert!(path.is_file(), "no {file}");
    }
    app.post_json(&format!("/v1/models/{long}/cancel"), &Value::Null, 200)
        .await;
    app.stop().await;
}
