//! The OpenAPI 3.1 document, generated from the handlers' annotations. `openapi/openapi.json` is
//! this document; a test fails when the two differ (`MTGP_WRITE_OPENAPI=1` rewrites the file, as
//! does `mtgp openapi`).

use utoipa::OpenApi;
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
        (name = "models", description = "Training, prediction, adaptation, evaluation"),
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
    router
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
    let mut json = doc
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    json.push('\n');
    json
}
