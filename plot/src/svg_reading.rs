//! Reading back what a plot drew: the SVG parsed as XML, then elements picked by tag and attribute.

use roxmltree::{Document, Node};

use crate::FRAME_COLOUR;
use crate::palette::hex;

/// Parses the document, failing the test when it is not well-formed XML.
pub fn parse(svg: &str) -> Document<'_> {
    Document::parse(svg).unwrap_or_else(|e| panic!("SVG is not XML: {e}"))
}

pub fn elements<'a, 'i>(doc: &'a Document<'i>, tag: &str) -> Vec<Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == tag)
        .collect()
}

pub fn attr(node: &Node<'_, '_>, name: &str) -> String {
    node.attribute(name)
        .unwrap_or_else(|| panic!("<{}> has no {name}", node.tag_name().name()))
        .to_string()
}

pub fn num(node: &Node<'_, '_>, name: &str) -> f64 {
    attr(node, name)
        .parse()
        .unwrap_or_else(|e| panic!("{name} is not a number: {e}"))
}

/// The vertices of a `<polygon>` or `<polyline>` (`points="x,y x,y "`).
pub fn points(node: &Node<'_, '_>) -> Vec<(f64, f64)> {
    attr(node, "points")
        .split_whitespace()
        .map(|pair| {
            let (x, y) = pair.split_once(',').expect("x,y pair");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect()
}

/// Every `<text>` element's content, trimmed.
pub fn texts(doc: &Document<'_>) -> Vec<String> {
    elements(doc, "text")
        .iter()
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

/// The plotting area's frame as (x, y, width, height): the unfilled rectangle in the frame colour.
/// A heat map also frames its colour bar; the plotting area's frame comes first.
pub fn frame(doc: &Document<'_>) -> (f64, f64, f64, f64) {
    let rect = elements(doc, "rect")
        .into_iter()
        .find(|r| {
            r.attribute("fill") == Some("none")
                && r.attribute("stroke") == Some(hex(FRAME_COLOUR).as_str())
        })
        .expect("a frame rectangle");
    (
        num(&rect, "x"),
        num(&rect, "y"),
        num(&rect, "width"),
        num(&rect, "height"),
    )
}

/// Maps a data value linearly onto a pixel span: `lo` to `start`, `hi` to `start + length`.
pub fn to_pixel(v: f64, (lo, hi): (f64, f64), start: f64, length: f64) -> f64 {
    start + (v - lo) / (hi - lo) * length
}

/// The root element's size and viewBox.
pub fn view_box(doc: &Document<'_>) -> (String, String, String) {
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    (
        attr(&root, "width"),
        attr(&root, "height"),
        attr(&root, "viewBox"),
    )
}
