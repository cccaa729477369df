//! Generators and writers for the observation-parsing properties (`props.rs`): valid
//! uploads in any column order, their CSV and JSON forms with one edit, and what any outcome of a
//! parse must look like.

use proptest::prelude::*;
use serde_json::{Map, Value, json};

use mtgp_store::observations::NewObservation;

use super::{MAX_ERRORS, parse_json_rows};
use crate::datasets::views::ObservationsUpload;
use crate::json::parse as parse_json;
use crate::{CoreError, FieldError};

/// Distinct column names (never `task`), in a random order.
pub(super) fn columns() -> impl Strategy<Value = Vec<String>> {
    prop::collection::btree_set("[a-z][a-z0-9_]{0,5}", 1..6)
        .prop_map(|s| s.into_iter().filter(|c| c != "task").collect::<Vec<_>>())
        .prop_filter("at least one column", |c| !c.is_empty())
        .prop_shuffle()
}

/// Task names a client may send: identifiers, any printable text (CSV trims the whitespace around
/// a field, so none there), and text with the characters CSV must quote.
pub(super) fn task_name() -> impl Strategy<Value = String> {
    prop_oneof![
        "[A-Za-z0-9._-]{1,8}",
        "\\PC{1,10}".prop_filter("no surrounding whitespace", |s| {
            !s.is_empty() && s.trim() == s
        }),
        "[a-z]{1,3}[,\"\n;'][a-z]{1,3}",
    ]
}

/// Finite floats of every class, with the extremes drawn often.
pub(super) fn finite() -> impl Strategy<Value = f64> {
    use prop::num::f64 as f;
    prop_oneof![
        4 => f::POSITIVE | f::NEGATIVE | f::NORMAL | f::SUBNORMAL | f::ZERO,
        1 => prop::sample::select(vec![
            f64::MAX, f64::MIN, f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 5e-324, -5e-324, 0.0, -0.0,
            1e-12, 1e12, 0.1, 1.0 / 3.0,
        ]),
    ]
}

/// A valid upload: columns in the dataset's order, and rows in that order.
#[derive(Debug, Clone)]
pub(super) struct Upload {
    pub columns: Vec<String>,
    pub rows: Vec<NewObservation>,
    /// The CSV header order: a permutation of `task` and the columns.
    pub order: Vec<usize>,
    /// Per cell: how the number is written (0 `{}`, 1 `{:e}`, 2 `{:?}`) and whether it is padded.
    pub styles: Vec<(u8, bool)>,
}

pub(super) fn upload() -> impl Strategy<Value = Upload> {
    columns().prop_flat_map(|columns| {
        let width = columns.len();
        let row = (task_name(), prop::collection::vec(finite(), width)).prop_map(
            |(task, values): (String, Vec<f64>)| NewObservation {
                task,
                values: values.into_iter().map(Some).collect(),
            },
        );
        (
            Just(columns),
            prop::collection::vec(row, 1..12),
            Just((0..=width).collect::<Vec<_>>()).prop_shuffle(),
            prop::collection::vec((0u8..3, any::<bool>()), 12 * (width + 1)),
        )
            .prop_map(|(columns, rows, order, styles)| Upload {
                columns,
                rows,
                order,
                styles,
            })
    })
}

pub(super) fn write_number(x: f64, (style, pad): (u8, bool)) -> String {
    let s = match style {
        0 => format!("{x}"),
        1 => format!("{x:e}"),
        _ => format!("{x:?}"),
    };
    if pad { format!("  {s} ") } else { s }
}

/// A CSV in `order`: header line 1, then one record per row. `cell(row, column)` may replace a
/// value's text; `extra`/`missing` add or drop a column. Returns the bytes and, per row, the
/// line its record starts on (counted from the bytes written, so quoted newlines count).
pub(super) fn write_csv(
    u: &Upload,
    cell: &dyn Fn(usize, usize) -> Option<String>,
    header_edit: &dyn Fn(&mut Vec<String>),
    row_edit: &dyn Fn(usize, &mut Vec<String>),
) -> (Vec<u8>, Vec<u64>) {
    let name = |k: usize| {
        if k == 0 {
            "task".to_owned()
        } else {
            u.columns[k - 1].clone()
        }
    };
    let mut header: Vec<String> = u.order.iter().map(|&k| name(k)).collect();
    header_edit(&mut header);
    let mut w = csv::WriterBuilder::new().flexible(true).from_writer(vec![]);
    w.write_record(&header).unwrap();
    w.flush().unwrap();
    let mut lines = Vec::new();
    for (r, row) in u.rows.iter().enumerate() {
        let written = w.get_ref();
        lines.push(1 + written.iter().filter(|&&b| b == b'\n').count() as u64);
        let mut fields: Vec<String> = u
            .order
            .iter()
            .map(|&k| match k {
                0 => row.task.clone(),
                k => cell(r, k - 1).unwrap_or_else(|| {
                    write_number(
                        row.values[k - 1].expect("generated rows are whole"),
                        u.styles[(r * 7 + k) % u.styles.len()],
                    )
                }),
            })
            .collect();
        row_edit(r, &mut fields);
        w.write_record(&fields).unwrap();
        w.flush().unwrap();
    }
    (w.into_inner().unwrap(), lines)
}

pub(super) fn plain_csv(u: &Upload) -> (Vec<u8>, Vec<u64>) {
    write_csv(u, &|_, _| None, &|_| {}, &|_, _| {})
}

/// The upload as a JSON body; `edit(row index, row object)` may change a row.
pub(super) fn json_body(u: &Upload, edit: &dyn Fn(usize, &mut Map<String, Value>)) -> Vec<u8> {
    let rows: Vec<Value> = u
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let values: Map<String, Value> = u
                .columns
                .iter()
                .zip(&r.values)
                .map(|(c, &x)| (c.clone(), json!(x)))
                .collect();
            let mut row = Map::new();
            row.insert("task".into(), json!(r.task));
            row.insert("values".into(), Value::Object(values));
            edit(i, &mut row);
            Value::Object(row)
        })
        .collect();
    serde_json::to_vec(&json!({ "observations": rows })).unwrap()
}

pub(super) fn parse_json_upload(
    body: &[u8],
    columns: &[String],
) -> Result<Vec<NewObservation>, CoreError> {
    let upload: ObservationsUpload = parse_json(body)?;
    parse_json_rows(&upload.observations, columns)
}

/// Rows equal bit for bit (so `-0.0` and `0.0` differ, as a stored value would).
pub(super) fn same_rows(a: &[NewObservation], b: &[NewObservation]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.task == y.task
                && x.values.len() == y.values.len()
                && x.values
                    .iter()
                    .zip(&y.values)
                    .all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits))
        })
}

/// The one field error of `result`, or a description of what came instead.
pub(super) fn single_error(
    result: Result<Vec<NewObservation>, CoreError>,
) -> Result<FieldError, String> {
    match result {
        Err(CoreError::Invalid(mut errors)) if errors.len() == 1 => Ok(errors.remove(0)),
        other => Err(format!("expected one field error, got {other:?}")),
    }
}

/// Whether an error of `parse_csv` names a place: the header (or one of its columns) or a line.
pub(super) fn names_csv_place(field: &str) -> bool {
    let line = |rest: &str| {
        let digits = rest.split('.').next().unwrap_or_default();
        !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
    };
    field == "header"
        || field.starts_with("header.")
        || field.strip_prefix("line ").is_some_and(line)
}

/// What any input must give: rows of full, finite width and named tasks, or a typed error that
/// says where (at most `MAX_ERRORS` of them).
pub(super) fn check_outcome(
    result: &Result<Vec<NewObservation>, CoreError>,
    columns: &[String],
    names_place: &dyn Fn(&str) -> bool,
    malformed_prefix: &str,
) -> Result<(), TestCaseError> {
    match result {
        Ok(rows) => {
            for r in rows {
                prop_assert_eq!(r.values.len(), columns.len());
                prop_assert!(
                    r.values.iter().all(|x| x.is_some_and(f64::is_finite)),
                    "{:?}",
                    r
                );
                prop_assert!(!r.task.is_empty());
            }
        }
        Err(CoreError::Invalid(errors)) => {
            prop_assert!(
                !errors.is_empty() && errors.len() <= MAX_ERRORS,
                "{:?}",
                errors
            );
            for e in errors {
                prop_assert!(names_place(&e.field), "unplaced error {:?}", e);
                prop_assert!(!e.message.is_empty());
            }
        }
        Err(CoreError::Malformed { detail, .. }) => {
            prop_assert!(detail.starts_with(malformed_prefix), "{}", detail);
        }
        Err(other) => prop_assert!(false, "unexpected error kind {:?}", other),
    }
    Ok(())
}

/// Text that looks like CSV for `columns`: their names, `task`, numbers, junk and separators.
pub(super) fn csv_like(columns: Vec<String>) -> impl Strategy<Value = Vec<u8>> {
    let mut tokens: Vec<String> = columns;
    tokens.extend(
        [
            "task", ",", ",", "\n", "\r\n", "\"", "1.5", "-0", "NaN", "inf", "1e999", " ", "",
            "a\u{0}b", "é", "\u{feff}",
        ]
        .map(str::to_owned),
    );
    prop::collection::vec(prop::sample::select(tokens), 0..60).prop_map(|t| t.concat().into_bytes())
}

/// Any JSON value: scalars (numbers of every size), strings, arrays and objects, nested.
pub(super) fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        finite().prop_map(|x| json!(x)),
        "\\PC{0,6}".prop_map(Value::String),
        Just(json!("p1")),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            prop::collection::btree_map("task|values|observations|[a-z]{1,3}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}
