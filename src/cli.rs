//! The `mtgp` subcommands' flags (clap), each turned into the plain settings of the layer that
//! runs it.

pub mod collection;
pub mod experiment;
pub mod serve;
pub mod sharing;
pub mod simulate;
pub mod study;
pub mod token;
pub mod worker;

use std::str::FromStr;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};

/// A flag taking one of a list of `(name, help)` values, listed in `--help` as clap lists an enum's
/// variants, and parsed with the type's own `FromStr`, so a layer's enum needs no clap derive.
pub(crate) fn one_of<T>(
    values: impl IntoIterator<Item = (&'static str, &'static str)>,
) -> impl TypedValueParser<Value = T>
where
    T: FromStr + Clone + Send + Sync + 'static,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    PossibleValuesParser::new(
        values
            .into_iter()
            .map(|(name, help)| PossibleValue::new(name).help(help)),
    )
    .try_map(|name| name.parse::<T>())
}
