//! The training report of one output in user terms (hyperparameters named by task), as models
//! and adapted children store it; JSON has no NaN, so non-finite numbers become null.

use mtgp_gp::{FitReport, FittedModel, Hyperparameters, ModelHyperparameters};
use serde_json::{Map, Value, json};

/// `{signal_variance, lengthscales, noise_variance, task_features: {task: φ}, ...}` for a shared
/// set; `{"per_task": {task: {...}}}` for `independent`.
pub fn hyperparameters_view(h: &ModelHyperparameters, task_names: &[String]) -> Value {
    match h {
        ModelHyperparameters::Shared(h) => one_view(h, task_names),
        ModelHyperparameters::PerTask(hs) => {
            let per_task: Map<String, Value> = task_names
                .iter()
                .zip(hs)
                .map(|(name, h)| (name.clone(), one_view(h, task_names)))
                .collect();
            json!({ "per_task": per_task })
        }
    }
}

fn by_task<T: serde::Serialize>(task_names: &[String], values: &[T]) -> Value {
    Value::Object(
        task_names
            .iter()
            .zip(values)
            .map(|(name, v)| (name.clone(), json!(v)))
            .collect(),
    )
}

fn one_view(h: &Hyperparameters, task_names: &[String]) -> Value {
    let mut v = json!({
        "signal_variance": h.signal_variance,
        "lengthscales": h.lengthscales,
        "noise_variance": h.noise_variance,
    });
    let o = v.as_object_mut().expect("an object literal");
    if let Some(f) = &h.task_features {
        o.insert("task_features".into(), by_task(task_names, f));
    }
    if let Some(n) = &h.task_noise_variances {
        o.insert("task_noise_variances".into(), by_task(task_names, n));
    }
    if let Some(b) = &h.task_covariance {
        o.insert("task_covariance".into(), json!(b));
    }
    if let Some(l) = &h.descriptor_lengthscales {
        o.insert("descriptor_lengthscales".into(), json!(l));
    }
    v
}

/// `training.outputs.<output>` of a fitted output: `{hyperparameters, objective,
/// log_marginal_likelihood, n, seconds, restarts, inference}`.
pub fn output_report(model: &FittedModel, report: &FitReport, seconds: f64) -> Value {
    let names = model.data().task_names();
    let restarts: Vec<Value> = report
        .restarts
        .iter()
        .map(|r| {
            json!({
                "task": r.task,
                "start": one_view(&r.start, names),
                "origin": r.origin,
                "final_objective": r.final_objective,
                "iterations": r.iterations,
                "converged": r.converged,
                "stop": r.stop,
                "phase": r.phase,
                "screening": r.screening.as_ref().map(|s| json!({
                    "rows": s.rows,
                    "objective": s.objective.map(finite_or_null),
                    "iterations": s.iterations,
                    "stop": s.stop,
                })),
                "jitter": r.jitter,
                "error": r.error,
            })
        })
        .collect();
    json!({
        "hyperparameters": hyperparameters_view(model.hyperparameters(), names),
        "objective": finite_or_null(report.objective),
        "log_marginal_likelihood": finite_or_null(report.log_marginal_likelihood),
        "n": model.data().len(),
        "seconds": seconds,
        "restarts": restarts,
        "inference": report.inference.iter().map(|i| json!({
            "task": i.task,
            "path": i.path,
            "grid": i.grid.as_ref().map(|g| json!({
                "tasks": g.tasks,
                "points": g.points,
                "off_grid_rows": g.off_grid_rows,
                "factorial": g.factorial,
                "pays": g.pays,
            })),
            "kronecker_evaluations": i.kronecker_evaluations,
            "dense_evaluations": i.dense_evaluations,
        })).collect::<Vec<_>>(),
    })
}

/// JSON has no NaN or infinity.
pub fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}
