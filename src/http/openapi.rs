//! The OpenAPI 3.1 document, generated from the handlers' annotations. `openapi/openapi.json` is
//! this document; a test fails when the two differ (`MTGP_WRITE_OPENAPI=1` rewrites the file, as
//! does `mtgp openapi`).

use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

use super::error::{OipErrorBody, Problem};
use crate::service::{FieldError, Service};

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
pub fn routes() -> OpenApiRouter<Service> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(super::health::router())
        .merge(super::datasets::router())
        .merge(super::models::router())
        .merge(super::oip::router())
        .merge(super::dashboard::router())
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
