//! JSON bodies into typed requests: syntax errors are 400s, type errors 422s naming the field's
//! path. The HTTP edge's extractors and the upload use case read every JSON body through here.

use serde::de::DeserializeOwned;

use crate::{CoreError, FieldError};

/// Parses JSON into `T`: syntax errors are 400, type errors 422 naming the field's path.
///
/// Every body of this API is an object; serde would also read a struct from an array of its
/// fields in order (`[[...]]` as `{"observations": [...]}`), which the contract does not allow.
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CoreError> {
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'[') {
        return Err(
            match serde_json::from_slice::<serde::de::IgnoredAny>(bytes) {
                Ok(_) => CoreError::invalid("body", "must be a JSON object"),
                Err(e) => CoreError::Malformed {
                    detail: format!("malformed JSON: {e}"),
                    field: None,
                },
            },
        );
    }
    // A body that parses needs no path: tracking it costs about as much as the parse, on every
    // request. Only a body that fails is read again, with the path, for its error.
    let mut de = serde_json::Deserializer::from_slice(bytes);
    if let Ok(value) = T::deserialize(&mut de)
        && de.end().is_ok()
    {
        return Ok(value);
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = strip_position(&inner.to_string());
        let field = if path == "." { "body".to_owned() } else { path };
        match inner.classify() {
            serde_json::error::Category::Data => {
                CoreError::Invalid(vec![FieldError::new(field, message)])
            }
            // Well-formed JSON whose number (e.g. `1e999`) no f64 holds: a bad value, not bad syntax.
            serde_json::error::Category::Syntax if message.starts_with("number out of range") => {
                CoreError::Invalid(vec![FieldError::new(
                    field,
                    "number out of range (not a finite 64-bit float)",
                )])
            }
            // serde_json reports a value an enum cannot start with (`"kind": null`) as "expected
            // value", a syntax error; but the body is valid JSON, so it is a bad value.
            serde_json::error::Category::Syntax
                if serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok() =>
            {
                CoreError::Invalid(vec![FieldError::new(
                    field,
                    "not one of the values this field takes",
                )])
            }
            _ => CoreError::Malformed {
                detail: format!("malformed JSON: {inner}"),
                field: None,
            },
        }
    })?;
    de.end().map_err(|e| CoreError::Malformed {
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use serde::Deserialize;

    use super::*;

    /// An enum field as the request bodies have them (`AdaptMode`).
    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        NewTask,
        None,
    }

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
        match parse::<Upload>(body) {
            Err(CoreError::Invalid(errors)) => {
                assert_eq!(errors.len(), 1);
                assert_eq!(errors[0].field, "observations[1].values.c4");
                assert!(errors[0].message.contains("out of range"));
            }
            other => panic!("expected a 422, got {other:?}"),
        }
    }

    #[test]
    fn a_body_that_is_an_array_is_a_422_not_a_struct_read_by_position() {
        match parse::<Upload>(br#" [[{"values":{"p1":0.5}}]]"#) {
            Err(CoreError::Invalid(errors)) => assert_eq!(errors[0].field, "body"),
            other => panic!("expected a 422, got {other:?}"),
        }
        assert!(matches!(
            parse::<Upload>(b"[[0"),
            Err(CoreError::Malformed { .. })
        ));
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct WithEnum {
        mode: Mode,
    }

    #[test]
    fn a_value_an_enum_cannot_start_with_is_a_422_naming_its_field() {
        for body in [r#"{"mode": null}"#, r#"{"mode": 5}"#, r#"{"mode": [1]}"#] {
            match parse::<WithEnum>(body.as_bytes()) {
                Err(CoreError::Invalid(errors)) => assert_eq!(errors[0].field, "mode", "{body}"),
                other => panic!("expected a 422 for {body}, got {other:?}"),
            }
        }
        assert!(matches!(
            parse::<WithEnum>(br#"{"mode": nul}"#),
            Err(CoreError::Malformed { .. })
        ));
    }

    #[test]
    fn bad_syntax_stays_a_400() {
        assert!(matches!(
            parse::<Upload>(br#"{"observations":[{"values":{"p1":0.5,}}]}"#),
            Err(CoreError::Malformed { .. })
        ));
    }
}
