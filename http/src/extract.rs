//! Extractors that own their rejections: malformed input gets our problem+json (or, under `/v2`,
//! `{"error"}`) naming the field, never axum's plain-text default.

use std::borrow::Cow;

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{header, request::Parts};
use mtgp_core::datasets::is_json;
use mtgp_core::{CoreError, json};
use serde::de::DeserializeOwned;

use super::error::{ApiError, OipError};
use super::request_body::{self, ReadError};

/// The whole body: 413 past the limit (`request_body`), 400 for one that could not be read.
async fn read_body(req: Request) -> Result<Bytes, ApiError> {
    request_body::read(req.into_body())
        .await
        .map_err(|e| match e {
            ReadError::TooLarge => ApiError::TooLarge,
            ReadError::Failed(e) => ApiError::Core(CoreError::Malformed {
                detail: format!("Failed to buffer the request body: {e}"),
                field: None,
            }),
        })
}

/// The media type of a request, lower-cased, without parameters (borrowed from the header when
/// it is lower-case already, as clients send it).
fn media_type(headers: &axum::http::HeaderMap) -> Cow<'_, str> {
    let media = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map_or("", |v| {
            v.split_once(';').map_or(v, |(media, _)| media).trim()
        });
    if media.bytes().any(|b| b.is_ascii_uppercase()) {
        Cow::Owned(media.to_ascii_lowercase())
    } else {
        Cow::Borrowed(media)
    }
}

/// A body of any media type, for the use cases that read several (uploads take CSV too).
pub struct Body {
    /// Lower-cased, without parameters (empty when the request names none).
    pub media_type: String,
    /// The body.
    pub bytes: Bytes,
}

impl<S: Send + Sync> FromRequest<S> for Body {
    type Rejection = ApiError;

    async fn from_request(req: Request, _: &S) -> Result<Self, ApiError> {
        let media_type = media_type(req.headers()).into_owned();
        let bytes = read_body(req).await?;
        Ok(Body { media_type, bytes })
    }
}

/// A JSON body.
pub struct Json<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Json<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, _: &S) -> Result<Self, ApiError> {
        let media = media_type(req.headers());
        if !is_json(&media) {
            return Err(ApiError::Core(CoreError::UnsupportedMediaType(
                media.into_owned(),
            )));
        }
        let bytes = read_body(req).await?;
        Ok(Json(json::parse(&bytes)?))
    }
}

/// A JSON body of an Open Inference Protocol request: read whatever its media type (inference
/// clients do not all send one), refused as `{"error"}`.
pub struct OipJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for OipJson<T> {
    type Rejection = OipError;

    async fn from_request(req: Request, _: &S) -> Result<Self, OipError> {
        let bytes = read_body(req).await?;
        Ok(OipJson(json::parse(&bytes)?))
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
                ApiError::Core(CoreError::invalid(field, e.into_inner().to_string()))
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
                ApiError::Core(CoreError::Malformed {
                    detail: r.body_text(),
                    field: Some("path".into()),
                })
            })
    }
}
