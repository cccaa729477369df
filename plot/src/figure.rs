//! Several plots of one kind in one SVG, as the thesis sets its figures: a heading, the panels in
//! rows of `columns`, and one legend for all of them at the right. A panel is drawn as it would be
//! alone at its own size, its caption on top, only without a legend of its own.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::common::{Area, PlotError, PlotSize, TITLE_PX, check_min_len, font, render};
use super::legend::{LegendEntry, draw_legend, legend_width};

/// Pixels of the heading strip above the panels.
const HEADING: u32 = 36;

/// Renders `cells.len()` panels, every one of size `cells[0]`, drawing panel `i` with
/// `draw(i, area)` on its cell. `kind` and `title` mark the document as [`render`] does; the title
/// is also the heading.
pub(crate) fn render_figure(
    kind: &str,
    title: &str,
    columns: usize,
    cells: &[PlotSize],
    legend: &[LegendEntry],
    draw: impl Fn(usize, &Area<'_>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    check_min_len("panels", cells.len(), 1)?;
    if columns == 0 {
        return Err(PlotError::Invalid("columns must be at least 1".to_string()));
    }
    let cell = cells[0].check()?;
    if cells.iter().any(|&c| c != cell) {
        return Err(PlotError::Invalid(
            "every panel must have the same size".to_string(),
        ));
    }
    let columns = columns.min(cells.len());
    let rows = cells.len().div_ceil(columns);
    let legend_px = if legend.is_empty() {
        0
    } else {
        legend_width(legend).ceil() as u32
    };
    let panels_px = columns as u32 * cell.width;
    let size = PlotSize {
        width: panels_px + legend_px,
        height: HEADING + rows as u32 * cell.height,
    };
    render(size, kind, title, |root| {
        let (heading, body) = root.split_vertically(HEADING);
        let style = font(TITLE_PX)
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        heading.draw(&Text::new(
            title.to_string(),
            (size.width as i32 / 2, HEADING as i32 / 2),
            style,
        ))?;
        let (panels, legend_area) = body.split_horizontally(panels_px);
        for (i, area) in panels.split_evenly((rows, columns)).iter().enumerate() {
            if i < cells.len() {
                draw(i, area)?;
            }
        }
        if !legend.is_empty() {
            draw_legend(&legend_area, legend)?;
        }
        Ok(())
    })
}
