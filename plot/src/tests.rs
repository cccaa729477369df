//! Tests of the plots, asserting on the SVG documents they produce.

mod band;
mod error_lines;
mod features;
mod limits;
mod similarity;
mod svg;
