//! What every plot shares: the error type, the size, fonts, input checks, axis ranges and the SVG
//! rendering wrapper.

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

/// Why a plot could not be drawn. Every invalid input ends here; nothing panics.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlotError {
    /// A list that must hold at least one value (or at least two, for a grid) held too few.
    #[error("{field} must have at least {min} value(s)")]
    TooFew {
        /// The input field, e.g. `series[0].mean`.
        field: String,
        /// The smallest accepted length.
        min: usize,
    },
    /// Two lists that must be parallel have different lengths.
    #[error("{field} has {got} values, expected {expected}")]
    LengthMismatch {
        /// The input field that has the wrong length.
        field: String,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// A value is NaN, infinite, or larger in magnitude than [`MAX_MAGNITUDE`].
    #[error("{field} contains a value that is not finite or exceeds 1e100 in magnitude")]
    NotFinite {
        /// The input field holding the value.
        field: String,
    },
    /// Any other invalid input, described.
    #[error("{0}")]
    Invalid(String),
    /// The drawing library failed (not expected with a string backend).
    #[error("drawing failed: {0}")]
    Draw(String),
}

impl PlotError {
    /// The same error, its field named as one of a figure's panels: `panels[2].series[0].mean`.
    pub(crate) fn in_panel(self, index: usize) -> Self {
        let field = |field: String| format!("panels[{index}].{field}");
        match self {
            PlotError::TooFew { field: f, min } => PlotError::TooFew {
                field: field(f),
                min,
            },
            PlotError::LengthMismatch {
                field: f,
                expected,
                got,
            } => PlotError::LengthMismatch {
                field: field(f),
                expected,
                got,
            },
            PlotError::NotFinite { field: f } => PlotError::NotFinite { field: field(f) },
            PlotError::Invalid(message) => {
                PlotError::Invalid(format!("panels[{index}]: {message}"))
            }
            PlotError::Draw(message) => PlotError::Draw(message),
        }
    }
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(err: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(err.to_string())
    }
}

/// Width and height of the SVG in pixels; also its `viewBox` (`0 0 width height`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotSize {
    /// Pixels, 200..=4000.
    pub width: u32,
    /// Pixels, 150..=4000.
    pub height: u32,
}

impl Default for PlotSize {
    fn default() -> Self {
        PlotSize {
            width: 640,
            height: 400,
        }
    }
}

impl PlotSize {
    /// The accepted widths; smaller plots have no room for axes and a legend.
    pub const WIDTH_RANGE: std::ops::RangeInclusive<u32> = 200..=4000;
    /// The accepted heights.
    pub const HEIGHT_RANGE: std::ops::RangeInclusive<u32> = 150..=4000;

    pub(crate) fn check(self) -> Result<Self, PlotError> {
        if Self::WIDTH_RANGE.contains(&self.width) && Self::HEIGHT_RANGE.contains(&self.height) {
            Ok(self)
        } else {
            Err(PlotError::Invalid(format!(
                "size {}x{} is outside 200..=4000 x 150..=4000",
                self.width, self.height
            )))
        }
    }
}

/// The stroke colour of the rectangle drawn around every plotting area; tests find the frame by it.
pub const FRAME_COLOUR: RGBColor = RGBColor(0x33, 0x33, 0x33);
/// Opacity of a ±2σ band's fill.
pub const BAND_OPACITY: f64 = 0.25;

/// plotters writes `font-size = size / 1.24` into the SVG, so ask for `px * 1.24` to get `px`.
pub(crate) fn font(px: f64) -> FontDesc<'static> {
    ("sans-serif", px * 1.24).into_font()
}

pub(crate) const TITLE_PX: f64 = 18.0;
pub(crate) const AXIS_DESC_PX: f64 = 14.0;
pub(crate) const TICK_PX: f64 = 12.0;
pub(crate) const LEGEND_PX: f64 = 13.0;

/// A sans-serif text width estimate (about 0.6 em per character, no font files needed), used to
/// size label areas.
pub(crate) fn text_width(text: &str, px: f64) -> f64 {
    text.chars().count() as f64 * px * 0.6
}

pub(crate) fn check_min_len(field: &str, len: usize, min: usize) -> Result<(), PlotError> {
    if len < min {
        return Err(PlotError::TooFew {
            field: field.to_string(),
            min,
        });
    }
    Ok(())
}

pub(crate) fn check_len(field: &str, expected: usize, got: usize) -> Result<(), PlotError> {
    if expected != got {
        return Err(PlotError::LengthMismatch {
            field: field.to_string(),
            expected,
            got,
        });
    }
    Ok(())
}

/// The largest magnitude a plotted value may have. Beyond it axis spans overflow (plotters loops
/// forever on an infinite span), and no model output is meaningful there anyway.
pub const MAX_MAGNITUDE: f64 = 1e100;

pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<(), PlotError> {
    if values
        .iter()
        .any(|v| !v.is_finite() || v.abs() > MAX_MAGNITUDE)
    {
        return Err(PlotError::NotFinite {
            field: field.to_string(),
        });
    }
    Ok(())
}

/// Fraction of the data span added on each side of an axis so markers are not cut by the frame.
pub const AXIS_PADDING: f64 = 0.05;

/// The axis range for data spanning `[lo, hi]`: padded by [`AXIS_PADDING`] of the span on each
/// side; a span of (nearly) zero widens to ±10 % of the value, or ±1 around zero.
pub(crate) fn padded_range(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 1e-12 * (1.0 + lo.abs().max(hi.abs())) {
        let half = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - half, hi + half);
    }
    (lo - AXIS_PADDING * span, hi + AXIS_PADDING * span)
}

/// Smallest and largest of the values; `None` for none.
pub(crate) fn min_max(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A short label for a number: fixed point for ordinary magnitudes, scientific otherwise.
pub(crate) fn format_value(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{v:.2}")
    }
}

pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Draws onto a fresh white SVG of `size` and returns the document. The root element is marked
/// for readers and embedders: `class="mtgp-plot mtgp-{kind}"`, `role="img"`, an `aria-label` and
/// a `<title>`, both holding `title`.
pub(crate) fn render(
    size: PlotSize,
    kind: &str,
    title: &str,
    draw: impl FnOnce(&Area<'_>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let size = size.check()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (size.width, size.height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    let title = escape_xml(title);
    let marked = svg.replacen(
        "<svg ",
        &format!("<svg class=\"mtgp-plot mtgp-{kind}\" role=\"img\" aria-label=\"{title}\" "),
        1,
    );
    // plotters ends the opening tag with ">\n"; the title is the first child.
    Ok(match marked.find(">\n") {
        Some(end) => format!(
            "{}<title>{title}</title>\n{}",
            &marked[..end + 2],
            &marked[end + 2..]
        ),
        None => marked,
    })
}

fn escape_xml(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
