//! The page is one self-contained document with the element ids a browser test asserts on, and
//! its pure helpers build the URLs `docs/dashboard.md` specifies.

use super::{SCRIPTS, STYLE, index_html};

#[test]
fn page_has_the_stable_ids_and_classes_tests_rely_on() {
    let page = index_html();
    for id in [
        "health",
        "datasets",
        "models",
        "failed-models",
        "overview-view",
        "model-view",
        "model-summary",
        "lineage-parent",
        "lineage-children",
        "plot-controls",
        "plot-output",
        "plot-input",
        "fixed-inputs",
        "plot-grid",
        "band-plots",
        "task-plots",
        "hyperparameters",
        "restarts",
        "error-banner",
    ] {
        assert_eq!(
            page.matches(&format!("id=\"{id}\"")).count(),
            1,
            "exactly one element with id {id}"
        );
    }
    // Classes and data attributes set by the scripts on the rendered rows and figures.
    for marker in [
        "'model-status'",
        "'model-progress'",
        "'model-row'",
        "'data-model-id'",
        "'band-plot'",
        "'features-plot'",
        "'similarity-plot'",
        "'model-error'",
        "'task-row'",
        "task-rows'",
    ] {
        assert!(page.contains(marker), "{marker} is used");
    }
}

#[test]
fn page_is_self_contained_with_style_and_scripts_inlined() {
    let page = index_html();
    assert!(page.starts_with("<!doctype html>"));
    assert!(!page.contains("/*@STYLE@*/") && !page.contains("/*@SCRIPT@*/"));
    assert!(
        page.contains(".band-plot") || page.contains("figure svg"),
        "the stylesheet is in"
    );
    for script in SCRIPTS {
        assert!(page.contains(script.trim()), "every script is inlined");
        // A literal closing tag inside the script would end it early.
        assert!(!script.to_ascii_lowercase().contains("</script"));
    }
    let lower = page.to_ascii_lowercase();
    for external in [
        "http://",
        "https://",
        "//cdn",
        "<link",
        "<script src",
        "<img",
    ] {
        assert!(
            !lower.contains(external),
            "no external asset: found {external:?}"
        );
    }
    for external in ["@import", "url("] {
        assert!(
            !STYLE.contains(external),
            "the stylesheet loads nothing: {external:?}"
        );
    }
    assert_eq!(lower.matches("<script").count(), 1);
}

#[test]
fn page_reads_the_endpoints_of_the_contract() {
    let page = index_html();
    for path in [
        "'/readyz'",
        "'/v1/datasets'",
        "`/v1/datasets/${encodeURIComponent(d.id)}/tasks`",
        "'/v1/models'",
        "`/v1/models/${encodeURIComponent(id)}`",
        "`/v1/models/${encodeURIComponent(id)}/events`",
        "`/v1/models/${encodeURIComponent(page.id)}/tasks`",
        "/plots/${kind}.svg",
    ] {
        assert!(page.contains(path), "{path} is requested");
    }
}

/// Runs the page's script under Node with a harness that prints one JSON line per helper call.
/// Returns `None` when Node is not installed.
fn run_helpers(harness: &str) -> Option<Vec<serde_json::Value>> {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = match Command::new("node")
        .arg("-")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(child) => child,
        Err(_) => return None,
    };
    let program = format!("{}\n{harness}\n", SCRIPTS.join("\n"));
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(program.as_bytes())
        .expect("write the program");
    let out = child.wait_with_output().expect("node runs");
    assert!(
        out.status.success(),
        "node failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(
        String::from_utf8(out.stdout)
            .expect("utf-8")
            .lines()
            .map(|l| serde_json::from_str(l).expect("one JSON value per line"))
            .collect(),
    )
}

#[test]
fn helpers_build_the_documented_plot_urls_and_read_the_model_json() {
    let harness = r#"
const out = (v) => console.log(JSON.stringify(v));
out(bandUrl('m 1', { output: 'c4', tasks: ['430g', 'a&b'], input: 'p1',
                     fixed: { p2: 1.5, p3: '-0.25', p4: '', p5: 'x' }, grid: '100' }));
out(bandUrl('m1', { output: 'c4', tasks: [], input: 'p1', fixed: {}, grid: 50 }));
out(bandUrl('m1', { output: 'c4', tasks: ['430g'], input: 'p1', fixed: {}, grid: 50, suggest: 5 }));
out(plotUrl('m1', 'features', { output: 'c4' }));
out(formatFixed({ p2: '1.5', p3: 2 }));
out(route('#/models/abc%20d'));
out(route('#/'));
out(formatProgress({ restart: 3, restarts: 10, iteration: 42, best_objective: -12.345678 }));
out(formatProgress({ restart: 11, restarts: 12, phase: 'polishing', iteration: 7, best_objective: 2 }));
out(formatProgress({ outputs_done: 2, outputs_total: 6, restart: 1, restarts: 4, iteration: null, best_objective: null }));
out(restartRow({ task: null, start: { signal_variance: 1 }, final_objective: -3.5, iterations: 12, converged: true }));
out(restartRow(-7));
out(progressFraction({ restart: 3, restarts: 10 }));
out(progressFraction({}));
out(progressFraction({ outputs_done: 1, outputs_total: 2, restart: 3, restarts: 4 }));
out(progressFraction({ outputs_done: 1, outputs_total: 4, restart: 3, restarts: 4, outputs: [
  { state: 'succeeded' }, { state: 'running', restart: 3, restarts: 4 },
  { state: 'running', restart: 2, restarts: 4 }, { state: 'queued' }] }));
out(shortId('a50eeecf-78b8-4bb1'));
out(childrenOf([{ id: 'a' }, { id: 'b', parent: 'a' }, { id: 'c', parent: { id: 'a' } }, { id: 'd', parent: 'b' }], 'a').map((m) => m.id));
out(listOf({ models: [1, 2] }, 'models'));
out(listOf([3], 'models'));
out(taskNames({ outputs: { c4: { tasks: [{ name: '0g' }, { name: '430g' }] } } }, 'c4'));
out(taskNames({ tasks: ['x', 'y'] }, 'c4'));
"#;
    let Some(results) = run_helpers(harness) else {
        eprintln!("node is not installed; the helper checks did not run");
        return;
    };
    let expected: Vec<serde_json::Value> = vec![
        "/v1/models/m%201/plots/band.svg?output=c4&task=430g&task=a%26b&input=p1&fixed=p2%3A1.5%2Cp3%3A-0.25&grid=100".into(),
        "/v1/models/m1/plots/band.svg?output=c4&input=p1&grid=50".into(),
        "/v1/models/m1/plots/band.svg?output=c4&task=430g&input=p1&grid=50&suggest=5".into(),
        "/v1/models/m1/plots/features.svg?output=c4".into(),
        "p2:1.5,p3:2".into(),
        serde_json::json!({ "view": "model", "id": "abc d" }),
        serde_json::json!({ "view": "overview" }),
        "restart 3 of 10 · iteration 42 · best -12.346".into(),
        "run 11 of 12 (polishing) · iteration 7 · best 2".into(),
        "2 of 6 outputs done · restart 1 of 4".into(),
        serde_json::json!({ "objective": -3.5, "task": null, "iterations": 12, "converged": true }),
        serde_json::json!({ "objective": -7 }),
        serde_json::json!(0.2),
        serde_json::Value::Null,
        serde_json::json!(0.75),
        serde_json::json!(0.4375),
        "a50eeecf…".into(),
        serde_json::json!(["b", "c"]),
        serde_json::json!([1, 2]),
        serde_json::json!([3]),
        serde_json::json!(["0g", "430g"]),
        serde_json::json!(["x", "y"]),
    ];
    assert_eq!(results, expected);
}
