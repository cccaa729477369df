//! Properties of model-config validation (`POST /v1/models`: the JSON body parsed, then
//! `Models::validate`) against a small stored dataset: every generated valid config is accepted
//! with the snapshot it describes, and the engine takes that snapshot without a spec error; every
//! config with one mutation is rejected with a 4xx naming the mutated field.

mod mutate;

use std::sync::OnceLock;

use mtgp_core::datasets::Upload;
use mtgp_core::datasets::views::CreateTask;
use mtgp_core::jobs::TrainingSnapshot;
use mtgp_core::models::ModelConfig;
use mtgp_core::{Core, CoreError, CoreSettings};
use proptest::prelude::*;
use serde_json::{Value, json};

use mutate::{MUTATIONS, mutate};

const INPUTS: [&str; 2] = ["x1", "x2"];
const OUTPUTS: [&str; 2] = ["y1", "y2"];
/// Tasks with rows (4 each), and one without.
const TASKS: [&str; 3] = ["a", "b", "c"];
const ROWS_PER_TASK: usize = 4;

struct Fixture {
    runtime: tokio::runtime::Runtime,
    core: Core,
    _dir: tempfile::TempDir,
}

/// One database for every case: dataset `d` (x1, x2, y1, y2), tasks a, b, c with a numeric
/// `load` and 4 rows each, task `empty` with no rows.
fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let runtime = tokio::runtime::Runtime::new().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("props.db").display());
        let core = runtime.block_on(async {
            let settings = CoreSettings {
                workers: 0,
                ..CoreSettings::new(url)
            };
            let core = Core::start(settings).await.unwrap();
            let s = core.datasets();
            let columns = [&INPUTS[..], &OUTPUTS[..]].concat();
            s.create(
                serde_json::from_value(json!({"name": "d", "columns": columns})).unwrap(),
                None,
            )
            .await
            .unwrap();
            for (i, t) in TASKS.iter().chain(&["empty"]).enumerate() {
                let task = CreateTask {
                    name: (*t).to_owned(),
                    attributes: json!({"load": 100.0 * i as f64})
                        .as_object()
                        .unwrap()
                        .clone(),
                };
                s.create_task("d", task, None).await.unwrap();
            }
            let mut csv = format!("task,{}\n", columns.join(","));
            for r in 0..TASKS.len() * ROWS_PER_TASK {
                let x = r as f64 / 7.0;
                let values = [x, (3.0 * x).cos(), x.sin(), 0.5 * x - (r % 3) as f64];
                let values: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
                csv.push_str(&format!(
                    "{},{}\n",
                    TASKS[r % TASKS.len()],
                    values.join(",")
                ));
            }
            let upload = Upload {
                media_type: "text/csv",
                bytes: csv.as_bytes(),
            };
            s.upload("d", upload, false, None).await.unwrap();
            core
        });
        Fixture {
            runtime,
            core,
            _dir: dir,
        }
    })
}

/// Parses and validates `config` as `POST /v1/models` does.
fn validate(config: &Value) -> Result<TrainingSnapshot, CoreError> {
    let body = serde_json::to_vec(config).unwrap();
    let cfg: ModelConfig = mtgp_core::json::parse(&body)?;
    let f = fixture();
    f.runtime.block_on(f.core.models().validate(&cfg))
}

/// A non-empty subset of `names`, in order.
fn subset(names: &'static [&'static str]) -> impl Strategy<Value = Vec<String>> {
    prop::sample::subsequence(names.to_vec(), 1..=names.len())
        .prop_map(|v| v.into_iter().map(str::to_owned).collect())
}

/// A config the service must accept.
fn valid_config() -> impl Strategy<Value = Value> {
    let similarity = prop_oneof![
        (1usize..4).prop_map(|dim| json!({"type": "features", "dim": dim})),
        prop::option::of(1usize..3).prop_map(
            |rank| json!({"type": "free_form", "parametrization": "cholesky", "rank": rank})
        ),
        Just(json!({"type": "free_form", "parametrization": "nearest_spd"})),
        (0usize..2).prop_map(
            |e| json!({"type": "descriptors", "attributes": ["load"], "extra_features": e})
        ),
    ];
    let objective = prop_oneof![
        Just(json!({"type": "marginal_likelihood"})),
        (2usize..5).prop_map(|folds| json!({"type": "cross_validation", "folds": folds})),
    ];
    (
        subset(&INPUTS),
        subset(&OUTPUTS),
        prop::option::of(subset(&TASKS)),
        prop::sample::select(vec!["multitask", "independent", "pooled"]),
        prop::sample::select(vec!["se_ard", "se", "matern52"]),
        similarity,
        prop::sample::select(vec!["shared", "per_task"]),
        objective,
        (1usize..4, 1usize..30, any::<u64>(), any::<bool>()),
        prop::option::of("[A-Za-z0-9._-]{1,12}"),
        prop::option::of((0.01f64..10.0, 1e-6f64..1.0, 0.05f64..5.0, any::<bool>())),
    )
        .prop_map(
            |(
                inputs,
                outputs,
                tasks,
                kind,
                kernel,
                sim,
                noise,
                objective,
                numbers,
                name,
                hyper,
            )| {
                let (restarts, max_iterations, seed, normalize) = numbers;
                let mut c = json!({
                    "dataset": "d", "name": name, "inputs": inputs, "outputs": outputs,
                    "tasks": tasks, "kind": kind, "kernel": kernel, "task_similarity": sim,
                    "noise": noise, "objective": objective, "restarts": restarts,
                    "max_iterations": max_iterations, "seed": seed, "normalize": normalize,
                });
                // `W` has at most one column per task.
                let tasks = model_tasks(&c).len();
                if let Some(rank) = c["task_similarity"]["rank"].as_u64() {
                    c["task_similarity"]["rank"] = json!(rank.min(tasks as u64));
                }
                if let Some((signal, noise_variance, lengthscale, optimize)) = hyper {
                    c["hyperparameters"] = hyperparameters(&c, signal, noise_variance, lengthscale);
                    c["optimize"] = json!(optimize);
                }
                c
            },
        )
}

/// The model's tasks: its `tasks`, or every task with rows.
pub(crate) fn model_tasks(c: &Value) -> Vec<String> {
    match c["tasks"].as_array() {
        Some(t) => t.iter().map(|v| v.as_str().unwrap().to_owned()).collect(),
        None => TASKS.map(str::to_owned).to_vec(),
    }
}

/// Valid hyperparameters for every output of `c`: one length scale per input (one for `se`),
/// task features of the similarity's `dim` and per-task noise when the config has them.
pub(crate) fn hyperparameters(c: &Value, signal: f64, noise: f64, lengthscale: f64) -> Value {
    let scales = if c["kernel"] == "se" {
        1
    } else {
        c["inputs"].as_array().unwrap().len()
    };
    let tasks = model_tasks(c);
    let mut h = json!({
        "signal_variance": signal, "noise_variance": noise,
        "lengthscales": vec![lengthscale; scales],
    });
    if c["task_similarity"]["type"] == "features" {
        let dim = c["task_similarity"]["dim"].as_u64().unwrap() as usize;
        h["task_features"] = tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.clone(), json!(vec![0.1 * i as f64; dim])))
            .collect();
    }
    if c["noise"] == "per_task" {
        h["task_noise_variances"] = tasks.iter().map(|t| (t.clone(), json!(noise))).collect();
    }
    c["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| (o.as_str().unwrap().to_owned(), h.clone()))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn a_valid_config_is_accepted_with_the_snapshot_it_describes(c in valid_config()) {
        let snapshot = validate(&c).map_err(|e| TestCaseError::fail(format!("{e:?} for {c}")))?;
        let outputs: Vec<&str> = c["outputs"].as_array().unwrap().iter().map(|o| o.as_str().unwrap()).collect();
        prop_assert_eq!(snapshot.outputs.keys().map(String::as_str).collect::<Vec<_>>(), {
            let mut o = outputs.clone();
            o.sort();
            o
        });
        let tasks = model_tasks(&c);
        for (name, out) in &snapshot.outputs {
            prop_assert_eq!(out.data.len(), tasks.len() * ROWS_PER_TASK, "{}", name);
            prop_assert_eq!(out.data.dim(), c["inputs"].as_array().unwrap().len());
            prop_assert_eq!(out.data.task_names(), &tasks[..]);
            prop_assert_eq!(out.spec.options.initial.is_some(), c.get("hyperparameters").is_some());
            // What validation accepts the engine must take: any failure left is numerical.
            let mut spec = out.spec.clone();
            spec.options.restarts = 1;
            spec.options.max_iterations = 2;
            let cancel = std::sync::atomic::AtomicBool::new(false);
            let fit = mtgp_gp::fit(out.data.clone(), &spec, mtgp_gp::Parallelism::SEQUENTIAL, &mut |_| {}, &cancel);
            prop_assert!(
                !matches!(
                    fit,
                    Err(mtgp_gp::GpError::InvalidSpec { .. }
                        | mtgp_gp::GpError::DimensionMismatch { .. }
                        | mtgp_gp::GpError::UnknownTask { .. }
                        | mtgp_gp::GpError::EmptyTask { .. }
                        | mtgp_gp::GpError::NonFinite { .. })
                ),
                "the engine refused an accepted config {}: {:?}", c, fit.err()
            );
        }
    }

    #[test]
    fn a_config_with_one_mutation_is_rejected_naming_the_field(
        c in valid_config(),
        mutation in 0usize..MUTATIONS,
        pick in any::<prop::sample::Index>(),
    ) {
        let (mutated, expected) = mutate(&c, mutation, pick);
        match validate(&mutated) {
            Err(CoreError::Invalid(errors)) => prop_assert!(
                errors.iter().any(|e| e.field == expected),
                "expected an error at {:?}, got {:?} for {}", expected, errors, mutated
            ),
            Err(CoreError::NotFound(what)) => {
                prop_assert!(expected == "dataset" || expected == "task_similarity.model", "{} {}", what, mutated)
            }
            other => prop_assert!(false, "expected a 422 at {:?}, got {:?} for {}", expected, other.map(|_| ()), mutated),
        }
    }
}

/// Keys of a config (and one it does not have).
const KEYS: [&str; 17] = [
    "dataset",
    "name",
    "inputs",
    "outputs",
    "tasks",
    "kind",
    "kernel",
    "task_similarity",
    "noise",
    "objective",
    "restarts",
    "seed",
    "max_iterations",
    "normalize",
    "hyperparameters",
    "optimize",
    "extra",
];

/// Any JSON value, nested a little, with the config's own words among the strings.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        any::<u64>().prop_map(|i| json!(i)),
        (-1e300f64..1e300).prop_map(|x| json!(x)),
        prop::sample::select(vec![
            "d",
            "x1",
            "y1",
            "a",
            "empty",
            "features",
            "free_form",
            "descriptors",
            "se",
            "pooled",
            "cross_validation",
            "type",
            "",
            "é",
        ])
        .prop_map(|s| json!(s)),
    ];
    leaf.prop_recursive(2, 12, 3, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..3).prop_map(Value::Array),
            prop::collection::btree_map(
                "type|dim|rank|folds|attributes|y1|[a-z]{1,4}",
                inner,
                0..3
            )
            .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_value_at_any_key_validates_or_gives_a_4xx_naming_a_field(
        c in valid_config(),
        key in prop::sample::select(KEYS.to_vec()),
        value in any_json(),
    ) {
        let mut m = c.clone();
        m[key] = value;
        match validate(&m) {
            Ok(_) => {}
            Err(CoreError::Invalid(errors)) => {
                prop_assert!(!errors.is_empty());
                for e in &errors {
                    let top = e.field.split(['.', '[']).next().unwrap_or_default();
                    prop_assert!(KEYS.contains(&top) || top == "body", "unplaced {:?} for {}", e, m);
                }
            }
            Err(CoreError::NotFound(_) | CoreError::NotReady { .. }) => {}
            Err(other) => prop_assert!(false, "{:?} for {}", other, m),
        }
    }
}
