//! The one place that turns errors into responses: RFC 9457 problem+json for `/v1`, and the Open
//! Inference Protocol's `{"error": ...}` for `/v2`. A 5xx body says nothing internal; the detail is
//! logged.

use axum::Json;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

use crate::service::{FieldError, ServiceError};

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

/// An error of any handler.
#[derive(Debug)]
pub struct ApiError(pub ServiceError);

impl<E: Into<ServiceError>> From<E> for ApiError {
    fn from(e: E) -> Self {
        ApiError(e.into())
    }
}

/// Status, problem kind, title and detail of an error (5xx details are logged, not returned).
fn classify(e: &ServiceError) -> (StatusCode, &'static str, &'static str, String) {
    use ServiceError as S;
    match e {
        S::Malformed { .. } => (
            StatusCode::BAD_REQUEST,
            "malformed",
            "Malformed request",
            e.to_string(),
        ),
        S::NotFound(_) => (
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            e.to_string(),
        ),
        S::Conflict(_) => (StatusCode::CONFLICT, "conflict", "Conflict", e.to_string()),
        S::NotReady { .. } => (
            StatusCode::CONFLICT,
            "not-ready",
            "Model not ready",
            e.to_string(),
        ),
        S::Invalid(errors) => (
            StatusCode::UNPROCESSABLE_ENTITY,
            "validation",
            "Invalid request",
            match errors.as_slice() {
                [one] => format!("{}: {}", one.field, one.message),
                many => format!("{} fields are invalid", many.len()),
            },
        ),
        S::TooLarge => (
            StatusCode::PAYLOAD_TOO_LARGE,
            "too-large",
            "Request body too large",
            e.to_string(),
        ),
        S::UnsupportedMediaType(_) => (
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-media-type",
            "Unsupported media type",
            e.to_string(),
        ),
        S::Internal(inner) => {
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
        let (status, kind, title, detail) = classify(&self.0);
        let errors = match self.0 {
            ServiceError::Invalid(errors) => errors,
            ServiceError::Malformed {
                field: Some(field),
                detail,
            } => vec![FieldError::new(field, detail)],
            _ => vec![],
        };
        let problem = Problem {
            kind: format!("https://mtgp.dev/problems/{kind}"),
            title: title.into(),
            status: status.as_u16(),
            detail,
            errors,
        };
        let mut response = (status, Json(problem)).into_response();
        response.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        response
    }
}

/// An Open Inference Protocol error: `{"error": "..."}`.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(example = json!({"error": "the model does not know task \"999g\""}))]
pub struct OipErrorBody {
    /// What went wrong.
    pub error: String,
}

/// An error of a `/v2` handler.
#[derive(Debug)]
pub struct OipError(pub ServiceError);

impl<E: Into<ServiceError>> From<E> for OipError {
    fn from(e: E) -> Self {
        OipError(e.into())
    }
}

impl IntoResponse for OipError {
    fn into_response(self) -> Response {
        let (status, _, _, detail) = classify(&self.0);
        (status, Json(OipErrorBody { error: detail })).into_response()
    }
}

/// 404 for unknown paths, as a problem.
pub async fn not_found() -> ApiError {
    ApiError(ServiceError::NotFound("route".into()))
}

/// 405 for a known path with another method, as a problem.
pub async fn method_not_allowed() -> Response {
    let problem = Problem {
        kind: "https://mtgp.dev/problems/method-not-allowed".into(),
        title: "Method not allowed".into(),
        status: 405,
        detail: "this path does not take that method".into(),
        errors: vec![],
    };
    let mut response = (StatusCode::METHOD_NOT_ALLOWED, Json(problem)).into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/problem+json"),
    );
    response
}

/// What a `/v1` handler returns.
pub type ApiResult<T> = Result<T, ApiError>;
