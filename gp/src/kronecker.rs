//! Exact inference when tasks share inputs (docs/design.md §1.10): the grid in a GP's rows
//! ([`grid`]), the grid block of its covariance in its eigenbasis ([`factor`]), the rows off the
//! grid joined to it ([`blocks`]), and one point's projection onto the eigenbasis
//! ([`projection`]).

pub(crate) mod blocks;
pub(crate) mod factor;
pub(crate) mod grid;
pub(crate) mod projection;

/// When an evaluation or a factorization uses a grid in the rows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Structure {
    /// When the grid holds enough of the rows for the structure to be cheaper.
    #[default]
    WhenItPays,
    /// Whenever there is one (the tests of the structured path).
    #[cfg_attr(not(feature = "testkit"), allow(dead_code))]
    WheneverFound,
    /// Never: the dense path, the reference the structured one is tested against.
    Never,
}
