//! The degenerate cases, each with its rows, config and what its means must be beyond finite:
//! constant outputs (for every model kind), duplicated and identical inputs, one row per task,
//! magnitudes from 1e-12 to 1e12, noise-free outputs and a constant input column.

use serde_json::{Value, json};

use super::{Case, Expect};

/// A quick config on inputs `inputs` and output `y`, with `extra` merged in.
fn config(inputs: &[&str], extra: Value) -> Value {
    let mut c = json!({"inputs": inputs, "outputs": ["y"], "restarts": 2, "max_iterations": 30,
                       "seed": 3});
    if let Value::Object(extra) = extra {
        for (k, v) in extra {
            c[k] = v;
        }
    }
    c
}

/// A deterministic pseudo-random number in [0, 1) (a Weyl sequence).
fn jitter(i: usize) -> f64 {
    (i as f64 * 0.618_033_988_749_895).fract()
}

/// Two tasks of `n` rows each, `y = scale_y · (sin(x/scale_x) + 0.3·task + small noise)` at
/// `x = scale_x · 3i/n`.
fn scaled(name: &'static str, n: usize, scale_x: f64, scale_y: f64) -> Case {
    let rows = (0..2)
        .flat_map(|t| {
            (0..n).map(move |i| {
                let u = 3.0 * i as f64 / n as f64;
                let y = u.sin() + 0.3 * t as f64 + 0.01 * (jitter(i + 7 * t) - 0.5);
                (format!("t{t}"), vec![u * scale_x, y * scale_y])
            })
        })
        .collect();
    Case {
        name,
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows,
        config: config(&["x"], json!({})),
        expect: Expect::Scaled(scale_y),
    }
}

/// Every case, in order: "baseline" comes before the `Scaled` cases that compare against it.
pub(super) fn cases() -> Vec<Case> {
    let mut cases = Vec::new();
    // All outputs equal.
    cases.push(Case {
        name: "constant-outputs",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..12)
            .map(|i| (format!("t{}", i % 2), vec![i as f64 * 0.25, 3.5]))
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Constant(3.5),
    });
    cases.push(Case {
        name: "constant-outputs-mll",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..12)
            .map(|i| (format!("t{}", i % 2), vec![i as f64 * 0.25, -2.0]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Constant(-2.0),
    });
    // Duplicate inputs: every row of a task at the same two x, exact duplicates included.
    cases.push(Case {
        name: "duplicate-inputs",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..16)
            .map(|i| {
                let x = if i % 4 < 2 { 0.5 } else { 1.5 };
                let y = x * 2.0 + if i % 8 < 4 { 0.0 } else { 0.01 };
                (format!("t{}", i % 2), vec![x, y])
            })
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Near(0.02),
    });
    // Every input identical.
    cases.push(Case {
        name: "one-input-value",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..10)
            .map(|i| (format!("t{}", i % 2), vec![1.0, jitter(i)]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Finite,
    });
    // One row per task.
    cases.push(Case {
        name: "one-row-per-task",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..4)
            .map(|t| (format!("t{t}"), vec![t as f64 * 0.5, (t as f64).sin()]))
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Finite,
    });
    cases.push(Case {
        name: "one-row-per-task-cv",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..4)
            .map(|t| (format!("t{t}"), vec![t as f64 * 0.5, (t as f64).cos()]))
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Finite,
    });
    for (name, extra) in [
        (
            "one-row-per-task-independent",
            json!({"kind": "independent"}),
        ),
        (
            "one-row-per-task-per-task-noise",
            json!({"noise": "per_task"}),
        ),
        (
            "one-row-per-task-free-form",
            json!({"task_similarity": {"type": "free_form", "parametrization": "cholesky", "rank": 2}}),
        ),
        (
            "one-row-per-task-nearest-spd",
            json!({"task_similarity": {"type": "free_form", "parametrization": "nearest_spd"}}),
        ),
    ] {
        cases.push(Case {
            name,
            columns: vec!["x", "y"],
            inputs: vec!["x"],
            rows: (0..3)
                .map(|t| (format!("t{t}"), vec![t as f64, 0.5 * t as f64]))
                .collect(),
            config: config(&["x"], extra),
            expect: Expect::Finite,
        });
    }
    let mut pooled = Case {
        name: "constant-outputs-pooled",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..6)
            .map(|i| (format!("t{}", i % 3), vec![1.0 + (i / 3) as f64, 1e12]))
            .collect(),
        config: config(&["x"], json!({"kind": "pooled"})),
        expect: Expect::Constant(1e12),
    };
    cases.push(Case {
        name: "constant-outputs-independent",
        rows: pooled.rows.clone(),
        config: config(&["x"], json!({"kind": "independent"})),
        columns: pooled.columns.clone(),
        inputs: pooled.inputs.clone(),
        expect: Expect::Constant(1e12),
    });
    pooled.rows.iter_mut().for_each(|(_, v)| v[1] = 1e-12);
    pooled.expect = Expect::Constant(1e-12);
    cases.push(pooled);
    // Magnitudes from 1e-12 to 1e12, in inputs and outputs, against the same data at unit scale.
    cases.push(scaled("baseline", 8, 1.0, 1.0));
    cases.push(scaled("tiny-inputs", 8, 1e-12, 1.0));
    cases.push(scaled("huge-inputs", 8, 1e12, 1.0));
    cases.push(scaled("tiny-outputs", 8, 1.0, 1e-12));
    cases.push(scaled("huge-outputs", 8, 1.0, 1e12));
    cases.push(scaled("tiny-inputs-huge-outputs", 8, 1e-12, 1e12));
    let mut raw = scaled("huge-outputs-raw", 8, 1.0, 1e12);
    raw.config = config(&["x"], json!({"normalize": false}));
    raw.expect = Expect::Finite;
    cases.push(raw);
    let mut raw = scaled("tiny-inputs-raw", 8, 1e-12, 1.0);
    raw.config = config(&["x"], json!({"normalize": false}));
    raw.expect = Expect::Finite;
    cases.push(raw);
    // One column spanning 1e-12 to 1e12, and outputs spanning the same.
    cases.push(Case {
        name: "wide-range",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..25)
            .map(|i| {
                let k = i as f64 - 12.0;
                (format!("t{}", i % 2), vec![10f64.powf(k), 10f64.powf(-k)])
            })
            .collect(),
        config: config(&["x"], json!({})),
        expect: Expect::Finite,
    });
    // Noise-free outputs: the noise variance runs to its lower bound.
    cases.push(Case {
        name: "noise-free",
        columns: vec!["x", "y"],
        inputs: vec!["x"],
        rows: (0..20)
            .map(|i| {
                let x = (i / 2) as f64 * 0.3;
                (format!("t{}", i % 2), vec![x, x.sin()])
            })
            .collect(),
        config: config(
            &["x"],
            json!({"objective": {"type": "marginal_likelihood"}}),
        ),
        expect: Expect::Near(1e-3),
    });
    // A constant input column beside a varying one, with one length scale each.
    cases.push(Case {
        name: "constant-column",
        columns: vec!["x", "c", "y"],
        inputs: vec!["x", "c"],
        rows: (0..12)
            .map(|i| {
                let x = i as f64 * 0.3;
                (format!("t{}", i % 2), vec![x, 7.0, x.sin()])
            })
            .collect(),
        config: config(&["x", "c"], json!({})),
        expect: Expect::Near(0.05),
    });
    let mut se = cases.last().map(|c| c.rows.clone()).unwrap_or_default();
    se.iter_mut().for_each(|(_, v)| v[1] = 0.0);
    cases.push(Case {
        name: "constant-column-se",
        columns: vec!["x", "c", "y"],
        inputs: vec!["x", "c"],
        rows: se,
        config: config(&["x", "c"], json!({"kernel": "se"})),
        expect: Expect::Near(0.05),
    });
    cases
}
