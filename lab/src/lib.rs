//! The laboratory of mtgp: a seeded simulator of the compliant pneumatic trunk ([`sim`], behind
//! `mtgp simulate`) and the thesis's evaluation protocol run offline on it ([`experiment`], behind
//! `mtgp experiment`), and which rows of a new load to measure ([`collection`], behind
//! `mtgp collection`) — M. M. Smyk, *Learning Generalizable Models for Compliant Robots*,
//! Bachelor's thesis, TU Darmstadt, 2014.
//!
//! Plain settings in, files out: the command line that fills the settings lives in the `mtgp`
//! binary.

pub mod collection;
pub mod experiment;
pub mod sharing;
pub mod sim;

/// A name that is none of a list's, e.g. a preset that does not exist.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {name:?}; known: {known}")]
pub struct UnknownName {
    what: &'static str,
    name: String,
    known: String,
}

/// The value of `all` whose `name_of` is `name`, or an error naming `what` and the names known.
pub(crate) fn by_name<T: Copy>(
    what: &'static str,
    all: &[T],
    name_of: fn(T) -> &'static str,
    name: &str,
) -> Result<T, UnknownName> {
    all.iter()
        .copied()
        .find(|&v| name_of(v) == name)
        .ok_or_else(|| UnknownName {
            what,
            name: name.to_owned(),
            known: all
                .iter()
                .map(|&v| name_of(v))
                .collect::<Vec<_>>()
                .join(", "),
        })
}
