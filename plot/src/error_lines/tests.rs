use crate::palette::{hex, series_colour};
use crate::svg_reading::{elements, frame, num, parse, points, texts, to_pixel};
use crate::{
    ErrorLinesFigure, ErrorLinesPlot, ErrorSeries, PlotSize, error_lines_figure_svg,
    error_lines_svg,
};

/// nLL against previously seen tasks (0..=4) for two shares of new-task data.
fn fig_3_8() -> ErrorLinesPlot {
    ErrorLinesPlot {
        title: "nLL of the new task".to_string(),
        x_label: "previously seen tasks".to_string(),
        y_label: "nLL".to_string(),
        series: vec![
            ErrorSeries {
                name: "5 %".to_string(),
                x: vec![0.0, 1.0, 2.0, 3.0, 4.0],
                y: vec![3.0, 1.0, 2.0, 0.5, 0.0],
            },
            ErrorSeries {
                name: "20 %".to_string(),
                x: vec![0.0, 1.0, 2.0, 3.0, 4.0],
                y: vec![1.0, 0.8, 0.6, 0.5, 0.4],
            },
        ],
        clip_span: None,
        size: PlotSize::default(),
    }
}

#[test]
fn one_line_per_series_with_a_marker_at_each_point_at_the_right_pixel() {
    let p = fig_3_8();
    let doc_text = error_lines_svg(&p).unwrap();
    let doc = parse(&doc_text);
    assert_eq!(
        doc.root_element().attribute("class"),
        Some("mtgp-plot mtgp-error-lines")
    );
    let (fx, fy, fw, fh) = frame(&doc);
    // x spans [0, 4] and y [0, 3], each padded by 5 % of its span.
    let (x_range, y_range) = ((-0.2, 4.2), (-0.15, 3.15));
    let circles = elements(&doc, "circle");
    assert_eq!(circles.len(), 10);
    for (i, s) in p.series.iter().enumerate() {
        let colour = hex(series_colour(i));
        let line = elements(&doc, "polyline")
            .into_iter()
            .find(|l| l.attribute("stroke") == Some(colour.as_str()) && points(l).len() == 5)
            .expect("the series' line");
        for ((&x, &y), &(px, py)) in s.x.iter().zip(&s.y).zip(&points(&line)) {
            let (ex, ey) = (
                to_pixel(x, x_range, fx, fw),
                to_pixel(y, y_range, fy + fh, -fh),
            );
            assert!(
                (px - ex).abs() <= 1.0 && (py - ey).abs() <= 1.0,
                "({x}, {y}) at ({px}, {py}) vs ({ex}, {ey})"
            );
        }
        let own_markers = circles
            .iter()
            .filter(|c| c.attribute("fill") == Some(colour.as_str()))
            .count();
        assert_eq!(own_markers, 5);
        assert!(
            circles
                .iter()
                .any(|c| num(c, "cx") == points(&line)[0].0 && num(c, "cy") == points(&line)[0].1)
        );
    }
    let texts = texts(&doc);
    for expected in [
        "nLL of the new task",
        "previously seen tasks",
        "nLL",
        "5 %",
        "20 %",
    ] {
        assert!(texts.iter().any(|t| t == expected), "missing {expected:?}");
    }
}

#[test]
fn invalid_series_are_error_values() {
    let mut none = fig_3_8();
    none.series.clear();
    assert!(error_lines_svg(&none).is_err());
    let mut empty = fig_3_8();
    empty.series[0].x.clear();
    empty.series[0].y.clear();
    assert!(error_lines_svg(&empty).is_err());
    let mut unpaired = fig_3_8();
    unpaired.series[1].y.pop();
    assert!(error_lines_svg(&unpaired).is_err());
    let mut nan = fig_3_8();
    nan.series[0].y[2] = f64::NAN;
    assert!(error_lines_svg(&nan).is_err());
}

#[test]
fn an_off_scale_value_is_a_labelled_triangle_on_the_top_edge_of_a_clipped_axis() {
    let mut nll = fig_3_8();
    nll.series[0].y = vec![-5.9, -5.7, 10461.4, -5.5, -5.2];
    nll.series[1].y = vec![-5.6, -4.9, -0.1, 6.9, -5.0];
    nll.clip_span = Some(20.0);
    let mut rmse = fig_3_8();
    rmse.title = "RMSE".to_string();
    let figure = ErrorLinesFigure {
        title: "errors".to_string(),
        panels: vec![nll, rmse],
        columns: 2,
    };
    let svg = error_lines_figure_svg(&figure).unwrap();
    let doc = parse(&svg);
    let texts = texts(&doc);
    assert!(texts.iter().any(|t| t == "1.046e4"), "{texts:?}");
    assert!(texts.iter().any(|t| t == "nLL (axis clipped)"));
    assert_eq!(
        texts.iter().filter(|t| *t == "nLL").count(),
        1,
        "RMSE's axis"
    );
    // One legend for both panels.
    assert_eq!(texts.iter().filter(|t| *t == "5 %").count(), 1);
    let (_, fy, _, _) = frame(&doc);
    let triangle = elements(&doc, "polygon")
        .into_iter()
        .find(|p| p.attribute("fill") == Some(hex(series_colour(0)).as_str()))
        .expect("a triangle");
    let lowest = points(&triangle).iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(
        (lowest - fy).abs() < 8.0,
        "on the top edge: {lowest} vs {fy}"
    );
    // Whole numbers on x get whole-number ticks, one per number, in both panels.
    for tick in ["0", "1", "2", "3", "4"] {
        assert_eq!(texts.iter().filter(|t| *t == tick).count(), 2, "{texts:?}");
    }
}
