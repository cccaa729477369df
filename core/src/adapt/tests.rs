use std::collections::BTreeMap;
use std::time::Instant;

use mtgp_gp::spec::{ModelKind, ModelSpec, TaskSimilarity};
use mtgp_gp::{
    FittedModel, Hyperparameters, ModelHyperparameters, Posterior, PredictOptions, TrainingData,
};

use super::*;

/// `outputs` multitask outputs on `tasks × rows` rows in 3-D, two task features; each output
/// has made a one-point prediction (as a served model has), so its inverse factor exists.
fn outputs(count: usize, tasks: usize, rows: usize) -> Vec<(String, Posterior)> {
    let n = tasks * rows;
    let x: Vec<f64> = (0..3 * n).map(|i| ((i * 37) % 101) as f64 / 33.0).collect();
    let t: Vec<usize> = (0..n).map(|i| i / rows).collect();
    (0..count)
        .map(|o| {
            let y = (0..n)
                .map(|i| (x[3 * i] * (1.0 + o as f64)).sin() + 0.2 * t[i] as f64 + x[3 * i + 1])
                .collect();
            let names = (0..tasks).map(|k| format!("load{k}")).collect();
            let data = TrainingData::new(x.clone(), 3, t.clone(), y, names, vec![]).unwrap();
            let spec = ModelSpec {
                kind: ModelKind::Multitask,
                task_similarity: TaskSimilarity::Features { dim: 2 },
                ..ModelSpec::default()
            };
            let h = Hyperparameters {
                signal_variance: 1.0,
                lengthscales: vec![0.8, 1.0, 1.2],
                noise_variance: 1e-2,
                task_features: Some(
                    (0..tasks)
                        .map(|k| vec![0.3 * k as f64, 0.1 * o as f64])
                        .collect(),
                ),
                ..Hyperparameters::default()
            };
            let post = FittedModel::new(spec, data, ModelHyperparameters::Shared(h))
                .unwrap()
                .posterior()
                .unwrap();
            post.predict(
                post.task("load0").unwrap(),
                &[1.0, 1.0, 1.0],
                PredictOptions::default(),
            )
            .unwrap();
            (format!("cable{o}"), post)
        })
        .collect()
}

/// The new task's `k` rows, the same inputs for every output.
fn new_rows(names: &[String], k: usize) -> BTreeMap<String, rows::OutputRows> {
    let points: Vec<f64> = (0..3 * k).map(|i| (0.7 * i as f64) % 3.0).collect();
    names
        .iter()
        .enumerate()
        .map(|(o, name)| {
            let values = (0..k).map(|j| (points[3 * j] + o as f64).cos()).collect();
            let rows = rows::OutputRows {
                points: points.clone(),
                values,
            };
            (name.clone(), rows)
        })
        .collect()
}

#[test]
fn outputs_adapted_on_two_threads_equal_one_by_one_in_output_order() {
    let outs = outputs(3, 3, 20);
    let names: Vec<String> = outs.iter().map(|(n, _)| n.clone()).collect();
    let targets = new_rows(&names, 4);
    for task in ["new", "load1"] {
        let rows = NewRows {
            task,
            descriptor: &[],
            targets: &targets,
            optimize: true,
        };
        let together = adapt_outputs(&outs, &rows, false).unwrap();
        assert_eq!(together.len(), 3);
        for ((name, post), (got_name, got)) in outs.iter().zip(&together) {
            assert_eq!(name, got_name);
            let alone = adapt_output(name, post, &rows).unwrap();
            assert_eq!(got.model, alone.model);
            let at = [0.5, 1.5, 2.5];
            let t = got.posterior.task(task).unwrap();
            let p = got
                .posterior
                .predict(t, &at, PredictOptions::default())
                .unwrap();
            let q = alone
                .posterior
                .predict(t, &at, PredictOptions::default())
                .unwrap();
            assert_eq!(p, q);
        }
    }
}

/// Times the blocking part of an adaptation of six outputs of 6 × 216 rows by 8 new rows, one
/// output after the other and on two threads. `cargo test --lib adapt_timing -- --ignored
/// --nocapture`.
#[test]
#[ignore = "prints timings"]
fn adapt_timing_six_outputs_n1296() {
    let outs = outputs(6, 6, 216);
    let names: Vec<String> = outs.iter().map(|(n, _)| n.clone()).collect();
    let targets = new_rows(&names, 8);
    let rows = NewRows {
        task: "new",
        descriptor: &[],
        targets: &targets,
        optimize: true,
    };
    for round in 0..3 {
        let started = Instant::now();
        let one_by_one: Vec<(String, Adapted)> = outs
            .iter()
            .map(|(name, post)| (name.clone(), adapt_output(name, post, &rows).unwrap()))
            .collect();
        let sequential = started.elapsed();
        let started = Instant::now();
        let adapted = adapt_outputs(&outs, &rows, false).unwrap();
        let parallel = started.elapsed();
        let started = Instant::now();
        adapted_records(
            &["a".into(), "b".into(), "c".into()],
            adapted,
            0.0,
            true,
            false,
        )
        .unwrap();
        let records = started.elapsed();
        drop(one_by_one);
        println!(
            "round {round}: adapt one by one {:.1} ms, on two threads {:.1} ms, records {:.1} ms",
            sequential.as_secs_f64() * 1e3,
            parallel.as_secs_f64() * 1e3,
            records.as_secs_f64() * 1e3
        );
    }
}
