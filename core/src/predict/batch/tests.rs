use mtgp_gp::{
    FittedModel, Hyperparameters, ModelHyperparameters, ModelKind, ModelSpec, Posterior,
    TrainingData,
};

use super::*;

/// A two-task, two-input `independent` model (so the task matters) with two outputs.
fn model(id: &str) -> Arc<LoadedModel> {
    let n = 60;
    let x: Vec<f64> = (0..2 * n)
        .map(|i| ((i * 37) % 101) as f64 / 101.0)
        .collect();
    let tasks: Vec<usize> = (0..n).map(|i| i % 2).collect();
    let output = |k: f64| -> Posterior {
        let y: Vec<f64> = (0..n)
            .map(|i| (k * x[2 * i]).sin() + x[2 * i + 1] * (1.0 + tasks[i] as f64))
            .collect();
        let data = TrainingData::new(
            x.clone(),
            2,
            tasks.clone(),
            y,
            vec!["a".into(), "b".into()],
            vec![],
        )
        .unwrap();
        let spec = ModelSpec {
            kind: ModelKind::Independent,
            ..ModelSpec::default()
        };
        let h = |l: f64| Hyperparameters {
            signal_variance: 1.0,
            lengthscales: vec![l, 2.0 * l],
            noise_variance: 1e-2,
            ..Hyperparameters::default()
        };
        let hyper = ModelHyperparameters::PerTask(vec![h(0.3), h(0.5)]);
        FittedModel::new(spec, data, hyper)
            .unwrap()
            .posterior()
            .unwrap()
    };
    Arc::new(
        LoadedModel::new(
            id.into(),
            None,
            vec!["x1".into(), "x2".into()],
            None,
            vec![("y".into(), output(3.0)), ("z".into(), output(7.0))],
        )
        .unwrap(),
    )
}

/// Request `i`: task `i % 2` (of `model`), `1 + i % 4` points.
fn request(model: &LoadedModel, i: usize) -> (TaskId, Vec<f64>) {
    let points = (0..2 * (1 + i % 4))
        .map(|k| ((i * 13 + k * 7) % 29) as f64 / 29.0 - 0.1)
        .collect();
    (model.task(["a", "b"][i % 2]).unwrap(), points)
}

fn assert_close(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= 1e-12, "{x} vs {y}");
    }
}

// Holding the gate across awaits is the point: only the leader, on the blocking pool, waits on it.
#[allow(clippy::await_holding_lock)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_requests_share_a_batch_and_match_single_predictions() {
    let model = model("m");
    let batcher = Arc::new(Batcher::default());
    let gate = batcher.pause();
    let mut waiting = tokio::task::JoinSet::new();
    for i in 0..32 {
        let (batcher, model) = (batcher.clone(), model.clone());
        waiting.spawn(async move {
            let (task, points) = request(&model, i);
            let answer = batcher.predict(model, task, points).await;
            (i, answer)
        });
    }
    // The paused leader has taken nothing yet: all 32 wait in the queue.
    while batcher.queued("m") < 32 {
        tokio::task::yield_now().await;
    }
    drop(gate);
    let mut answered = 0;
    while let Some(joined) = waiting.join_next().await {
        let (i, answer) = joined.unwrap();
        let answer = answer.unwrap();
        let (task, points) = request(&model, i);
        assert_eq!(answer.len(), 2);
        for ((name, batched), (expected_name, post)) in answer.iter().zip(model.outputs()) {
            let single = post
                .predict(task, &points, PredictOptions::default())
                .unwrap();
            assert_eq!(name, expected_name);
            assert_close(&batched.mean, &single.mean);
            assert_close(&batched.latent_variance, &single.latent_variance);
            assert_close(&batched.noisy_variance, &single.noisy_variance);
            assert!(batched.covariance.is_none());
        }
        answered += 1;
    }
    assert_eq!(answered, 32);
    // 32 requests of at most 4 points fit one batch.
    assert_eq!(batcher.batches(), 1);
    assert_eq!(batcher.largest_batch(), 32);
    assert_eq!(batcher.queued("m"), 0);
    // The leader answers before it looks again and removes the emptied queue.
    for _ in 0..5_000 {
        if batcher.queues.lock().unwrap().is_empty() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(1)).await;
    }
    assert!(batcher.queues.lock().unwrap().is_empty());
}

#[test]
fn full_covariance_and_large_requests_bypass_the_queue() {
    let model = model("m");
    let (task, points) = request(&model, 3);
    assert!(fits(&model, &points, false));
    let options = PredictOptions {
        full_covariance: true,
        ..PredictOptions::default()
    };
    assert!(!fits(&model, &points, true));
    let answer = super::super::compute::known(&model, task, &points, options).unwrap();
    let single = model.outputs()[0]
        .1
        .predict(task, &points, options)
        .unwrap();
    assert_close(
        answer[0].1.covariance.as_deref().unwrap(),
        single.covariance.as_deref().unwrap(),
    );
    let large: Vec<f64> = (0..2 * (MAX_BATCH_POINTS + 1))
        .map(|k| (k % 17) as f64 / 17.0)
        .collect();
    assert!(!fits(&model, &large, false));
    let a = model.task("a").unwrap();
    let answer =
        super::super::compute::known(&model, a, &large, PredictOptions::default()).unwrap();
    assert_eq!(answer[1].1.mean.len(), MAX_BATCH_POINTS + 1);
}

#[test]
fn a_batch_stops_at_the_point_cap_but_takes_at_least_one_request() {
    let model = model("m");
    let job = |p: usize| Job {
        model: model.clone(),
        task: model.task("a").unwrap(),
        points: vec![0.5; 2 * p],
        reply: oneshot::channel().0,
    };
    let mut queue = vec![job(MAX_BATCH_POINTS + 5), job(1)];
    assert_eq!(take_batch(&mut queue).len(), 1);
    let mut queue = vec![job(200), job(56), job(1)];
    assert_eq!(take_batch(&mut queue).len(), 2);
    assert_eq!(queue.len(), 1);
}

#[test]
fn a_prepared_model_runs_a_few_points_without_a_batch_and_many_with_one() {
    let model = model("m");
    let (_, one) = request(&model, 0);
    // The kept inverse is made on the first few-point prediction: not on the calling task.
    assert!(!model.outputs().iter().all(|(_, p)| p.prepared()));
    assert!(!tiny(&model, &one));
    for (_, p) in model.outputs() {
        p.prepare();
    }
    assert!(tiny(&model, &one));
    // Each output: two tasks' GPs of 30 rows, a triangular solve of 30²/2 a point and 30
    // kernel values of 2 inputs.
    let per_point: usize = model.outputs().iter().map(|(_, p)| p.point_cost()).sum();
    assert_eq!(per_point, 2 * 2 * (30 * 30 / 2 + 30 * 22));
    let many = vec![0.5; 2 * (INLINE_MAX_COST / per_point + 1)];
    assert!(!tiny(&model, &many));
    assert!(fits(&model, &many, false));
    // Never more points than a batch, however cheap each is.
    let one_output = Arc::new(
        LoadedModel::new(
            "one".into(),
            None,
            vec!["x1".into(), "x2".into()],
            None,
            vec![model.outputs()[0].clone()],
        )
        .unwrap(),
    );
    let cap = vec![0.5; 2 * (MAX_BATCH_POINTS + 1)];
    assert!(!tiny(&one_output, &cap));
}
