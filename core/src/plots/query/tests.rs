use super::*;
use mtgp_plot::PlotSize;

fn pairs(q: &str) -> Vec<(String, String)> {
    q.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (k.to_string(), v.to_string())
        })
        .collect()
}

fn band(q: &str) -> Result<BandQuery, QueryError> {
    BandQuery::from_pairs(&pairs(q))
}

fn field_of(q: &str) -> String {
    band(q).expect_err(q).field
}

#[test]
fn a_parameter_no_plot_reads_is_refused_by_name() {
    assert_eq!(field_of("output=c4&unknown=1"), "unknown");
    assert_eq!(field_of("fixed=&=0"), "query");
    let e = PlotQuery::from_pairs(&pairs("output=c4&grid=50")).unwrap_err();
    assert_eq!(e.field, "grid");
}

#[test]
fn every_band_parameter_is_read() {
    let q = band("output=c4&task=430g&task=0g&input=p1&fixed=p2:1.5,p3:-0.25&grid=50&from=0&to=1.5&include_noise=true&width=800&height=500").unwrap();
    assert_eq!(q.common.output.as_deref(), Some("c4"));
    assert_eq!(
        q.common.size,
        PlotSize {
            width: 800,
            height: 500
        }
    );
    assert_eq!(q.tasks, ["430g", "0g"]);
    assert_eq!(q.input.as_deref(), Some("p1"));
    assert_eq!(
        q.fixed,
        [("p2".to_string(), 1.5), ("p3".to_string(), -0.25)]
    );
    assert_eq!(
        (q.grid, q.from, q.to, q.include_noise),
        (50, Some(0.0), Some(1.5), true)
    );
}

#[test]
fn absent_parameters_take_the_documented_defaults() {
    let q = band("").unwrap();
    assert_eq!(
        q.common,
        PlotQuery {
            output: None,
            size: PlotSize {
                width: 640,
                height: 400
            }
        }
    );
    assert!(q.tasks.is_empty() && q.input.is_none() && q.fixed.is_empty());
    assert_eq!(
        (q.grid, q.from, q.to, q.include_noise),
        (100, None, None, false)
    );
    assert!(band("fixed=").unwrap().fixed.is_empty());
    assert_eq!(
        (
            band("").unwrap().suggest,
            band("suggest=5").unwrap().suggest
        ),
        (0, 5)
    );
}

#[test]
fn bad_parameters_name_their_field() {
    for (q, field) in [
        ("grid=1", "grid"),
        ("grid=1001", "grid"),
        ("grid=ten", "grid"),
        ("fixed=p2", "fixed"),
        ("fixed=p2:nan", "fixed"),
        ("fixed=p2:inf", "fixed"),
        ("fixed=:1", "fixed"),
        ("fixed=p2:1,p2:2", "fixed"),
        ("from=1&to=1", "from"),
        ("from=x", "from"),
        ("to=NaN", "to"),
        ("width=199", "width"),
        ("height=4001", "height"),
        ("width=-5", "width"),
        ("include_noise=maybe", "include_noise"),
        ("suggest=21", "suggest"),
        ("suggest=-1", "suggest"),
        ("output=c4&output=c5", "output"),
        ("input=p1&input=p2", "input"),
        ("task=", "task"),
    ] {
        assert_eq!(field_of(q), field, "{q}");
    }
    assert_eq!(
        PlotQuery::from_pairs(&pairs("height=10"))
            .unwrap_err()
            .field,
        "height"
    );
}

/// Three inputs; p1 spans [0, 1.2], p2 has mean (0.5 + 1.0 + 1.5) / 3 = 1.0, p3 mean 0.2.
fn inputs() -> (Vec<String>, Vec<Vec<f64>>) {
    (
        vec!["p1".into(), "p2".into(), "p3".into()],
        vec![
            vec![0.0, 0.5, 0.1],
            vec![1.2, 1.0, 0.2],
            vec![0.6, 1.5, 0.3],
        ],
    )
}

#[test]
fn defaults_come_from_the_training_rows() {
    let (names, rows) = inputs();
    let slice = resolve_band_slice(&band("grid=4").unwrap(), &names, &rows).unwrap();
    assert_eq!((slice.input.as_str(), slice.input_index), ("p1", 0));
    let expected_grid = [0.0, 0.4, 0.8, 1.2];
    for (g, e) in slice.grid.iter().zip(expected_grid) {
        assert!((g - e).abs() < 1e-12);
    }
    assert_eq!(slice.held.len(), 2);
    assert_eq!(slice.held[0].0, "p2");
    assert!((slice.held[0].1 - 1.0).abs() < 1e-12);
    assert!((slice.held[1].1 - 0.2).abs() < 1e-12);
    assert_eq!(slice.rows.len(), 4);
    for (row, x) in slice.rows.iter().zip(&slice.grid) {
        assert_eq!(row.len(), 3);
        assert_eq!(row[0], *x);
        assert_eq!((row[1], row[2]), (slice.held[0].1, slice.held[1].1));
    }
}

#[test]
fn given_values_override_the_defaults_and_the_swept_input_moves() {
    let (names, rows) = inputs();
    let q = band("input=p2&fixed=p3:0.75&from=-1&to=1&grid=3").unwrap();
    let slice = resolve_band_slice(&q, &names, &rows).unwrap();
    assert_eq!(slice.input_index, 1);
    assert_eq!(slice.grid, [-1.0, 0.0, 1.0]);
    assert_eq!(slice.held[0], ("p1".to_string(), 0.6));
    assert_eq!(slice.held[1], ("p3".to_string(), 0.75));
    assert_eq!(slice.rows[2], [0.6, 1.0, 0.75]);
    // Everything given: no training rows needed.
    let q = band("fixed=p2:1,p3:2&from=0&to=1").unwrap();
    assert!(resolve_band_slice(&q, &names, &[]).is_ok());
    assert_eq!(
        resolve_band_slice(&band("").unwrap(), &names, &[])
            .unwrap_err()
            .field,
        "input"
    );
}

#[test]
fn a_constant_column_gets_a_unit_wide_range() {
    let names = vec!["p1".to_string()];
    let rows = vec![vec![2.0], vec![2.0]];
    let slice = resolve_band_slice(&band("grid=2").unwrap(), &names, &rows).unwrap();
    assert_eq!(slice.grid, [1.5, 2.5]);
    assert!(slice.held.is_empty());
}

#[test]
fn slices_that_do_not_fit_the_model_are_errors() {
    let (names, rows) = inputs();
    for (q, field) in [
        ("input=p9", "input"),
        ("fixed=p1:1", "fixed"),
        ("input=p2&fixed=p2:1", "fixed"),
        ("fixed=c4:1", "fixed"),
        ("from=5", "from"),
        ("to=-5", "from"),
    ] {
        let err = resolve_band_slice(&band(q).unwrap(), &names, &rows).unwrap_err();
        assert_eq!(err.field, field, "{q}: {err}");
    }
}

#[test]
fn outputs_and_tasks_resolve_against_the_model() {
    let outputs = vec!["c4".to_string(), "c5".to_string()];
    assert_eq!(resolve_output(None, &outputs).unwrap(), "c4");
    assert_eq!(resolve_output(Some("c5"), &outputs).unwrap(), "c5");
    assert_eq!(
        resolve_output(Some("p1"), &outputs).unwrap_err().field,
        "output"
    );
    let tasks = vec!["0g".to_string(), "430g".to_string(), "600g".to_string()];
    assert_eq!(resolve_tasks(&[], &tasks).unwrap(), tasks);
    let asked = vec!["600g".to_string(), "0g".to_string()];
    assert_eq!(resolve_tasks(&asked, &tasks).unwrap(), asked);
    assert_eq!(
        resolve_tasks(&["9g".to_string()], &tasks)
            .unwrap_err()
            .field,
        "task"
    );
    let twice = vec!["0g".to_string(), "0g".to_string()];
    assert_eq!(resolve_tasks(&twice, &tasks).unwrap_err().field, "task");
}

#[test]
fn titles_state_the_slice_and_labels_carry_units() {
    let (names, rows) = inputs();
    let slice = resolve_band_slice(&band("fixed=p3:0.00001").unwrap(), &names, &rows).unwrap();
    assert_eq!(
        band_title("c4", &slice, &["430g".to_string()]),
        "c4 over p1 for task 430g (p2 = 1, p3 = 1.000e-5)"
    );
    let two = ["0g".to_string(), "430g".to_string()];
    assert_eq!(
        band_title("c4", &slice, &two),
        "c4 over p1 (p2 = 1, p3 = 1.000e-5)"
    );
    assert_eq!(axis_label("p1"), "p1 [bar]");
    assert_eq!(axis_label("c6"), "c6 [m]");
    for plain in ["c7", "p0", "p01", "load_g", "p", "cx"] {
        assert_eq!(axis_label(plain), plain);
    }
}
