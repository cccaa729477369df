//! Properties of observation parsing, CSV (`parse_csv`) and JSON (`crate::json::parse` then
//! `parse_json_rows`), over generated inputs: any bytes give rows or a typed error naming a field
//! or line; valid rows written in any column order parse back bit for bit, the same from CSV and
//! JSON; one corruption of a valid upload is rejected naming exactly the corrupted field.

use proptest::prelude::*;
use serde_json::{Map, Value, json};

use super::generate::*;
use super::{MAX_ERRORS, parse_csv};
use crate::CoreError;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_json_value_as_the_body_a_row_or_a_cell_gives_rows_or_an_error_naming_a_field(
        u in upload(),
        value in json_value(),
        place in 0u8..4,
        at in any::<prop::sample::Index>(),
    ) {
        let r = at.index(u.rows.len());
        let body = match place {
            0 => serde_json::to_vec(&value).unwrap(),
            1 => serde_json::to_vec(&json!({ "observations": value })).unwrap(),
            _ => json_body(&u, &|i, row| {
                if i == r {
                    if place == 2 {
                        *row = value.as_object().cloned().unwrap_or_default();
                    } else {
                        row["values"].as_object_mut().unwrap().insert(u.columns[0].clone(), value.clone());
                    }
                }
            }),
        };
        let result = parse_json_upload(&body, &u.columns);
        // An unknown key of the body is named by itself.
        let top_level_key = |f: &str| place == 0 && value.as_object().is_some_and(|o| o.contains_key(f));
        let names = |f: &str| f == "body" || f.starts_with("observations") || top_level_key(f);
        check_outcome(&result, &u.columns, &names, "malformed JSON")?;
    }

    #[test]
    fn a_header_of_many_unknown_columns_lists_at_most_the_error_limit(
        u in upload(),
        unknown in prop::collection::btree_set("[a-z]{7,9}", 1..60),
    ) {
        let header_edit = |h: &mut Vec<String>| h.extend(unknown.iter().cloned());
        let (bytes, _) = write_csv(&u, &|_, _| None, &header_edit, &|_, _| {});
        match parse_csv(&bytes, &u.columns) {
            Err(CoreError::Invalid(errors)) => {
                prop_assert_eq!(errors.len(), unknown.len().min(MAX_ERRORS));
                for e in &errors {
                    let name = e.field.strip_prefix("header.").unwrap_or_default();
                    prop_assert!(unknown.contains(name), "{:?}", e);
                }
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }

    #[test]
    fn any_csv_bytes_give_rows_or_an_error_naming_the_header_or_a_line(
        columns in columns(),
        bytes in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let result = parse_csv(&bytes, &columns);
        check_outcome(&result, &columns, &names_csv_place, "malformed CSV")?;
    }

    #[test]
    fn csv_like_text_gives_rows_or_an_error_naming_the_header_or_a_line(
        (columns, bytes) in columns().prop_flat_map(|c| (Just(c.clone()), csv_like(c))),
    ) {
        let result = parse_csv(&bytes, &columns);
        check_outcome(&result, &columns, &names_csv_place, "malformed CSV")?;
    }

    #[test]
    fn any_json_bytes_give_rows_or_an_error_naming_a_field(
        columns in columns(),
        bytes in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let result = parse_json_upload(&bytes, &columns);
        let names = |f: &str| f == "body" || f.starts_with("observations");
        check_outcome(&result, &columns, &names, "malformed JSON")?;
    }

    #[test]
    fn csv_of_valid_rows_in_any_column_order_parses_back_exactly(u in upload()) {
        let (bytes, _) = plain_csv(&u);
        let parsed = parse_csv(&bytes, &u.columns);
        prop_assert!(
            matches!(&parsed, Ok(rows) if same_rows(rows, &u.rows)),
            "{:?}\n{}", parsed, String::from_utf8_lossy(&bytes)
        );
    }

    #[test]
    fn json_and_csv_of_the_same_rows_parse_to_the_same_rows(u in upload()) {
        let from_csv = parse_csv(&plain_csv(&u).0, &u.columns);
        let from_json = parse_json_upload(&json_body(&u, &|_, _| {}), &u.columns);
        match (&from_csv, &from_json) {
            (Ok(a), Ok(b)) => prop_assert!(same_rows(a, b) && same_rows(a, &u.rows), "{:?}\n{:?}", a, b),
            _ => prop_assert!(false, "{:?}\n{:?}", from_csv, from_json),
        }
    }

    #[test]
    fn one_bad_csv_value_is_rejected_naming_its_line_and_column(
        u in upload(),
        at in any::<prop::sample::Index>(),
        column in any::<prop::sample::Index>(),
        bad in prop::sample::select(vec![
            "NaN", "nan", "inf", "-inf", "+infinity", "1e999", "-1e400", "", " ", "abc", "0x10",
            "1.2.3", "--1", "1,5", "1_000", "\"", "∞", "1e", "true",
        ]),
    ) {
        let (r, c) = (at.index(u.rows.len()), column.index(u.columns.len()));
        let (bytes, lines) = write_csv(
            &u,
            &|i, j| (i == r && j == c).then(|| bad.to_owned()),
            &|_| {},
            &|_, _| {},
        );
        let e = single_error(parse_csv(&bytes, &u.columns)).map_err(TestCaseError::fail)?;
        prop_assert_eq!(e.field, format!("line {}.{}", lines[r], u.columns[c]));
    }

    #[test]
    fn a_csv_with_a_missing_or_an_unknown_column_is_rejected_naming_it(
        u in upload(),
        column in any::<prop::sample::Index>(),
        unknown in "[a-z]{7,9}",
        drop in any::<bool>(),
    ) {
        let c = column.index(u.columns.len());
        // Dropping the only column leaves a header of `task` alone: still one missing column.
        let name = if drop { u.columns[c].clone() } else { unknown.clone() };
        let header_edit = |h: &mut Vec<String>| {
            if drop { h.retain(|x| *x != name) } else { h.push(name.clone()) }
        };
        let position = u.order.iter().position(|&k| k == c + 1).unwrap();
        let row_edit = |_: usize, f: &mut Vec<String>| {
            if drop { f.remove(position); } else { f.push("1".into()) }
        };
        let (bytes, _) = write_csv(&u, &|_, _| None, &header_edit, &row_edit);
        let e = single_error(parse_csv(&bytes, &u.columns)).map_err(TestCaseError::fail)?;
        prop_assert_eq!(e.field, format!("header.{name}"));
        prop_assert_eq!(e.message, if drop { "missing column" } else { "unknown column" });
    }

    #[test]
    fn a_csv_row_of_the_wrong_length_or_without_a_task_is_rejected_naming_its_line(
        u in upload(),
        at in any::<prop::sample::Index>(),
        kind in 0u8..3,
    ) {
        let r = at.index(u.rows.len());
        let task_position = u.order.iter().position(|&k| k == 0).unwrap();
        let row_edit = |i: usize, f: &mut Vec<String>| {
            if i == r {
                match kind {
                    0 => f.push("0".into()),
                    1 => { f.pop(); }
                    _ => f[task_position] = String::new(),
                }
            }
        };
        let (bytes, lines) = write_csv(&u, &|_, _| None, &|_| {}, &row_edit);
        let e = single_error(parse_csv(&bytes, &u.columns)).map_err(TestCaseError::fail)?;
        if kind == 2 {
            prop_assert_eq!(e.field, format!("line {}.task", lines[r]));
        } else {
            prop_assert_eq!(e.field, format!("line {}", lines[r]));
            prop_assert!(e.message.starts_with("expected"), "{}", e.message);
        }
    }

    #[test]
    fn one_corrupted_json_row_is_rejected_naming_the_field(
        u in upload(),
        at in any::<prop::sample::Index>(),
        column in any::<prop::sample::Index>(),
        kind in 0u8..8,
        unknown in "[a-z]{7,9}",
    ) {
        let (r, c) = (at.index(u.rows.len()), column.index(u.columns.len()));
        let col = u.columns[c].clone();
        let edit = |i: usize, row: &mut Map<String, Value>| {
            if i != r {
                return;
            }
            let values = row["values"].as_object_mut().unwrap();
            match kind {
                0 => { values.insert(col.clone(), json!("1.5")); }
                1 => { values.insert(col.clone(), Value::Null); }
                2 => { values.insert(col.clone(), json!([1.0])); }
                3 => { values.remove(&col); }
                4 => { values.insert(unknown.clone(), json!(1.0)); }
                5 => { row.insert("task".into(), json!("")); }
                6 => { row.insert("task".into(), json!(7)); }
                _ => { values.insert(col.clone(), json!(true)); }
            }
        };
        let body = json_body(&u, &edit);
        let e = single_error(parse_json_upload(&body, &u.columns)).map_err(TestCaseError::fail)?;
        let expected = match kind {
            4 => format!("observations[{r}].values.{unknown}"),
            5 | 6 => format!("observations[{r}].task"),
            _ => format!("observations[{r}].values.{col}"),
        };
        prop_assert_eq!(e.field, expected);
    }

    #[test]
    fn a_json_number_no_float_holds_is_rejected_naming_its_field(
        u in upload(),
        at in any::<prop::sample::Index>(),
        column in any::<prop::sample::Index>(),
        exponent in 309u32..2000,
        negative in any::<bool>(),
    ) {
        let (r, c) = (at.index(u.rows.len()), column.index(u.columns.len()));
        // serde_json cannot write such a number, so it goes in as text over a placeholder.
        let marker = "\"__big__\"";
        let edit = |i: usize, row: &mut Map<String, Value>| {
            if i == r {
                row["values"].as_object_mut().unwrap().insert(u.columns[c].clone(), json!("__big__"));
            }
        };
        let body = String::from_utf8(json_body(&u, &edit)).unwrap();
        let big = format!("{}1e{exponent}", if negative { "-" } else { "" });
        let body = body.replacen(marker, &big, 1);
        let e = single_error(parse_json_upload(body.as_bytes(), &u.columns)).map_err(TestCaseError::fail)?;
        prop_assert_eq!(e.field, format!("observations[{r}].values.{}", u.columns[c]));
    }
}

/// The case the header property first failed on: one more error than the limit.
#[test]
fn a_header_of_21_unknown_columns_lists_20_errors() {
    let unknown: Vec<String> = (0..21).map(|i| format!("extra{i:02}")).collect();
    let csv = format!(
        "task,a,{}\nt,1,{}\n",
        unknown.join(","),
        vec!["1"; 21].join(",")
    );
    match parse_csv(csv.as_bytes(), &["a".to_owned()]) {
        Err(CoreError::Invalid(errors)) => {
            assert_eq!(errors.len(), MAX_ERRORS);
            assert_eq!(errors[0].field, "header.extra00");
            assert_eq!(errors[19].field, "header.extra19");
        }
        other => panic!("expected a 422, got {other:?}"),
    }
}
