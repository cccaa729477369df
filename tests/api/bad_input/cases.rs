//! The bad requests of the HTTP contract (`openapi/openapi.json`), each with the status it must get and the field its problem must
//! name: malformed bodies, unknown datasets, models and columns, duplicate names, non-finite and
//! unrepresentable values, empty sets, out-of-range settings, unknown tasks, models not ready,
//! bodies over the limit and content types an endpoint does not take.

use serde_json::{Value, json};

use super::{Case, HEADER, csv, json_case, raw_case};
use crate::helpers::*;

/// Every bad POST against dataset `bha`, whose model `ready` is trained and `queued` is not.
pub(super) fn cases(ready: &str, queued: &str) -> Vec<Case> {
    let model = |over: Value| {
        let mut cfg = quick_config("bha", &["c4"]);
        for (k, v) in over.as_object().unwrap() {
            cfg[k] = v.clone();
        }
        cfg
    };
    let ok_row = "0g,0.1,1.5,1.5,0,0,0,0.11,0.21,0.21,0.22,0.32,0.32\n";
    let big = csv(&ok_row.repeat(3000));
    let up = "/v1/datasets/bha/observations";
    let predict = format!("/v1/models/{ready}/predict");
    let adapt = format!("/v1/models/{ready}/adapt");
    let row = json!({"values": {"p1": 0.1, "p2": 1.5, "p3": 1.5, "p4": 0, "p5": 0, "p6": 0, "c1": 0.11, "c2": 0.21, "c3": 0.21, "c4": 0.22, "c5": 0.32, "c6": 0.32}});

    vec![
        // Malformed JSON or CSV.
        raw_case("/v1/datasets", "application/json", "{\"name\":", 400, None),
        raw_case(
            &predict,
            "application/json",
            "{\"task\": \"0g\",",
            400,
            None,
        ),
        raw_case(
            up,
            "text/csv",
            [HEADER.as_bytes(), b"0g,\xff\xfe,1,1,1,1,1,1,1,1,1,1,1\n"].concat(),
            400,
            None,
        ),
        // Unknown datasets and models.
        json_case("/v1/datasets/nope/tasks", json!({"name": "a"}), 404, None),
        raw_case(
            "/v1/datasets/nope/observations",
            "text/csv",
            csv(ok_row),
            404,
            None,
        ),
        json_case("/v1/models", model(json!({"dataset": "nope"})), 404, None),
        json_case(
            "/v1/models/nope/predict",
            json!({"task": "0g", "inputs": [[0.1]]}),
            404,
            None,
        ),
        json_case(
            "/v2/models/nope/infer",
            json!({"parameters": {"task": "0g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [1, 1], "data": [0.1]}]}),
            404,
            None,
        ),
        // Duplicate names.
        json_case(
            "/v1/datasets",
            json!({"name": "bha", "columns": ["a"]}),
            409,
            None,
        ),
        json_case("/v1/datasets/bha/tasks", json!({"name": "0g"}), 409, None),
        // Unknown or missing columns, unknown tasks.
        raw_case(
            up,
            "text/csv",
            format!("{},c7\n", HEADER.trim_end())
                + "0g,0.1,1.5,1.5,0,0,0,0.11,0.21,0.21,0.22,0.32,0.32,1\n",
            422,
            Some("header.c7"),
        ),
        raw_case(
            up,
            "text/csv",
            "task,p1,p2,p3,p4,p5,p6,c1,c2,c3,c4,c5\n0g,0.1,1.5,1.5,0,0,0,0.11,0.21,0.21,0.22,0.32\n",
            422,
            Some("header.c6"),
        ),
        raw_case(
            up,
            "text/csv",
            csv(&ok_row.replace("0g", "999g")),
            422,
            Some("task"),
        ),
        json_case(
            up,
            json!({"observations": [{"task": "0g", "values": {"p1": 1}}]}),
            422,
            Some("observations[0].values.p2"),
        ),
        json_case(
            up,
            json!({"observations": [{"task": "0g", "values": {"p1": 1, "zz": 2}}]}),
            422,
            Some("observations[0].values.p2"),
        ),
        json_case(
            "/v1/models",
            model(json!({"inputs": ["p9"]})),
            422,
            Some("inputs[0]"),
        ),
        json_case(
            "/v1/models",
            model(json!({"tasks": ["999g"]})),
            422,
            Some("tasks[0]"),
        ),
        // NaN, ±inf, non-numeric values, wrong row lengths.
        raw_case(
            up,
            "text/csv",
            csv(&ok_row.replace("0.22", "NaN")),
            422,
            Some("line 2.c4"),
        ),
        raw_case(
            up,
            "text/csv",
            csv(&ok_row.replace("0.22", "-inf")),
            422,
            Some("line 2.c4"),
        ),
        raw_case(
            up,
            "text/csv",
            csv(&ok_row.replace("0.22", "abc")),
            422,
            Some("line 2.c4"),
        ),
        raw_case(
            up,
            "text/csv",
            csv(&format!("{ok_row}0g,1,2\n")),
            422,
            Some("line 3"),
        ),
        json_case(
            up,
            json!({"observations": [{"task": "0g", "values": {"p1": "x"}}]}),
            422,
            Some("observations[0].values.p1"),
        ),
        // A number no f64 holds is a bad value of its field, not bad syntax.
        raw_case(
            up,
            "application/json",
            r#"{"observations": [{"task": "0g", "values": {"p1": 1e999}}]}"#,
            422,
            Some("observations[0].values.p1"),
        ),
        json_case(
            &predict,
            json!({"task": "0g", "inputs": [[0.1, 0.2]]}),
            422,
            Some("inputs[0]"),
        ),
        json_case(
            &predict,
            json!({"task": "0g", "inputs": [["a"]]}),
            422,
            Some("inputs[0][0]"),
        ),
        // Empty sets, a task with no rows.
        raw_case(up, "text/csv", HEADER, 422, Some("observations")),
        json_case(up, json!({"observations": []}), 422, Some("observations")),
        json_case(
            "/v1/datasets",
            json!({"name": "x", "columns": []}),
            422,
            Some("columns"),
        ),
        json_case(
            "/v1/models",
            model(json!({"inputs": []})),
            422,
            Some("inputs"),
        ),
        json_case(
            &predict,
            json!({"task": "0g", "inputs": []}),
            422,
            Some("inputs"),
        ),
        json_case(
            &adapt,
            json!({"task": "250g", "observations": []}),
            422,
            Some("observations"),
        ),
        json_case(
            "/v1/models",
            model(json!({"tasks": ["empty"]})),
            422,
            Some("tasks[0]"),
        ),
        // A column that is both input and output; out-of-range settings.
        json_case(
            "/v1/models",
            model(json!({"inputs": ["p1", "c4"]})),
            422,
            Some("outputs[0]"),
        ),
        json_case(
            "/v1/models",
            model(json!({"restarts": 0})),
            422,
            Some("restarts"),
        ),
        json_case(
            "/v1/models",
            model(json!({"objective": {"type": "cross_validation", "folds": 1}})),
            422,
            Some("objective.folds"),
        ),
        json_case(
            "/v1/models",
            model(json!({"kernel": "foo"})),
            422,
            Some("kernel"),
        ),
        json_case("/v1/models", model(json!({"restart": 3})), 422, None),
        json_case(
            "/v1/datasets",
            json!({"name": "x", "columns": ["a", "a"]}),
            422,
            Some("columns[1]"),
        ),
        json_case(
            "/v1/models",
            model(
                json!({"optimize": false, "hyperparameters": {"c4": {"signal_variance": 1.0, "lengthscales": [1.0, 2.0], "noise_variance": 1e-3}}}),
            ),
            422,
            Some("hyperparameters.c4.lengthscales"),
        ),
        json_case(
            "/v1/models",
            model(
                json!({"hyperparameters": {"c9": {"signal_variance": 1.0, "lengthscales": [1.0], "noise_variance": 1e-3}}}),
            ),
            422,
            Some("hyperparameters.c9"),
        ),
        // Predicting a task the model does not know.
        json_case(
            &predict,
            json!({"task": "999g", "inputs": [[0.1]]}),
            422,
            Some("task"),
        ),
        json_case(
            &format!("/v1/models/{ready}/evaluate"),
            json!({"task": "999g", "observations": [row]}),
            422,
            Some("task"),
        ),
        json_case(
            &format!("/v2/models/{ready}/infer"),
            json!({"parameters": {"task": "999g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [1, 1], "data": [0.1]}]}),
            422,
            None,
        ),
        json_case(
            &format!("/v2/models/{ready}/infer"),
            json!({"parameters": {"task": "0g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [2, 1], "data": [0.1]}]}),
            422,
            None,
        ),
        json_case(
            &format!("/v2/models/{ready}/infer"),
            json!({"parameters": {"task": "0g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [1, 2], "data": [0.1, 0.2]}]}),
            422,
            None,
        ),
        json_case(
            &format!("/v2/models/{ready}/infer"),
            json!({"parameters": {"task": "0g"}, "inputs": [{"name": "x", "datatype": "FP64", "shape": [i64::MAX, 2], "data": [0.1, 0.2]}]}),
            422,
            None,
        ),
        json_case(
            &format!("/v2/models/{ready}/infer"),
            json!({"inputs": [{"name": "x", "datatype": "FP64", "shape": [1, 1], "data": [0.1]}]}),
            422,
            None,
        ),
        // A model not ready.
        json_case(
            &format!("/v1/models/{queued}/predict"),
            json!({"task": "0g", "inputs": [[0.1]]}),
            409,
            None,
        ),
        json_case(
            &format!("/v1/models/{queued}/adapt"),
            json!({"task": "250g", "observations": [row]}),
            409,
            None,
        ),
        // Bodies over the limit; a content type the endpoint does not take.
        raw_case(up, "text/csv", big, 413, None),
        raw_case(up, "text/plain", csv(ok_row), 415, None),
    ]
}
