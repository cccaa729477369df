//! Measured rows as a scatter, one colour per task (thesis Fig. 3.1: the data, coloured by load).

use super::common::{PlotError, PlotSize};
use super::palette::series_colour;
use super::xy::{self, Line, Lines};

/// A data scatter.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterPlot {
    /// The caption.
    pub title: String,
    /// The x axis description with its unit, e.g. `"p1 (bar)"`.
    pub x_label: String,
    /// The y axis description with its unit, e.g. `"c4 (m)"`.
    pub y_label: String,
    /// One entry per task, drawn in the given order.
    pub series: Vec<ScatterSeries>,
    /// Pixel size and viewBox.
    pub size: PlotSize,
}

/// One task's rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterSeries {
    /// Legend label, e.g. `"430 g"`.
    pub name: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values, parallel to `x`.
    pub y: Vec<f64>,
    /// Join the points by a thin line in the given order (rows of a sweep).
    pub joined: bool,
    /// The palette entry to draw in; `None` takes the series' position.
    pub palette_index: Option<usize>,
}

/// Radius of a row's marker, pixels.
const MARKER_RADIUS: i32 = 2;

/// Renders the scatter as an SVG document.
pub fn scatter_svg(plot: &ScatterPlot) -> Result<String, PlotError> {
    xy::svg(&Lines {
        kind: "scatter",
        title: &plot.title,
        x_label: &plot.x_label,
        y_label: &plot.y_label,
        lines: plot
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| Line {
                name: &s.name,
                x: &s.x,
                y: &s.y,
                colour: series_colour(s.palette_index.unwrap_or(i)),
                width: u32::from(s.joined),
                marker: MARKER_RADIUS,
            })
            .collect(),
        clip_span: None,
        size: plot.size,
    })
}

#[cfg(test)]
mod tests {
    use crate::palette::{hex, series_colour};
    use crate::svg_reading::{elements, parse, texts};
    use crate::{PlotSize, ScatterPlot, ScatterSeries, scatter_svg};

    fn two_loads() -> ScatterPlot {
        ScatterPlot {
            title: "simulated data".to_string(),
            x_label: "p1 (bar)".to_string(),
            y_label: "c4 (m)".to_string(),
            series: vec![
                ScatterSeries {
                    name: "0 g".to_string(),
                    x: vec![0.0, 0.5, 1.0],
                    y: vec![0.20, 0.22, 0.25],
                    joined: true,
                    palette_index: Some(3),
                },
                ScatterSeries {
                    name: "600 g".to_string(),
                    x: vec![0.0, 0.5],
                    y: vec![0.24, 0.27],
                    joined: false,
                    palette_index: None,
                },
            ],
            size: PlotSize::default(),
        }
    }

    #[test]
    fn every_row_is_a_marker_in_its_task_colour_and_sweeps_are_joined() {
        let svg = scatter_svg(&two_loads()).unwrap();
        let doc = parse(&svg);
        assert_eq!(
            doc.root_element().attribute("class"),
            Some("mtgp-plot mtgp-scatter")
        );
        let fill = |c: usize| {
            elements(&doc, "circle")
                .iter()
                .filter(|n| n.attribute("fill") == Some(hex(series_colour(c)).as_str()))
                .count()
        };
        // In the plot, plus none in the legend for a joined series (its glyph is a line)...
        assert_eq!(fill(3), 3);
        // ...and one legend marker for the other.
        assert_eq!(fill(1), 2 + 1);
        let joined = elements(&doc, "polyline")
            .iter()
            .filter(|l| l.attribute("stroke") == Some(hex(series_colour(3)).as_str()))
            .count();
        assert!(joined >= 1);
        let texts = texts(&doc);
        for expected in ["simulated data", "p1 (bar)", "c4 (m)", "0 g", "600 g"] {
            assert!(texts.iter().any(|t| t == expected), "missing {expected:?}");
        }
    }

    #[test]
    fn invalid_rows_are_error_values() {
        let mut unpaired = two_loads();
        unpaired.series[0].y.pop();
        assert!(scatter_svg(&unpaired).is_err());
        let mut nan = two_loads();
        nan.series[1].x[0] = f64::NAN;
        assert!(scatter_svg(&nan).is_err());
        assert!(scatter_svg(&ScatterPlot::default()).is_err());
    }
}
