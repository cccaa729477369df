//! The authentication part of the OpenAPI document: the `bearer` scheme, each operation's scope
//! (OpenAPI 3.1 lets a non-OAuth requirement list roles; here `read` or `write`), and the 401/403
//! answers. An empty alternative (`{}`) in every requirement says the token is optional, since
//! `--auth off` needs none; the open paths of the default configuration carry no requirement.

use serde_json::json;
use utoipa::openapi::path::Operation;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{Content, OpenApi, Ref, RefOr, Response};

use mtgp_core::tokens::Scope;

use super::{DEFAULT_OPEN_PATHS, is_open, needed_scope, parse_open_paths};
use axum::http::Method;

/// The scheme's name in `components.securitySchemes`.
pub const SCHEME: &str = "bearer";

/// Adds the scheme, the per-operation requirements and the 401/403 responses to `doc`.
pub fn describe(doc: &mut OpenApi) {
    let open = parse_open_paths(DEFAULT_OPEN_PATHS);
    let components = doc.components.get_or_insert_with(Default::default);
    components.add_security_scheme(
        SCHEME,
        SecurityScheme::Http(
            HttpBuilder::new()
                .scheme(HttpAuthScheme::Bearer)
                .bearer_format("mtgp_<64 hex digits>")
                .description(Some(
                    "A token from `mtgp token create --scope read|write`. `serve --auth writes` \
                     needs a `write` token for changes; `--auth required` also a `read` token \
                     for reads (`write` implies `read`); `--auth off` needs none.",
                ))
                .build(),
        ),
    );
    for (name, problem, schema, message) in [
        (
            "Unauthorized",
            true,
            "Problem",
            "the bearer token is unknown or revoked",
        ),
        (
            "Forbidden",
            true,
            "Problem",
            "the bearer token lacks the write scope this request needs",
        ),
        (
            "OipUnauthorized",
            false,
            "OipErrorBody",
            "the bearer token is unknown or revoked",
        ),
        (
            "OipForbidden",
            false,
            "OipErrorBody",
            "the bearer token lacks the write scope this request needs",
        ),
    ] {
        let forbidden = name.ends_with("Forbidden");
        let (content_type, example) = if problem {
            let status = if forbidden { 403 } else { 401 };
            let title = if forbidden {
                "Forbidden"
            } else {
                "Unauthorized"
            };
            let kind = title.to_lowercase();
            (
                "application/problem+json",
                json!({"type": format!("https://mtgp.dev/problems/{kind}"), "title": title,
                       "status": status, "detail": message}),
            )
        } else {
            ("application/json", json!({"error": message}))
        };
        let mut content = Content::new(Some(Ref::from_schema_name(schema)));
        content.example = Some(example);
        let mut response = Response::new(if forbidden {
            "The bearer token lacks the scope this request needs"
        } else {
            "No bearer token, or an unknown or revoked one (`WWW-Authenticate: Bearer`)"
        });
        response.content.insert(content_type.into(), content.into());
        components.responses.insert(name.into(), response.into());
    }

    for (path, item) in doc.paths.paths.iter_mut() {
        if is_open(&open, path) {
            continue;
        }
        let oip = crate::error::is_oip(path);
        let operations = [
            (Method::GET, &mut item.get),
            (Method::PUT, &mut item.put),
            (Method::POST, &mut item.post),
            (Method::DELETE, &mut item.delete),
            (Method::PATCH, &mut item.patch),
            (Method::HEAD, &mut item.head),
            (Method::OPTIONS, &mut item.options),
        ];
        for (method, operation) in operations {
            if let Some(operation) = operation {
                require(operation, &method, path, oip);
            }
        }
    }
}

/// One operation's requirement and refusals.
fn require(operation: &mut Operation, method: &Method, path: &str, oip: bool) {
    let scope = needed_scope(method, Some(path));
    operation.security = Some(vec![
        SecurityRequirement::new(SCHEME, [scope.as_str()]),
        SecurityRequirement::default(),
    ]);
    let prefix = if oip { "Oip" } else { "" };
    let responses = &mut operation.responses.responses;
    responses.insert(
        "401".into(),
        RefOr::Ref(Ref::from_response_name(format!("{prefix}Unauthorized"))),
    );
    // Every valid token carries `read`, so only a change can be forbidden.
    if scope == Scope::Write {
        responses.insert(
            "403".into(),
            RefOr::Ref(Ref::from_response_name(format!("{prefix}Forbidden"))),
        );
    }
}
