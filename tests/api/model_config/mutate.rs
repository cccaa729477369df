//! One-field mutations of a valid model config for the validation properties
//! (`model_config.rs`), each with the field its error must name.

use proptest::prelude::*;
use serde_json::{Value, json};

use super::{hyperparameters, model_tasks};

/// How many mutations [`mutate`] knows.
pub(crate) const MUTATIONS: usize = 31;

/// The `which`th mutation of `c` and the field its error must name.
pub(crate) fn mutate(c: &Value, which: usize, pick: prop::sample::Index) -> (Value, String) {
    let mut m = c.clone();
    let outputs: Vec<String> = c["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap().to_owned())
        .collect();
    let output = outputs[pick.index(outputs.len())].clone();
    let tasks = model_tasks(c);
    let task = tasks[pick.index(tasks.len())].clone();
    // Mutations of an output's hyperparameters start from valid ones.
    let mut with_hyper = || {
        if m.get("hyperparameters").is_none_or(Value::is_null) {
            m["hyperparameters"] = hyperparameters(c, 1.0, 1e-3, 0.5);
        }
        m["hyperparameters"][&output]
            .as_object_mut()
            .unwrap()
            .clone()
    };
    let field = match which {
        0 => {
            m["restarts"] = json!(0);
            "restarts".to_owned()
        }
        1 => {
            m["max_iterations"] = json!(0);
            "max_iterations".to_owned()
        }
        2 => {
            m["objective"] = json!({"type": "cross_validation", "folds": pick.index(2)});
            "objective.folds".to_owned()
        }
        3 => {
            m["task_similarity"] = json!({"type": "features", "dim": 0});
            "task_similarity.dim".to_owned()
        }
        4 => {
            m["task_similarity"] =
                json!({"type": "free_form", "parametrization": "cholesky", "rank": 0});
            "task_similarity.rank".to_owned()
        }
        5 => {
            m["task_similarity"] = json!({"type": "free_form", "parametrization": "lu"});
            "task_similarity.parametrization".to_owned()
        }
        6 => {
            m["task_similarity"] = json!({"type": "descriptors", "attributes": []});
            "task_similarity.attributes".to_owned()
        }
        7 => {
            m["task_similarity"] = json!({"type": "descriptors", "attributes": ["weight"]});
            "task_similarity.attributes".to_owned()
        }
        8 => {
            m["inputs"] = json!([]);
            "inputs".to_owned()
        }
        9 => {
            m["inputs"].as_array_mut().unwrap().push(json!("x9"));
            format!("inputs[{}]", c["inputs"].as_array().unwrap().len())
        }
        10 => {
            let first = c["inputs"][0].clone();
            m["inputs"].as_array_mut().unwrap().push(first);
            format!("inputs[{}]", c["inputs"].as_array().unwrap().len())
        }
        11 => {
            m["outputs"].as_array_mut().unwrap().push(json!("y9"));
            format!("outputs[{}]", outputs.len())
        }
        12 => {
            let input = c["inputs"][0].clone();
            m["outputs"].as_array_mut().unwrap().push(input);
            format!("outputs[{}]", outputs.len())
        }
        13 => {
            m["tasks"] = json!([]);
            "tasks".to_owned()
        }
        14 => {
            m["tasks"] = json!([task, "zz"]);
            "tasks[1]".to_owned()
        }
        15 => {
            m["tasks"] = json!([task, "empty"]);
            "tasks[1]".to_owned()
        }
        16 => {
            m["tasks"] = json!([task, task]);
            "tasks[1]".to_owned()
        }
        17 => {
            let key = ["kind", "kernel", "noise"][pick.index(3)];
            m[key] = json!("bogus");
            key.to_owned()
        }
        18 => {
            m["restarts"] =
                [json!(-1), json!(1.5), json!("ten"), Value::Null][pick.index(4)].clone();
            "restarts".to_owned()
        }
        19 => {
            m["name"] = json!("two words");
            "name".to_owned()
        }
        20 => {
            m["bogus"] = json!(1);
            "bogus".to_owned()
        }
        21 => {
            m["dataset"] = json!("nope");
            "dataset".to_owned()
        }
        22 => {
            m["optimize"] = json!(false);
            m["hyperparameters"] = Value::Null;
            format!("hyperparameters.{}", outputs[0])
        }
        23 => {
            let mut h = with_hyper();
            h.insert("signal_variance".into(), json!([0.0, -1.0][pick.index(2)]));
            m["hyperparameters"][&output] = Value::Object(h);
            format!("hyperparameters.{output}.signal_variance")
        }
        24 => {
            let mut h = with_hyper();
            h.insert("noise_variance".into(), json!(-1e-3));
            m["hyperparameters"][&output] = Value::Object(h);
            format!("hyperparameters.{output}.noise_variance")
        }
        25 => {
            let mut h = with_hyper();
            let mut scales = h["lengthscales"].as_array().unwrap().clone();
            scales.push(json!(1.0));
            h.insert("lengthscales".into(), json!(scales));
            m["hyperparameters"][&output] = Value::Object(h);
            format!("hyperparameters.{output}.lengthscales")
        }
        26 => {
            let mut h = with_hyper();
            let n = h["lengthscales"].as_array().unwrap().len();
            h.insert("lengthscales".into(), json!(vec![-0.5; n]));
            m["hyperparameters"][&output] = Value::Object(h);
            format!("hyperparameters.{output}.lengthscales")
        }
        27 => {
            let h = with_hyper();
            m["hyperparameters"]["y9"] = Value::Object(h);
            "hyperparameters.y9".to_owned()
        }
        28 => {
            m["kind"] = json!("multitask");
            m["task_similarity"] = json!({"type": "free_form", "parametrization": "cholesky", "rank": tasks.len() + 1});
            "task_similarity.rank".to_owned()
        }
        29 => {
            m["kind"] = json!("multitask");
            m["task_similarity"] = json!({"type": "features", "dim": 2});
            m["hyperparameters"] = hyperparameters(&m, 1.0, 1e-3, 0.5);
            m["hyperparameters"][&output]["task_features"][&task] = json!([0.0, 0.1, 0.2]);
            format!("hyperparameters.{output}.task_features.{task}")
        }
        _ => {
            m["noise"] = json!("per_task");
            m["hyperparameters"] = hyperparameters(&m, 1.0, 1e-3, 0.5);
            m["hyperparameters"][&output]["task_noise_variances"][&task] = json!(-1.0);
            format!("hyperparameters.{output}.task_noise_variances.{task}")
        }
    };
    (m, field)
}
