use crate::palette::{hex, series_colour};
use crate::svg_reading::{elements, frame, num, parse, points, texts, to_pixel, view_box};
use crate::{
    BAND_OPACITY, BandFigure, BandPanel, BandPlot, BandSeries, NEW_TASK_RADIUS, PlotError,
    PlotSize, TRAIN_RADIUS, TrueCurve, band_figure_svg, band_svg,
};

fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Two tasks over p1 ∈ [0, π]: a sine (rises, then falls) and a shifted copy; the second is the
/// new task, with a true curve.
fn two_tasks(n: usize) -> BandPlot {
    let grid = linspace(0.0, std::f64::consts::PI, n);
    let sine: Vec<f64> = grid.iter().map(|x| x.sin()).collect();
    BandPlot {
        title: "c4 over p1".to_string(),
        x_label: "p1 [bar]".to_string(),
        y_label: "c4 [m]".to_string(),
        series: vec![
            BandSeries {
                task: "430g".to_string(),
                mean: sine.clone(),
                variance: grid.iter().map(|x| 0.01 * (1.0 + x)).collect(),
                truth: None,
                train_x: vec![0.5, 1.5, 2.5],
                train_y: vec![0.5f64.sin(), 1.5f64.sin(), 2.5f64.sin()],
                new_task: false,
                suggested_x: Vec::new(),
                palette_index: None,
            },
            BandSeries {
                task: "600g".to_string(),
                mean: sine.iter().map(|y| y + 0.5).collect(),
                variance: vec![0.02; n],
                truth: Some(sine.iter().map(|y| y + 0.45).collect()),
                train_x: vec![1.0, 2.0],
                train_y: vec![1.3, 1.4],
                new_task: true,
                suggested_x: Vec::new(),
                palette_index: None,
            },
        ],
        grid,
        size: PlotSize::default(),
    }
}

#[test]
fn band_svg_is_xml_with_the_requested_fixed_view_box() {
    let mut plot = two_tasks(40);
    plot.size = PlotSize {
        width: 800,
        height: 500,
    };
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    assert_eq!(
        view_box(&doc),
        (
            "800".to_string(),
            "500".to_string(),
            "0 0 800 500".to_string()
        )
    );
}

#[test]
fn each_task_has_one_band_polygon_with_two_vertices_per_grid_point() {
    for n in [2, 17, 100] {
        let svg = band_svg(&two_tasks(n)).unwrap();
        let doc = parse(&svg);
        let polygons = elements(&doc, "polygon");
        assert_eq!(polygons.len(), 2, "one band per task at n = {n}");
        for (i, polygon) in polygons.iter().enumerate() {
            assert_eq!(points(polygon).len(), 2 * n);
            assert_eq!(
                polygon.attribute("fill"),
                Some(hex(series_colour(i)).as_str())
            );
            assert!((num(polygon, "opacity") - BAND_OPACITY).abs() < 1e-9);
        }
    }
}

#[test]
fn mean_line_pixels_rise_where_the_mean_rises_and_fall_where_it_falls() {
    let n = 60;
    let plot = two_tasks(n);
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    let colour = hex(series_colour(0));
    let mean_line = elements(&doc, "polyline")
        .into_iter()
        .find(|l| l.attribute("stroke") == Some(colour.as_str()) && points(l).len() == n)
        .expect("the first task's mean line");
    let ys: Vec<f64> = points(&mean_line).iter().map(|p| p.1).collect();
    let mean = &plot.series[0].mean;
    // SVG's y axis points down: a rising mean is a falling pixel y.
    for i in 1..n {
        let (dm, dy) = (mean[i] - mean[i - 1], ys[i] - ys[i - 1]);
        if dm > 0.0 {
            assert!(
                dy <= 0.0,
                "step {i}: mean rises by {dm}, pixel y moved {dy}"
            );
        } else if dm < 0.0 {
            assert!(
                dy >= 0.0,
                "step {i}: mean falls by {dm}, pixel y moved {dy}"
            );
        }
    }
    assert!(
        ys[0] > ys[n / 2] && ys[n - 1] > ys[n / 2],
        "a hump, not a flat line"
    );
}

#[test]
fn legend_entries_title_and_axis_labels_are_written() {
    let svg = band_svg(&two_tasks(30)).unwrap();
    let texts = texts(&parse(&svg));
    for expected in [
        "c4 over p1",
        "p1 [bar]",
        "c4 [m]",
        "430g: mean ± 2σ",
        "600g (new): mean ± 2σ",
        "true function",
        "training points",
        "new-task points",
    ] {
        assert!(
            texts.iter().any(|t| t == expected),
            "missing {expected:?} in {texts:?}"
        );
    }
}

#[test]
fn legend_leaves_out_what_is_not_drawn() {
    let mut plot = two_tasks(30);
    plot.series.truncate(1);
    let texts = texts(&parse(&band_svg(&plot).unwrap()));
    assert!(texts.iter().any(|t| t == "training points"));
    assert!(
        !texts
            .iter()
            .any(|t| t == "true function" || t == "new-task points")
    );
}

#[test]
fn training_markers_are_drawn_per_row_with_new_task_rows_ringed() {
    let svg = band_svg(&two_tasks(30)).unwrap();
    let doc = parse(&svg);
    let (fx, _, fw, _) = frame(&doc);
    // Markers inside the plotting frame; the legend's sample markers lie right of it.
    let in_plot: Vec<_> = elements(&doc, "circle")
        .into_iter()
        .filter(|c| num(c, "cx") <= fx + fw)
        .collect();
    let radius = |r: i32| in_plot.iter().filter(|c| num(c, "r") == r as f64).count();
    assert_eq!(radius(TRAIN_RADIUS), 3, "the first task's three rows");
    // Each new-task row is a filled dot plus a black ring.
    assert_eq!(radius(NEW_TASK_RADIUS), 2 * 2);
    let rings = in_plot
        .iter()
        .filter(|c| c.attribute("fill") == Some("none") && c.attribute("stroke") == Some("#000000"))
        .count();
    assert_eq!(rings, 2);
}

#[test]
fn true_curve_is_dashed_into_many_short_pieces() {
    let svg = band_svg(&two_tasks(100)).unwrap();
    let doc = parse(&svg);
    let colour = hex(series_colour(1));
    let dashes = elements(&doc, "polyline")
        .into_iter()
        .filter(|l| l.attribute("stroke") == Some(colour.as_str()) && points(l).len() < 100)
        .count();
    assert!(dashes > 10, "{dashes} dashes");
}

/// Grid [0, 10], mean x/10 with zero variance, so everything drawn spans y ∈ [0, 1] and the axes
/// are [0, 10] × [-0.05, 1.05] (5 % padding of the y span; x is the grid's range, unpadded).
#[test]
fn data_maps_linearly_onto_the_plotting_frame() {
    let grid = linspace(0.0, 10.0, 11);
    let train_x = vec![0.0, 2.5, 5.0, 10.0];
    let train_y = vec![0.0, 0.25, 0.5, 1.0];
    let plot = BandPlot {
        title: "known case".to_string(),
        x_label: "x".to_string(),
        y_label: "y".to_string(),
        series: vec![BandSeries {
            task: "t".to_string(),
            mean: grid.iter().map(|x| x / 10.0).collect(),
            variance: vec![0.0; 11],
            train_x: train_x.clone(),
            train_y: train_y.clone(),
            ..Default::default()
        }],
        grid,
        size: PlotSize::default(),
    };
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    let (fx, fy, fw, fh) = frame(&doc);
    assert!(fx > 0.0 && fy > 0.0 && fx + fw < 640.0 && fy + fh < 400.0);
    let (x_range, y_range) = ((0.0, 10.0), (-0.05, 1.05));
    let expect = |x: f64, y: f64| {
        (
            to_pixel(x, x_range, fx, fw),
            // y grows upwards in data, downwards in SVG.
            to_pixel(y, y_range, fy + fh, -fh),
        )
    };
    let markers: Vec<(f64, f64)> = elements(&doc, "circle")
        .iter()
        .filter(|c| num(c, "cx") <= fx + fw)
        .map(|c| (num(c, "cx"), num(c, "cy")))
        .collect();
    assert_eq!(markers.len(), 4);
    for ((&x, &y), &(px, py)) in train_x.iter().zip(&train_y).zip(&markers) {
        let (ex, ey) = expect(x, y);
        assert!(
            (px - ex).abs() <= 1.0 && (py - ey).abs() <= 1.0,
            "({x}, {y}) drawn at ({px}, {py}), expected ({ex}, {ey})"
        );
    }
    let band = points(&elements(&doc, "polygon")[0]);
    let (ex, ey) = expect(0.0, 0.0);
    assert!((band[0].0 - ex).abs() <= 1.0 && (band[0].1 - ey).abs() <= 1.0);
}

/// A named way to make a valid plot invalid.
type Breakage = (&'static str, fn(&mut BandPlot));

#[test]
fn invalid_input_is_an_error_value() {
    let base = two_tasks(10);
    let cases: [Breakage; 11] = [
        ("empty grid", |p| p.grid.clear()),
        ("no series", |p| p.series.clear()),
        ("NaN mean", |p| p.series[0].mean[3] = f64::NAN),
        ("inf grid", |p| p.grid[9] = f64::INFINITY),
        ("short variance", |p| p.series[1].variance.truncate(9)),
        ("negative variance", |p| p.series[0].variance[0] = -1.0),
        ("long truth", |p| p.series[1].truth = Some(vec![0.0; 11])),
        ("unpaired rows", |p| p.series[0].train_y.truncate(2)),
        ("NaN row", |p| p.series[0].train_x[0] = f64::NAN),
        ("unsorted grid", |p| p.grid.swap(2, 3)),
        ("tiny size", |p| p.size.width = 10),
    ];
    for (name, break_it) in cases {
        let mut plot = base.clone();
        break_it(&mut plot);
        assert!(band_svg(&plot).is_err(), "{name} was accepted");
    }
    let mut plot = base.clone();
    plot.series[1].mean.truncate(4);
    assert_eq!(
        band_svg(&plot),
        Err(PlotError::LengthMismatch {
            field: "series[1].mean".to_string(),
            expected: 10,
            got: 4
        })
    );
}

#[test]
fn the_root_element_is_marked_and_titled_for_embedders() {
    let mut plot = two_tasks(10);
    plot.title = "c4 & friends <test>".to_string();
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    let root = doc.root_element();
    assert_eq!(root.attribute("class"), Some("mtgp-plot mtgp-band"));
    assert_eq!(root.attribute("role"), Some("img"));
    assert_eq!(root.attribute("aria-label"), Some("c4 & friends <test>"));
    let first = root.children().find(|n| n.is_element()).unwrap();
    assert_eq!(first.tag_name().name(), "title");
    assert_eq!(first.text(), Some("c4 & friends <test>"));
}

#[test]
fn a_palette_index_keeps_a_task_in_its_own_colour() {
    let mut plot = two_tasks(10);
    plot.series.remove(0);
    plot.series[0].palette_index = Some(4);
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    let band = &elements(&doc, "polygon")[0];
    assert_eq!(band.attribute("fill"), Some(hex(series_colour(4)).as_str()));
    let colour = hex(series_colour(4));
    assert!(
        elements(&doc, "polyline")
            .iter()
            .any(|l| l.attribute("stroke") == Some(colour.as_str()) && points(l).len() == 10),
        "the mean line is drawn in the same colour"
    );
}

/// Thesis Fig. 3.9 in small: the new task's band in two panels, its truth at points of its own,
/// a previously seen task's truth in the second panel only.
fn figure() -> BandFigure {
    let panel = |seen: bool| {
        let mut plot = two_tasks(20);
        plot.series.remove(0);
        plot.size = PlotSize {
            width: 400,
            height: 300,
        };
        plot.title = format!("{} previously seen", usize::from(seen));
        let mut truths = vec![TrueCurve {
            task: "600g".to_string(),
            x: vec![0.0, 1.0, 2.0, 3.0],
            y: vec![0.5, 1.3, 1.4, 0.6],
            palette_index: None,
        }];
        if seen {
            truths.push(TrueCurve {
                task: "0g".to_string(),
                x: linspace(0.0, 3.0, 40),
                y: vec![0.1; 40],
                palette_index: Some(2),
            });
        }
        BandPanel { plot, truths }
    };
    BandFigure {
        title: "the new task's posterior".to_string(),
        panels: vec![panel(false), panel(true)],
        columns: 2,
        truth_axis: false,
    }
}

#[test]
fn a_figure_sets_its_panels_side_by_side_under_one_heading_and_one_legend() {
    let svg = band_figure_svg(&figure()).unwrap();
    let doc = parse(&svg);
    let (width, _, _) = view_box(&doc);
    let width: f64 = width.parse().unwrap();
    assert!(width > 800.0, "two 400 px panels and a legend: {width}");
    assert_eq!(elements(&doc, "polygon").len(), 2, "one band per panel");
    let texts = texts(&doc);
    for expected in [
        "the new task's posterior",
        "0 previously seen",
        "1 previously seen",
        "true function",
        "0g: true function",
    ] {
        assert_eq!(
            texts.iter().filter(|t| *t == expected).count(),
            1,
            "{expected:?} once in {texts:?}"
        );
    }
    // The seen task's truth is dotted: many small dots in its colour.
    let dots = elements(&doc, "circle")
        .into_iter()
        .filter(|c| c.attribute("fill") == Some(hex(series_colour(2)).as_str()))
        .count();
    assert!(dots > 10, "{dots} dots");
}

#[test]
fn an_axis_of_the_true_functions_keeps_a_wide_band_on_the_frame() {
    let mut fig = figure();
    fig.truth_axis = true;
    for panel in &mut fig.panels {
        panel.plot.series[0].variance = vec![100.0; 20];
    }
    let svg = band_figure_svg(&fig).unwrap();
    let doc = parse(&svg);
    let (_, fy, _, fh) = frame(&doc);
    for vertex in points(&elements(&doc, "polygon")[0]) {
        assert!(
            vertex.1 >= fy - 1.0 && vertex.1 <= fy + fh + 1.0,
            "{vertex:?} outside the frame"
        );
    }
    for panel in &mut fig.panels {
        panel.truths.clear();
        panel.plot.series[0].truth = None;
    }
    assert!(band_figure_svg(&fig).is_err(), "no truth to span");
    let mut unequal = figure();
    unequal.panels[1].plot.size.width = 500;
    assert!(band_figure_svg(&unequal).is_err());
    let mut broken = figure();
    broken.panels[1].truths[1].y.pop();
    assert_eq!(
        band_figure_svg(&broken),
        Err(PlotError::LengthMismatch {
            field: "panels[1].truths[1].y".to_string(),
            expected: 40,
            got: 39
        })
    );
}

#[test]
fn suggested_inputs_are_numbered_dots_on_the_mean() {
    let grid = linspace(0.0, 10.0, 11);
    let plot = BandPlot {
        title: "suggested".to_string(),
        x_label: "x".to_string(),
        y_label: "y".to_string(),
        series: vec![BandSeries {
            task: "t".to_string(),
            mean: grid.iter().map(|x| x / 10.0).collect(),
            variance: vec![0.0; 11],
            suggested_x: vec![7.0, 2.0],
            ..Default::default()
        }],
        grid,
        size: PlotSize::default(),
    };
    let svg = band_svg(&plot).unwrap();
    let doc = parse(&svg);
    let (fx, fy, fw, fh) = frame(&doc);
    let (x_range, y_range) = ((0.0, 10.0), (-0.05, 1.05));
    let dots: Vec<(f64, f64)> = elements(&doc, "circle")
        .iter()
        .filter(|c| num(c, "cx") <= fx + fw && num(c, "r") == (NEW_TASK_RADIUS + 1) as f64)
        .filter(|c| c.attribute("stroke") == Some("#000000"))
        .map(|c| (num(c, "cx"), num(c, "cy")))
        .collect();
    assert_eq!(dots.len(), 2, "{svg}");
    for (&(px, py), x) in dots.iter().zip([7.0, 2.0]) {
        let (ex, ey) = (
            to_pixel(x, x_range, fx, fw),
            to_pixel(x / 10.0, y_range, fy + fh, -fh),
        );
        assert!(
            (px - ex).abs() <= 1.0 && (py - ey).abs() <= 1.0,
            "{px},{py} vs {ex},{ey}"
        );
    }
    let labels = texts(&doc);
    assert!(labels.contains(&"1".to_string()) && labels.contains(&"2".to_string()));
    assert!(
        labels.iter().any(|l| l == "suggested next, in order"),
        "{labels:?}"
    );
}
