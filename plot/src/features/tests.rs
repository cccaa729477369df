use crate::palette::{hex, series_colour};
use crate::svg_reading::{elements, frame, num, parse, texts, view_box};
use crate::{FeaturesPlot, PlotSize, TaskFeatures, features_svg};

fn plot(features: &[(&str, Vec<f64>)]) -> FeaturesPlot {
    FeaturesPlot {
        title: "task features for c4".to_string(),
        tasks: features
            .iter()
            .map(|(name, f)| TaskFeatures {
                name: name.to_string(),
                features: f.clone(),
            })
            .collect(),
        size: PlotSize::default(),
    }
}

/// Circles in drawing order, which is task order.
fn markers(doc: &roxmltree::Document<'_>) -> Vec<(f64, f64, String)> {
    elements(doc, "circle")
        .iter()
        .map(|c| {
            (
                num(c, "cx"),
                num(c, "cy"),
                c.attribute("fill").unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn two_d_features_are_drawn_to_one_scale_on_both_axes_with_their_names() {
    let p = plot(&[
        ("0g", vec![0.0, 0.0]),
        ("78g", vec![2.0, 0.0]),
        ("200g", vec![0.0, 1.0]),
        ("430g", vec![2.0, 1.0]),
    ]);
    let svg = features_svg(&p).unwrap();
    let doc = parse(&svg);
    assert_eq!(view_box(&doc).2, "0 0 640 400");
    assert_eq!(
        doc.root_element().attribute("class"),
        Some("mtgp-plot mtgp-features")
    );
    let (fx, fy, fw, fh) = frame(&doc);
    let drawn = markers(&doc);
    assert_eq!(drawn.len(), 4);
    for (i, (_, _, fill)) in drawn.iter().enumerate() {
        assert_eq!(fill, &hex(series_colour(i)));
    }
    // A rectangle of 2 × 1 units: equal scale means 2 × 1 in pixels too (±1 px of rounding).
    let across = drawn[1].0 - drawn[0].0;
    let up = drawn[0].1 - drawn[2].1;
    assert!(across > 50.0, "{across}");
    assert!(
        (across - 2.0 * up).abs() <= 2.0,
        "{across} px across for 2 units, {up} px up for 1"
    );
    // Corners line up: same column for equal φ₁, same row for equal φ₂.
    assert_eq!(drawn[0].0, drawn[2].0);
    assert_eq!(drawn[0].1, drawn[1].1);
    // Every point inside the frame.
    for (px, py, _) in &drawn {
        assert!(*px > fx && *px < fx + fw && *py > fy && *py < fy + fh);
    }
    let labels = elements(&doc, "text");
    for (t, (px, _, _)) in p.tasks.iter().zip(&drawn) {
        let label = labels
            .iter()
            .find(|n| n.text().map(str::trim) == Some(t.name.as_str()))
            .unwrap_or_else(|| panic!("no label {}", t.name));
        assert_eq!(num(label, "x"), *px, "{} is labelled at its point", t.name);
    }
    let texts = texts(&doc);
    assert!(texts.iter().any(|t| t == "task features for c4"));
    assert!(texts.iter().any(|t| t.starts_with("φ₂")));
}

#[test]
fn one_d_features_lie_on_one_line_ordered_by_value() {
    let p = plot(&[("a", vec![0.3]), ("b", vec![-1.0]), ("c", vec![2.0])]);
    let svg = features_svg(&p).unwrap();
    let doc = parse(&svg);
    let drawn = markers(&doc);
    assert!(
        drawn.iter().all(|m| m.1 == drawn[0].1),
        "same height: {drawn:?}"
    );
    assert!(drawn[1].0 < drawn[0].0 && drawn[0].0 < drawn[2].0);
    let texts = texts(&doc);
    assert!(
        texts
            .iter()
            .any(|t| t == "task features for c4 (1-D features)")
    );
    assert!(!texts.iter().any(|t| t.starts_with("φ₂")));
}

#[test]
fn higher_dimensions_draw_the_first_two_and_say_so() {
    let p = plot(&[("a", vec![0.0, 5.0, 9.0]), ("b", vec![1.0, -5.0, -9.0])]);
    let svg = features_svg(&p).unwrap();
    let doc = parse(&svg);
    let drawn = markers(&doc);
    // b is right of a (φ₁) and below it (φ₂; pixel y grows downwards).
    assert!(drawn[1].0 > drawn[0].0 && drawn[1].1 > drawn[0].1);
    assert!(
        texts(&doc)
            .iter()
            .any(|t| t == "task features for c4 (first 2 of 3 feature dimensions)")
    );
}

#[test]
fn invalid_features_are_error_values() {
    assert!(features_svg(&plot(&[])).is_err());
    assert!(features_svg(&plot(&[("a", vec![])])).is_err());
    assert!(features_svg(&plot(&[("a", vec![1.0, 2.0]), ("b", vec![1.0])])).is_err());
    assert!(features_svg(&plot(&[("a", vec![1.0, f64::NAN])])).is_err());
    assert!(features_svg(&plot(&[("a", vec![f64::NEG_INFINITY])])).is_err());
}

#[test]
fn labels_of_near_points_do_not_overlap_and_lone_ones_stay_put() {
    let pixels = [(100, 300), (102, 301), (101, 303), (400, 50)];
    let offsets = super::label_offsets(&pixels, 200);
    assert_eq!(offsets[3], (6, -14));
    // Below the middle the stack grows upwards, into the frame.
    assert!(offsets[..3].iter().all(|&(_, dy)| dy <= -14));
    let boxes: Vec<(i32, i32)> = pixels
        .iter()
        .zip(&offsets)
        .map(|(&(x, y), &(dx, dy))| (x + dx, y + dy))
        .collect();
    for a in 0..3 {
        for b in a + 1..3 {
            let (pa, pb) = (boxes[a], boxes[b]);
            assert!(
                (pa.1 - pb.1).abs() >= 15,
                "labels {a} and {b} overlap: {boxes:?}"
            );
        }
    }
}

#[test]
fn names_of_coinciding_tasks_are_stacked_apart_with_leader_lines() {
    let p = plot(&[
        ("0g", vec![0.0, 0.0]),
        ("78g", vec![0.001, 0.0]),
        ("200g", vec![0.0, 0.001]),
        ("600g", vec![3.0, 2.0]),
    ]);
    let doc_text = features_svg(&p).unwrap();
    let doc = parse(&doc_text);
    let labels: Vec<(f64, f64)> = ["0g", "78g", "200g"]
        .iter()
        .map(|name| {
            let n = elements(&doc, "text")
                .into_iter()
                .find(|n| n.text().map(str::trim) == Some(*name))
                .unwrap();
            (num(&n, "x"), num(&n, "y"))
        })
        .collect();
    for a in 0..3 {
        for b in a + 1..3 {
            assert!(
                (labels[a].1 - labels[b].1).abs() >= 14.0,
                "{labels:?} overlap"
            );
        }
    }
    // Two names moved, two leader lines; the lone task's name is not moved.
    let leaders = elements(&doc, "polyline")
        .into_iter()
        .filter(|l| l.attribute("opacity") == Some("0.4"))
        .count();
    assert_eq!(leaders, 2);
}
