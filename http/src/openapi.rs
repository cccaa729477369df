//! The OpenAPI 3.1 document, generated from the handlers' annotations. `openapi/openapi.json` is
//! this document; a test fails when the two differ (`MTGP_WRITE_OPENAPI=1` rewrites the file, as
//! does `mtgp openapi`).

use utoipa::OpenApi;
use utoipa::openapi::link::LinkBuilder;
use utoipa::openapi::path::{Operation, ParameterIn, PathItem};
use utoipa::openapi::{Content, Ref, RefOr, ResponseBuilder};
use utoipa_axum::router::OpenApiRouter;

use mtgp_core::FieldError;

use super::AppState;
use super::error::{OipErrorBody, Problem};

#[derive(OpenApi)]
#[openapi(
    info(
        title = "mtgp",
        description = "Multi-task Gaussian process models of a compliant robot: datasets of loads (tasks), \
                       training jobs, predictions with variances, fast adaptation to a new load.",
        license(name = "MIT OR Apache-2.0")
    ),
    components(schemas(Problem, FieldError, OipErrorBody)),
    tags(
        (name = "datasets", description = "Datasets, tasks (loads) and observations"),
        (name = "models", description = "Training, prediction, adaptation, evaluation, suggestions"),
        (name = "oip", description = "Open Inference Protocol (KServe V2) view"),
        (name = "health", description = "Liveness, readiness, metrics"),
        (name = "dashboard", description = "The dashboard page, SVG plots of a model, its progress events")
    )
)]
struct ApiDoc;

/// Every documented route with the document describing them.
pub fn routes() -> OpenApiRouter<AppState> {
    let mut router = OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(super::health::router())
        .merge(super::datasets::router())
        .merge(super::models::router())
        .merge(super::oip::router())
        .merge(super::dashboard::router());
    complete_error_responses(router.get_openapi_mut());
    link_created_resources(router.get_openapi_mut());
    router
}

/// A dataset, task or column name (`mtgp-core`'s `names`).
const NAME: &str = "^[A-Za-z0-9._-]+$";
/// A name shaped like an id (a UUID), which a dataset's name must not be.
/// The forms `uuid::Uuid::parse_str` takes that a name can have: hyphenated, or 32 digits.
const UUID: &str = "^([0-9A-Fa-f]{8}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{4}-[0-9A-Fa-f]{12}|[0-9A-Fa-f]{32})$";

/// Puts into the schemas every rule of the request checks that does not depend on what is stored
/// (the checks themselves are `mtgp-core`'s; the document only states them): names' pattern and
/// length, non-empty and distinct columns, one input tensor and the task on `/v2` infer.
fn state_rules(v: &mut serde_json::Value) {
    let name =
        serde_json::json!({"type": "string", "minLength": 1, "maxLength": 100, "pattern": NAME});
    let with = |base: &serde_json::Value, extra: serde_json::Value| {
        let mut out = base.clone();
        if let (Some(o), Some(e)) = (out.as_object_mut(), extra.as_object()) {
            o.extend(e.clone());
        }
        out
    };
    let schemas = &mut v["components"]["schemas"];
    let mut set = |schema: &str, property: &str, rule: serde_json::Value| {
        let target = &mut schemas[schema]["properties"][property];
        if let (Some(t), Some(r)) = (target.as_object_mut(), rule.as_object()) {
            t.extend(r.clone());
        }
    };
    set(
        "CreateDataset",
        "name",
        with(&name, serde_json::json!({"not": {"pattern": UUID}})),
    );
    set(
        "CreateDataset",
        "columns",
        serde_json::json!({"minItems": 1, "uniqueItems": true,
            "items": with(&name, serde_json::json!({"not": {"const": "task"}}))}),
    );
    for (schema, property) in [
        ("CreateTask", "name"),
        ("ObservationIn", "task"),
        ("AdaptRequest", "task"),
        ("PredictRequest", "task"),
        ("EvaluateRequest", "task"),
        ("SuggestRequest", "task"),
    ] {
        set(schema, property, name.clone());
    }
    for property in ["inputs", "outputs"] {
        set(
            "ModelConfig",
            property,
            serde_json::json!({"minItems": 1, "uniqueItems": true, "items": name.clone()}),
        );
    }
    set("SuggestRequest", "count", serde_json::json!({"minimum": 1}));
    set("SuggestRequest", "grid", serde_json::json!({"minimum": 1}));
    set(
        "SuggestRequest",
        "candidates",
        serde_json::json!({"minItems": 1}),
    );
    set(
        "SuggestRequest",
        "outputs",
        serde_json::json!({"minItems": 1, "uniqueItems": true}),
    );
    set(
        "ModelConfig",
        "dataset",
        serde_json::json!({"minLength": 1}),
    );
    // The task: in the request's parameters when it has any (else in its one tensor's). A union
    // of the two forms would be exact, but client generators mistake it for two request types.
    set(
        "InferRequest",
        "parameters",
        serde_json::json!({"required": ["task"],
            "properties": {"task": {"type": "string", "minLength": 1}}}),
    );
    set(
        "InferRequest",
        "inputs",
        serde_json::json!({"minItems": 1, "maxItems": 1}),
    );
    // Query parameters naming a task.
    if let Some(paths) = v["paths"].as_object_mut() {
        for item in paths.values_mut() {
            for op in item
                .as_object_mut()
                .into_iter()
                .flat_map(|o| o.values_mut())
            {
                let parameters = op.get_mut("parameters").and_then(|p| p.as_array_mut());
                for p in parameters.into_iter().flatten() {
                    if p["name"] == "task" && p["in"] == "query" {
                        let schema = &mut p["schema"];
                        if schema["type"] == "array" {
                            schema["items"] = name.clone();
                        } else {
                            schema["minLength"] = 1.into();
                            schema["pattern"] = NAME.into();
                        }
                    }
                }
            }
        }
    }
}

/// The document as served: pretty JSON with the rules of [`state_rules`] (which utoipa's types
/// cannot all hold, so they are added to the JSON).
pub fn json(doc: &utoipa::openapi::OpenApi) -> String {
    let mut v = match serde_json::to_value(doc) {
        Ok(v) => v,
        Err(e) => return format!("{{\"error\": \"{e}\"}}"),
    };
    state_rules(&mut v);
    serde_json::to_string_pretty(&v).unwrap_or_default()
}

/// The operations that create a resource, the answers that carry it, and the path parameter
/// that names it elsewhere. (Lists are not linked: an empty one names nothing.)
const CREATORS: [(&str, &[&str], &str); 3] = [
    ("/v1/datasets", &["201"], "dataset"),
    ("/v1/models", &["202"], "id"),
    ("/v1/models/{id}/adapt", &["201", "202"], "id"),
];

/// OpenAPI links from each answer that creates a dataset or a model to every operation taking its
/// id (`$response.body#/id`), so a client or a contract tester can follow them from a created
/// resource instead of guessing ids.
pub fn link_created_resources(doc: &mut utoipa::openapi::OpenApi) {
    let mut takers: Vec<(String, String)> = Vec::new();
    for (path, item) in doc.paths.paths.iter_mut() {
        for op in operations(item) {
            for (_, _, param) in CREATORS {
                if path.contains(&format!("{{{param}}}"))
                    && let Some(id) = &op.operation_id
                    && !takers.contains(&(param.to_string(), id.clone()))
                {
                    takers.push((param.to_string(), id.clone()));
                }
            }
        }
    }
    for (path, statuses, param) in CREATORS {
        let Some(op) = doc.paths.paths.get_mut(path).and_then(|i| i.post.as_mut()) else {
            continue;
        };
        for status in statuses {
            let Some(RefOr::T(response)) = op.responses.responses.get_mut(*status) else {
                continue;
            };
            for (_, taker) in takers.iter().filter(|(p, _)| p == param) {
                let link = LinkBuilder::new()
                    .operation_id(taker.clone())
                    .parameter(param, "$response.body#/id")
                    .description(format!("`{param}` of `{taker}` is this answer's `id`"))
                    .build();
                response.links.insert(taker.clone(), link.into());
            }
        }
    }
}

const PROBLEM: &str = "#/components/schemas/Problem";
const PROBLEM_JSON: &str = "application/problem+json";

/// Completes every operation with the errors the shared layers and extractors answer (so a
/// handler's annotation lists only its own), and gives problem bodies their media type.
///
/// * every operation: 408 (the request timeout layer, `http/timeout.rs`);
/// * a request body: 400 (unparsable), 413 (over the body limit), 415 (not JSON; `/v1`), 422;
/// * a path parameter: 400 (not decodable), 404;
/// * a query parameter: 422 (unknown or mistyped, `extract::Query`).
///
/// Every response whose body is a [`Problem`] is `application/problem+json`, as `http/error.rs` sends it.
pub fn complete_error_responses(doc: &mut utoipa::openapi::OpenApi) {
    for (path, item) in doc.paths.paths.iter_mut() {
        let oip = path.starts_with("/v2");
        for op in operations(item) {
            let has_in = |place: ParameterIn| {
                op.parameters.iter().flatten().any(|p| match p {
                    RefOr::T(p) => p.parameter_in == place,
                    RefOr::Ref(_) => false,
                })
            };
            let (query, path_param) = (has_in(ParameterIn::Query), has_in(ParameterIn::Path));
            let body = op.request_body.is_some();
            // `problem`: answered by a shared layer or extractor, so problem+json even on `/v2`.
            let mut add = |status: &str, description: &str, problem: bool| {
                let (media, schema) = if oip && !problem {
                    ("application/json", "#/components/schemas/OipErrorBody")
                } else {
                    (PROBLEM_JSON, PROBLEM)
                };
                let response = op
                    .responses
                    .responses
                    .entry(status.to_owned())
                    .or_insert_with(|| {
                        ResponseBuilder::new()
                            .description(description)
                            .build()
                            .into()
                    });
                if let RefOr::T(r) = response
                    && !r.content.contains_key(media)
                    && !(media == PROBLEM_JSON && is_problem(r.content.get("application/json")))
                {
                    r.content.insert(
                        media.to_owned(),
                        Content::new(Some(Ref::new(schema))).into(),
                    );
                }
            };
            add(
                "408",
                "the request took longer than the request timeout",
                true,
            );
            if body {
                add("400", "the body does not parse", false);
                add("413", "the body is larger than the body limit", false);
                if !oip {
                    add(
                        "415",
                        "the body is not of a media type this operation takes",
                        false,
                    );
                }
                add(
                    "422",
                    "the body is well-formed but invalid; `errors[]` names the fields",
                    false,
                );
            }
            if path_param {
                add(
                    "400",
                    "a path parameter is not valid percent-encoded UTF-8",
                    true,
                );
                add("404", "not found", false);
            }
            if query {
                add(
                    "422",
                    "a query parameter is unknown or invalid, named in `errors[].field`",
                    true,
                );
            }
            for response in op.responses.responses.values_mut() {
                if let RefOr::T(r) = response
                    && is_problem(r.content.get("application/json"))
                {
                    let content = r.content.shift_remove("application/json");
                    if let Some(content) = content {
                        r.content.insert(PROBLEM_JSON.to_owned(), content);
                    }
                }
            }
        }
    }
}

fn operations(item: &mut PathItem) -> impl Iterator<Item = &mut Operation> {
    [
        &mut item.get,
        &mut item.put,
        &mut item.post,
        &mut item.delete,
        &mut item.patch,
        &mut item.head,
        &mut item.options,
    ]
    .into_iter()
    .filter_map(Option::as_mut)
}

/// Whether a response content is a [`Problem`].
fn is_problem(content: Option<&RefOr<Content>>) -> bool {
    matches!(content, Some(RefOr::T(c)) if matches!(&c.schema, Some(RefOr::Ref(s)) if s.ref_location == PROBLEM))
}

/// The document as pretty JSON with a trailing newline (the form of `openapi/openapi.json`).
pub fn document() -> String {
    let (_, mut doc) = routes().split_for_parts();
    super::auth::openapi::describe(&mut doc);
    let mut json = json(&doc);
    json.push('\n');
    json
}
