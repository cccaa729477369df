//! The Cartesian chart the x–y plots draw on: axes described in the plots' fonts, a light mesh,
//! and a frame around the plotting area (tests find the plotting area by that frame).

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::common::{AXIS_DESC_PX, Area, FRAME_COLOUR, PlotError, TICK_PX, font};

/// A chart in data coordinates on an SVG area.
pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Pixels between the area's edge and the chart.
pub(crate) const MARGIN: u32 = 12;
/// Pixels below the plotting area for the x ticks and description.
const X_LABEL_AREA: u32 = 48;
/// Pixels left of the plotting area for the y ticks and description.
pub(crate) const Y_LABEL_AREA: u32 = 68;

/// A chart over `x` × `y` on `area`, before its mesh is drawn.
pub(crate) fn build<'a, 'b>(
    area: &'a Area<'b>,
    (x, y): ((f64, f64), (f64, f64)),
    margin: u32,
    y_label_area: u32,
) -> Result<Chart<'a, 'b>, PlotError> {
    Ok(ChartBuilder::on(area)
        .margin(margin)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?)
}

/// What the axes say.
pub(crate) struct Axes<'s> {
    pub x_label: &'s str,
    /// `None` draws no y axis at all (values on a line).
    pub y_label: Option<&'s str>,
    /// Ticks at whole numbers only, for an x that counts (such as previously seen tasks).
    pub whole_x: Option<(f64, f64)>,
}

/// Draws the axes and the mesh.
pub(crate) fn mesh(chart: &mut Chart<'_, '_>, axes: &Axes<'_>) -> Result<(), PlotError> {
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(axes.x_label)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(AXIS_DESC_PX))
        .light_line_style(RGBColor(0xF0, 0xF0, 0xF0))
        .bold_line_style(RGBColor(0xDD, 0xDD, 0xDD));
    match axes.y_label {
        Some(label) => {
            mesh.y_desc(label);
        }
        None => {
            mesh.disable_y_axis().disable_y_mesh();
        }
    }
    let whole = |x: &f64| format!("{x:.0}");
    if let Some((lo, hi)) = axes.whole_x {
        // One label per whole number when they fit, else plotters' round steps of them.
        let count = ((hi - lo).floor().clamp(1.0, 10.0) as usize) + 1;
        mesh.x_labels(count).x_label_formatter(&whole);
    }
    mesh.draw()?;
    Ok(())
}

/// The frame around the plotting area `x` × `y`.
pub(crate) fn frame(
    chart: &mut Chart<'_, '_>,
    (x, y): ((f64, f64), (f64, f64)),
) -> Result<(), PlotError> {
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x.0, y.0), (x.1, y.1)],
        FRAME_COLOUR.stroke_width(1),
    )))?;
    Ok(())
}
