//! What a dataset, task or column name may be, and what task attributes may hold.

use serde_json::{Map, Value};

use crate::FieldError;

/// Longest name accepted.
const MAX_NAME: usize = 100;

/// Why `name` is not a valid dataset, task or column name, if it is not.
pub fn name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("must not be empty")
    } else if name.len() > MAX_NAME {
        Some("must be at most 100 characters")
    } else if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        Some("may contain only letters, digits, '.', '_' and '-'")
    } else {
        None
    }
}

/// Task attributes must be numbers, strings or booleans (so `descriptors` can use the numbers).
pub fn attribute_problems(field: &str, attributes: &Map<String, Value>) -> Vec<FieldError> {
    attributes
        .iter()
        .filter(|(_, v)| match v {
            Value::Number(n) => n.as_f64().is_none_or(|x| !x.is_finite()),
            Value::String(_) | Value::Bool(_) => false,
            _ => true,
        })
        .map(|(k, _)| {
            FieldError::new(
                format!("{field}.{k}"),
                "must be a number, string or boolean",
            )
        })
        .collect()
}
