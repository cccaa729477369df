use crate::palette::{hex, viridis};
use crate::svg_reading::{elements, frame, num, parse, texts};
use crate::{MAX_TASKS_WITH_VALUES, PlotSize, SimilarityPlot, similarity_svg};

/// The features kernel exp(-½ (φ_p − φ_q)²) for 1-D features φ_p = p / 2: 1 on the diagonal,
/// falling off the diagonal, every entry in (0, 1].
fn kernel_plot(m: usize) -> SimilarityPlot {
    let phi: Vec<f64> = (0..m).map(|p| p as f64 / 2.0).collect();
    SimilarityPlot {
        title: "task similarity for c4".to_string(),
        tasks: (0..m).map(|p| format!("task{p}")).collect(),
        matrix: phi
            .iter()
            .map(|a| phi.iter().map(|b| (-0.5 * (a - b).powi(2)).exp()).collect())
            .collect(),
        scale: None,
        size: PlotSize::default(),
    }
}

/// The heat-map cells: filled rectangles other than the white background.
fn cells<'a, 'i>(doc: &'a roxmltree::Document<'i>) -> Vec<roxmltree::Node<'a, 'i>> {
    elements(doc, "rect")
        .into_iter()
        .filter(|r| !matches!(r.attribute("fill"), Some("none") | Some("#FFFFFF")))
        .collect()
}

#[test]
fn there_is_one_cell_per_task_pair() {
    for m in [1, 3, 12, 15] {
        let doc_text = similarity_svg(&kernel_plot(m)).unwrap();
        let doc = parse(&doc_text);
        assert_eq!(cells(&doc).len(), m * m, "M = {m}");
        assert_eq!(
            doc.root_element().attribute("class"),
            Some("mtgp-plot mtgp-similarity")
        );
        assert_eq!(elements(&doc, "polygon").len(), 32, "colour bar steps");
    }
}

#[test]
fn cells_are_coloured_by_value_and_laid_out_row_by_row() {
    let m = 4;
    let p = kernel_plot(m);
    let doc_text = similarity_svg(&p).unwrap();
    let doc = parse(&doc_text);
    let cells = cells(&doc);
    let (fx, fy, fw, fh) = frame(&doc);
    let size = fw / m as f64;
    assert!((fh - fw).abs() <= 1.0, "square cells");
    for (k, cell) in cells.iter().enumerate() {
        let (row, col) = (k / m, k % m);
        // Default scale [0, 1]: the value is the position on the colour map.
        let expected = hex(viridis(p.matrix[row][col]));
        assert_eq!(
            cell.attribute("fill"),
            Some(expected.as_str()),
            "cell ({row}, {col})"
        );
        assert!((num(cell, "x") - (fx + col as f64 * size)).abs() <= 1.0);
        assert!((num(cell, "y") - (fy + row as f64 * size)).abs() <= 1.0);
    }
    // The diagonal is the top of the scale (1.0), the far corner the lowest value.
    assert_eq!(cells[0].attribute("fill"), Some("#FDE725"));
}

#[test]
fn values_are_printed_only_for_small_matrices_and_names_label_both_axes() {
    let small = kernel_plot(3);
    let texts_small = texts(&parse(&similarity_svg(&small).unwrap()));
    let value = format!("{:.2}", small.matrix[0][2]);
    assert!(texts_small.contains(&value), "{value} in {texts_small:?}");
    assert_eq!(
        texts_small.iter().filter(|t| *t == "1.00").count(),
        3 + 1,
        "diagonal plus the colour bar's top"
    );
    for name in &small.tasks {
        assert_eq!(
            texts_small.iter().filter(|t| *t == name).count(),
            2,
            "{name} on both axes"
        );
    }
    let big = kernel_plot(MAX_TASKS_WITH_VALUES + 1);
    let texts_big = texts(&parse(&similarity_svg(&big).unwrap()));
    let printed = texts_big
        .iter()
        .filter(|t| t.parse::<f64>().is_ok())
        .count();
    assert_eq!(printed, 3, "only the colour bar's three ticks");
    assert!(texts_big.iter().any(|t| t == "task12"));
}

#[test]
fn many_tasks_are_labelled_sparsely_so_names_do_not_overlap() {
    let m = 60;
    let doc_text = similarity_svg(&kernel_plot(m)).unwrap();
    let doc = parse(&doc_text);
    let (_, fy, _, fh) = frame(&doc);
    let cell = fh / m as f64;
    // Row labels: right-aligned text left of the cells, at the rows' centres.
    let rows: Vec<f64> = elements(&doc, "text")
        .iter()
        .filter(|t| t.attribute("text-anchor") == Some("end") && t.attribute("transform").is_none())
        .filter(|t| t.text().is_some_and(|s| s.trim().starts_with("task")))
        .map(|t| num(t, "y"))
        .collect();
    assert!(
        rows.len() > 1 && rows.len() < m,
        "{} row labels",
        rows.len()
    );
    assert!(
        (rows[0] - (fy + cell / 2.0)).abs() <= 1.0,
        "the first task is labelled"
    );
    for pair in rows.windows(2) {
        assert!(
            pair[1] - pair[0] >= 12.0,
            "labels {} px apart",
            pair[1] - pair[0]
        );
    }
}

#[test]
fn an_explicit_scale_moves_the_colours() {
    let mut p = kernel_plot(2);
    p.scale = Some((0.0, 2.0));
    let doc_text = similarity_svg(&p).unwrap();
    let doc = parse(&doc_text);
    assert_eq!(
        cells(&doc)[0].attribute("fill"),
        Some(hex(viridis(0.5)).as_str())
    );
    assert!(texts(&doc).contains(&"2.00".to_string()));
}

#[test]
fn invalid_matrices_are_error_values() {
    let mut empty = kernel_plot(1);
    empty.tasks.clear();
    empty.matrix.clear();
    assert!(similarity_svg(&empty).is_err());
    let mut ragged = kernel_plot(3);
    ragged.matrix[1].pop();
    assert!(similarity_svg(&ragged).is_err());
    let mut short = kernel_plot(3);
    short.matrix.pop();
    assert!(similarity_svg(&short).is_err());
    let mut nan = kernel_plot(3);
    nan.matrix[2][0] = f64::NAN;
    assert!(similarity_svg(&nan).is_err());
    let mut bad_scale = kernel_plot(3);
    bad_scale.scale = Some((1.0, 1.0));
    assert!(similarity_svg(&bad_scale).is_err());
}
