//! The one place that turns errors into responses: RFC 9457 problem+json for `/v1` (and every
//! path outside `/v2`), the Open Inference Protocol's `{"error": ...}` for `/v2`. A 5xx body says
//! nothing internal; the detail is logged. The layers (auth, limits, timeout) answer through
//! [`problem`] and [`answer`] too.

use axum::Json;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use mtgp_core::{CoreError, FieldError};
use serde::Serialize;
use utoipa::ToSchema;

/// An RFC 9457 problem.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"type": "https://mtgp.dev/problems/validation", "title": "Invalid request", "status": 422, "detail": "1 field is invalid", "errors": [{"field": "inputs[0]", "message": "unknown column \"p9\""}]}))]
pub struct Problem {
    /// A URI naming the kind of problem.
    #[serde(rename = "type")]
    pub kind: String,
    /// Short summary of the kind.
    pub title: String,
    /// The HTTP status.
    pub status: u16,
    /// What happened here.
    pub detail: String,
    /// The invalid fields (validation problems).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldError>,
}

/// An Open Inference Protocol error: `{"error": "..."}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"error": "the model does not know task \"999g\""}))]
pub struct OipErrorBody {
    /// What went wrong.
    pub error: String,
}

/// Whether `path` is under the Open Inference Protocol's `/v2`, whose errors are `{"error"}`.
pub fn is_oip(path: &str) -> bool {
    path == "/v2" || path.starts_with("/v2/")
}

/// A problem+json response of `kind` (`https://mtgp.dev/problems/<kind>`).
pub fn problem(
    status: StatusCode,
    kind: &str,
    title: &str,
    detail: String,
    errors: Vec<FieldError>,
) -> Response {
    let body = Problem {
        kind: format!("https://mtgp.dev/problems/{kind}"),
        title: title.into(),
        status: status.as_u16(),
        detail,
        errors,
    };
    let mut response = (status, Json(body)).into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/problem+json"),
    );
    response
}

/// The answer a shared layer gives on a path under `/v2` (`oip`, [`is_oip`]): `{"error":
/// detail}`; elsewhere, a problem.
pub fn answer(
    oip: bool,
    status: StatusCode,
    kind: &str,
    title: &str,
    detail: String,
    errors: Vec<FieldError>,
) -> Response {
    if oip {
        return (status, Json(OipErrorBody { error: detail })).into_response();
    }
    problem(status, kind, title, detail, errors)
}

/// How long a client should wait before retrying a request the database could not serve.
pub const UNAVAILABLE_RETRY_AFTER_SECS: u32 = 2;

/// Adds `Retry-After` to a 503 (whatever answered it).
fn with_retry_after(status: StatusCode, mut response: Response) -> Response {
    if status == StatusCode::SERVICE_UNAVAILABLE {
        response.headers_mut().insert(
            header::RETRY_AFTER,
            HeaderValue::from(UNAVAILABLE_RETRY_AFTER_SECS),
        );
    }
    response
}

/// An error of any handler: a use case's, or the HTTP edge's own.
#[derive(Debug)]
pub enum ApiError {
    /// What a use case failed with.
    Core(CoreError),
    /// A body over the limit (413).
    TooLarge,
}

impl<E: Into<CoreError>> From<E> for ApiError {
    fn from(e: E) -> Self {
        ApiError::Core(e.into())
    }
}

/// Status, problem kind, title and detail of an error (5xx details are logged, not returned).
fn classify(e: &ApiError) -> (StatusCode, &'static str, &'static str, String) {
    use CoreError as C;
    let core = match e {
        ApiError::TooLarge => {
            return (
                StatusCode::PAYLOAD_TOO_LARGE,
                "too-large",
                "Request body too large",
                "the request body is larger than the limit".into(),
            );
        }
        ApiError::Core(core) => core,
    };
    match core {
        C::Malformed { .. } => (
            StatusCode::BAD_REQUEST,
            "malformed",
            "Malformed request",
            core.to_string(),
        ),
        C::NotFound(_) => (
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            core.to_string(),
        ),
        C::Conflict(_) => (
            StatusCode::CONFLICT,
            "conflict",
            "Conflict",
            core.to_string(),
        ),
        C::NotReady { .. } => (
            StatusCode::CONFLICT,
            "not-ready",
            "Model not ready",
            core.to_string(),
        ),
        C::Invalid(errors) => (
            StatusCode::UNPROCESSABLE_ENTITY,
            "validation",
            "Invalid request",
            match errors.as_slice() {
                [one] => format!("{}: {}", one.field, one.message),
                many => format!("{} fields are invalid", many.len()),
            },
        ),
        C::UnsupportedMediaType(_) => (
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-media-type",
            "Unsupported media type",
            core.to_string(),
        ),
        C::Unavailable(why) => {
            tracing::warn!(error = %why, "database unavailable");
            (
                StatusCode::SERVICE_UNAVAILABLE,
                "unavailable",
                "Service unavailable",
                "the database is out of reach; retry later".into(),
            )
        }
        C::Internal(inner) => {
            tracing::error!(error = %format!("{inner:#}"), "internal error");
            (
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "Internal error",
                "the server failed to answer; see its log".into(),
            )
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, kind, title, detail) = classify(&self);
        let errors = match self {
            ApiError::Core(CoreError::Invalid(errors)) => errors,
            ApiError::Core(CoreError::Malformed {
                field: Some(field),
                detail,
            }) => vec![FieldError::new(field, detail)],
            _ => vec![],
        };
        with_retry_after(status, problem(status, kind, title, detail, errors))
    }
}

/// An error of a `/v2` handler.
#[derive(Debug)]
pub struct OipError(pub ApiError);

impl<E: Into<ApiError>> From<E> for OipError {
    fn from(e: E) -> Self {
        OipError(e.into())
    }
}

impl IntoResponse for OipError {
    fn into_response(self) -> Response {
        let (status, _, _, detail) = classify(&self.0);
        with_retry_after(
            status,
            (status, Json(OipErrorBody { error: detail })).into_response(),
        )
    }
}

/// 404 for unknown paths, as a problem.
pub async fn not_found() -> ApiError {
    ApiError::Core(CoreError::NotFound("route".into()))
}

/// 405 for a known path with another method, as a problem.
pub async fn method_not_allowed() -> Response {
    problem(
        StatusCode::METHOD_NOT_ALLOWED,
        "method-not-allowed",
        "Method not allowed",
        "this path does not take that method".into(),
        vec![],
    )
}

/// What a `/v1` handler returns.
pub type ApiResult<T> = Result<T, ApiError>;
