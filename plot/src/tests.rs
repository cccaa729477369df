//! Inputs at the edges: the smallest size, huge and tiny magnitudes.

use crate::svg_reading::{parse, view_box};
use crate::*;

fn band(grid: Vec<f64>, mean: Vec<f64>, variance: Vec<f64>, size: PlotSize) -> BandPlot {
    BandPlot {
        title: "a title long enough to crowd a narrow plot".to_string(),
        x_label: "p1 [bar]".to_string(),
        y_label: "c4 [m]".to_string(),
        series: vec![BandSeries {
            task: "a task name that is rather long".to_string(),
            mean,
            variance,
            train_x: vec![0.5],
            train_y: vec![0.5],
            new_task: true,
            ..Default::default()
        }],
        grid,
        size,
    }
}

fn features(a: f64, b: f64, size: PlotSize) -> FeaturesPlot {
    FeaturesPlot {
        title: "features".to_string(),
        tasks: vec![
            TaskFeatures {
                name: "a".to_string(),
                features: vec![a, b],
            },
            TaskFeatures {
                name: "b".to_string(),
                features: vec![b, a],
            },
        ],
        size,
    }
}

fn lines(a: f64, b: f64, size: PlotSize) -> ErrorLinesPlot {
    ErrorLinesPlot {
        series: vec![ErrorSeries {
            name: "s".to_string(),
            x: vec![a, b],
            y: vec![b, a],
        }],
        size,
        ..Default::default()
    }
}

fn similarity(a: f64, b: f64, size: PlotSize) -> SimilarityPlot {
    SimilarityPlot {
        tasks: vec!["a long task name".to_string(), "b".to_string()],
        matrix: vec![vec![a, b], vec![b, a]],
        size,
        ..Default::default()
    }
}

/// Every kind at (a, b), checked to be an SVG of the given size.
fn all_kinds(a: f64, b: f64, size: PlotSize) -> Vec<Result<String, PlotError>> {
    vec![
        band_svg(&band(vec![a, b], vec![a, b], vec![0.0, b.abs()], size)),
        band_svg(&band(vec![0.0, 1.0], vec![a, b], vec![0.0, 0.0], size)),
        features_svg(&features(a, b, size)),
        error_lines_svg(&lines(a, b, size)),
        similarity_svg(&similarity(a, b, size)),
    ]
}

#[test]
fn the_smallest_size_still_draws_every_kind() {
    let size = PlotSize {
        width: 200,
        height: 150,
    };
    for svg in all_kinds(0.0, 1.0, size) {
        let svg = svg.unwrap();
        assert_eq!(view_box(&parse(&svg)).2, "0 0 200 150");
    }
}

#[test]
fn magnitudes_up_to_the_limit_draw_and_beyond_it_are_errors() {
    let size = PlotSize::default();
    for (a, b) in [
        (0.0, 1e-300),
        (1e12, 1e12 + 1e-3),
        (-1e100, 1e100),
        (0.0, MAX_MAGNITUDE),
    ] {
        for svg in all_kinds(a, b, size) {
            parse(&svg.unwrap_or_else(|e| panic!("({a}, {b}): {e}")));
        }
    }
    for (a, b) in [(-1e308, 1e308), (0.0, f64::MAX), (0.0, 1.01e100)] {
        for result in all_kinds(a, b, size) {
            assert!(
                matches!(result, Err(PlotError::NotFinite { .. })),
                "({a}, {b}) gave {result:?}"
            );
        }
    }
}
