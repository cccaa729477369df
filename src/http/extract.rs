//! Extractors that own their rejections: malformed input gets our problem+json naming the field,
//! never axum's plain-text default.

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{StatusCode, header, request::Parts};
use serde::de::DeserializeOwned;

use super::error::ApiError;
use crate::service::{FieldError, ServiceError};

/// A JSON body.
pub struct Json<T>(pub T);

/// 413 for a body over the limit, 400 for one that could not be read.
pub fn bytes_rejection(r: BytesRejection) -> ServiceError {
    if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ServiceError::TooLarge
    } else {
        ServiceError::Malformed {
            detail: r.body_text(),
            field: None,
        }
    }
}

/// The media type of a request, lower-cased, without parameters.
pub fn media_type(parts: &axum::http::HeaderMap) -> String {
    parts
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .map(|v| v.trim().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Whether a media type is JSON (`application/json`, `application/*+json`).
pub fn is_json(media: &str) -> bool {
    media == "application/json" || (media.starts_with("application/") && media.ends_with("+json"))
}

/// Parses JSON into `T`: syntax errors are 400, type errors 422 naming the field's path.
///
/// Every body of this API is an object; serde would also read a struct from an array of its
/// fields in order (`[[...]]` as `{"observations": [...]}`), which the contract does not allow.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ServiceError> {
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'[') {
        return Err(
            match serde_json::from_slice::<serde::de::IgnoredAny>(bytes) {
                Ok(_) => ServiceError::invalid("body", "must be a JSON object"),
                Err(e) => ServiceError::Malformed {
                    detail: format!("malformed JSON: {e}"),
                    field: None,
                },
            },
        );
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = strip_position(&inner.to_string());
        let field = if path == "." { "body".to_owned() } else { path };
        match inner.classify() {
            serde_json::error::Category::Data => {
                ServiceError::Invalid(vec![FieldError::new(field, message)])
            }
            // Well-formed JSON whose number (e.g. `1e999`) no f64 holds: a bad value, not bad syntax.
            serde_json::error::Category::Syntax if message.starts_with("number out of range") => {
                ServiceError::Invalid(vec![FieldError::new(
                    field,
                    "number out of range (not a finite 64-bit float)",
                )])
            }
            // serde_json reports a value an enum cannot start with (`"kind": null`) as "expected
            // value", a syntax error; but the body is valid JSON, so it is a bad value.
            serde_json::error::Category::Syntax
                if serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok() =>
            {
                ServiceError::Invalid(vec![FieldError::new(
                    field,
                    "not one of the values this field takes",
                )])
            }
            _ => ServiceError::Malformed {
                detail: format!("malformed JSON: {inner}"),
                field: None,
            },
        }
    })?;
    de.end().map_err(|e| ServiceError::Malformed {
        detail: format!("malformed JSON: {e}"),
        field: None,
    })?;
    Ok(value)
}

/// serde_json's messages end in " at line L column C", which means nothing to an API client.
fn strip_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_owned(),
        None => message.to_owned(),
    }
}

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Json<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let media = media_type(req.headers());
        if !is_json(&media) {
            return Err(ApiError(ServiceError::UnsupportedMediaType(media)));
        }
        let bytes = Bytes::from_request(req, state)
            .await
            .map_err(bytes_rejection)?;
        Ok(Json(parse_json(&bytes)?))
    }
}

/// A query string.
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        let query = parts.uri.query().unwrap_or_default();
        let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
        serde_path_to_error::deserialize(de)
            .map(Query)
            .map_err(|e| {
                let path = e.path().to_string();
                let field = if path == "." {
                    "query".to_owned()
                } else {
                    path
                };
                ApiError(ServiceError::invalid(field, e.into_inner().to_string()))
            })
    }
}

/// Path parameters.
pub struct Path<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for Path<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| Path(p.0))
            .map_err(|r| {
                ApiError(ServiceError::Malformed {
                    detail: r.body_text(),
                    field: Some("path".into()),
                })
            })
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use serde::Deserialize;

    use super::*;
    use crate::service::types::AdaptMode;

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Upload {
        observations: Vec<Row>,
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Row {
        values: BTreeMap<String, serde_json::Value>,
    }

    #[test]
    fn an_out_of_range_number_is_a_422_naming_its_field() {
        let body = br#"{"observations":[{"values":{"p1":0.5}},{"values":{"p1":0.5,"c4":1e999}}]}"#;
        match parse_json::<Upload>(body) {
            Err(ServiceError::Invalid(errors)) => {
                assert_eq!(errors.len(), 1);
                assert_eq!(errors[0].field, "observations[1].values.c4");
                assert!(errors[0].message.contains("out of range"));
            }
            other => panic!("expected a 422, got {other:?}"),
        }
    }

    #[test]
    fn a_body_that_is_an_array_is_a_422_not_a_struct_read_by_position() {
        match parse_json::<Upload>(br#" [[{"values":{"p1":0.5}}]]"#) {
            Err(ServiceError::Invalid(errors)) => assert_eq!(errors[0].field, "body"),
            other => panic!("expected a 422, got {other:?}"),
        }
        assert!(matches!(
            parse_json::<Upload>(b"[[0"),
            Err(ServiceError::Malformed { .. })
        ));
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct WithEnum {
        mode: AdaptMode,
    }

    #[test]
    fn a_value_an_enum_cannot_start_with_is_a_422_naming_its_field() {
        for body in [r#"{"mode": null}"#, r#"{"mode": 5}"#, r#"{"mode": [1]}"#] {
            match parse_json::<WithEnum>(body.as_bytes()) {
                Err(ServiceError::Invalid(errors)) => assert_eq!(errors[0].field, "mode", "{body}"),
                other => panic!("expected a 422 for {body}, got {other:?}"),
            }
        }
        assert!(matches!(
            parse_json::<WithEnum>(br#"{"mode": nul}"#),
            Err(ServiceError::Malformed { .. })
        ));
    }

    #[test]
    fn bad_syntax_stays_a_400() {
        assert!(matches!(
            parse_json::<Upload>(br#"{"observations":[{"values":{"p1":0.5,}}]}"#),
            Err(ServiceError::Malformed { .. })
        ));
    }
}
